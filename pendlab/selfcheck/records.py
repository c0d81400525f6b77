"""The public cases of the self-checks as data: one JSON file per assignment in ``cases/``.

The course's grader records them at release from its own answers (``make release``); the
self-check only reads them. A file holds, for each check of the assignment (by grade_id, in the
notebook's order), what the test cell prints (description, points), the graded functions it may
call, and its cases: the arguments a student's function is called with, how its answer is read
and the steps that judge it (:mod:`pendlab.selfcheck.steps`), with the recorded expected values
and tolerances. Only the visible cases are there: the hidden ones are the grader's.

Values are JSON, with two markers: an array is ``{"array": nested lists}`` (and ``"imag"`` for
complex entries), parameters are ``{"params": "A"}`` for a preset or ``{"params": {"M": …}}``.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..params import PRESETS, Params

__all__ = ["CASES_DIR", "assignments", "decode", "encode", "load", "path_of"]

#: Where the recorded cases are, one ``<assignment>.json`` each.
CASES_DIR = Path(__file__).with_name("cases")
#: Significant digits a recorded number keeps: far below every check's tolerance.
DIGITS = 12


def assignments() -> list[str]:
    """The assignment ids that have recorded cases, in course order."""
    return sorted(path.stem for path in CASES_DIR.glob("*.json"))


def path_of(assignment: str, folder: Path = CASES_DIR) -> Path:
    """The file of an assignment's recorded cases."""
    return Path(folder) / f"{assignment}.json"


@functools.cache
def _read(assignment: str) -> str:
    return path_of(assignment).read_text(encoding="utf-8")


def load(assignment: str) -> dict[str, Any]:
    """The recorded cases of `assignment`, as JSON (decode values with :func:`decode`).

    Each call returns a fresh copy: a student's function may change the arrays it is given.

    Raises
    ------
    ValueError
        For an assignment without recorded cases, naming those that have them.
    """
    known = assignments()
    if assignment not in known:
        raise ValueError(f"unknown assignment {assignment!r}; expected one of {known}")
    return json.loads(_read(assignment))


def _number(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"a recorded number must be finite, got {value!r}")
    return float(f"{value:.{DIGITS}g}")


def encode(value: Any) -> Any:
    """`value` as JSON: arrays and parameters marked, numbers to :data:`DIGITS` digits.

    Raises
    ------
    TypeError
        For a value of another type.
    ValueError
        For a number that is not finite.

    Examples
    --------
    >>> encode({"x0": np.array([0.0, 0.1]), "p": PRESETS["A"], "n": 3})
    {'x0': {'array': [0.0, 0.1]}, 'p': {'params': 'A'}, 'n': 3}
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _number(float(value))
    if isinstance(value, Params):
        preset = next((name for name, p in PRESETS.items() if p == value), None)
        fields = {"M": value.M, "m": value.m, "l": value.l, "g": value.g, "b": value.b}
        return {"params": preset or {key: _number(v) for key, v in fields.items()}}
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return {"array": encode(value.real.tolist()), "imag": encode(value.imag.tolist())}
        return {"array": encode(value.astype(float).tolist())}
    if isinstance(value, list | tuple):
        return [encode(item) for item in value]
    if isinstance(value, Mapping):
        return {str(key): encode(item) for key, item in value.items()}
    raise TypeError(f"cannot record a {type(value).__name__} as JSON: {value!r}")


def decode(value: Any) -> Any:
    """The values that :func:`encode` recorded: arrays, parameters, lists and numbers.

    Examples
    --------
    >>> decode({"array": [[1.0, 2.0]]})
    array([[1., 2.]])
    >>> decode({"params": "B"}) == PRESETS["B"]
    True
    """
    if isinstance(value, list):
        return [decode(item) for item in value]
    if not isinstance(value, dict):
        return value
    if set(value) in ({"array"}, {"array", "imag"}):
        array = np.array(value["array"], dtype=float)
        return array + 1j * np.array(value["imag"], dtype=float) if "imag" in value else array
    if set(value) == {"params"}:
        fields = value["params"]
        return PRESETS[fields] if isinstance(fields, str) else Params(**fields)
    return {key: decode(item) for key, item in value.items()}
