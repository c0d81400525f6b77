"""The public cases of the self-checks, recorded from the grader's answers as the course's data.

A student's self-check (:mod:`pendlab.selfcheck`) holds no answer: it compares with expected
values recorded here, at release, for the cases each check runs with ``hidden=False`` — the
same calls, the same inputs and, in :mod:`pendlab.selfcheck.steps`' terms, the same tolerances
and messages. Each assignment's cases are made by its slice's ``public`` module, from its checks'
constants and the grader's own versions of the graded functions (:mod:`pendlab_grader.reference`),
and written to ``pendlab/selfcheck/cases/<assignment>.json`` in the course package::

    python -m pendlab_grader.public_cases [--check] [ASSIGNMENT ...]

``make release`` does the same (:func:`pendlab_grader.release.release`). A file is rewritten
only when its numbers or its text changed (numbers within 10⁻⁷, so that a platform's rounding
does not count); with ``--check`` nothing is written and the exit status says whether the
committed files are current. No hidden case, no range a hidden case is drawn from and no code
of an answer goes into the data: only what the visible self-check ran before it.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from pendlab.selfcheck.records import CASES_DIR, encode, path_of

from .. import reference, secret
from ..assignments import ASSIGNMENTS
from ..base import checks_for

__all__ = [
    "CASES_FOLDER",
    "current_text",
    "differences",
    "main",
    "record",
    "stale",
    "summary",
    "write",
]

#: Where the course package keeps the recorded cases, relative to the course's root.
CASES_FOLDER = Path("pendlab") / "selfcheck" / "cases"
#: The module of each slice that makes its cases (``cases() -> {grade_id: [case, …]}``).
RECORDERS = {assignment: f"{package}.public" for assignment, package in ASSIGNMENTS.items()}
#: What a recorded file says of itself.
ABOUT = (
    "The public cases of this assignment's self-checks, recorded from the course grader's "
    "answers by `python -m pendlab_grader.public_cases` (make release); do not edit."
)
#: How far a recorded number may be from the one computed now and still be current.
RELATIVE, ABSOLUTE = 1e-7, 1e-9


@functools.cache
def _recorded(assignment: str) -> str:
    """The record of `assignment` as JSON text (made once per process: some cases bisect)."""
    if secret.grading():
        # Inside grading the draws are the secret ones: those must never be recorded.
        raise RuntimeError("the public cases are recorded outside grading only")
    if assignment not in RECORDERS:
        raise ValueError(f"unknown assignment {assignment!r}; expected one of {list(ASSIGNMENTS)}")
    made: dict[str, list[dict]] = importlib.import_module(RECORDERS[assignment]).cases()
    registered = checks_for(assignment)
    if set(made) != set(registered):
        raise ValueError(
            f"{assignment}: cases recorded for {sorted(made)}, checks registered for "
            f"{sorted(registered)}"
        )
    checks = []
    for grade_id, check in registered.items():
        names = list(check.names)
        callers = [other for name in names for other in reference.others(assignment, name)]
        checks.append(
            {
                "grade_id": grade_id,
                "description": check.description,
                "points": check.points,
                "names": names,
                # The graded functions this one may call: its self-check runs theirs first.
                "depends_on": [n for n in dict.fromkeys(callers) if n not in names],
                "cases": made[grade_id],
            }
        )
    functions = reference.REFERENCES.get(assignment, {})
    withheld = {name: reference.withheld_rules(assignment, name) for name in functions}
    data = {
        "assignment": assignment,
        "about": ABOUT,
        "withheld": {name: message for name, message in withheld.items() if message},
        # Exercise 8: the whole design is the student's, not only a loop.
        "design_is_yours": assignment in reference.OWN_DESIGN,
        "checks": checks,
    }
    return _dumps(encode(data)) + "\n"


def record(assignment: str) -> dict[str, Any]:
    """The public cases of `assignment` as they are recorded: JSON (a fresh copy)."""
    return json.loads(_recorded(assignment))


def current_text(assignment: str) -> str:
    """The text of the file that records `assignment`'s public cases."""
    return _recorded(assignment)


def _dumps(value: Any, level: int = 0) -> str:
    """JSON with one key per line, but short values and lists of numbers on one line each."""
    compact = json.dumps(value, ensure_ascii=False, allow_nan=False)
    if not isinstance(value, dict | list) or len(compact) <= 96:
        return compact
    if isinstance(value, list) and not any(isinstance(item, dict | list) for item in value):
        return compact
    inner = " " * (level + 1)
    if isinstance(value, dict):
        body = ",\n".join(
            f"{inner}{json.dumps(key, ensure_ascii=False)}: {_dumps(item, level + 1)}"
            for key, item in value.items()
        )
        return "{\n" + body + "\n" + " " * level + "}"
    body = ",\n".join(inner + _dumps(item, level + 1) for item in value)
    return "[\n" + body + "\n" + " " * level + "]"


def differences(recorded: Any, computed: Any, where: str = "") -> list[str]:
    """Where two records differ (JSON paths), numbers compared within 10⁻⁷ (relative)."""
    if isinstance(computed, dict):
        if not isinstance(recorded, dict) or list(recorded) != list(computed):
            return [where or "/"]
        return [
            d
            for key in computed
            for d in differences(recorded[key], computed[key], f"{where}/{key}")
        ]
    if isinstance(computed, list):
        if not isinstance(recorded, list) or len(recorded) != len(computed):
            return [where or "/"]
        return [
            d
            for i, (mine, theirs) in enumerate(zip(recorded, computed, strict=True))
            for d in differences(mine, theirs, f"{where}/{i}")
        ]
    if isinstance(computed, float) and isinstance(recorded, int | float):
        if not isinstance(recorded, bool) and abs(recorded - computed) <= ABSOLUTE + RELATIVE * abs(
            computed
        ):
            return []
        return [where]
    return [] if type(recorded) is type(computed) and recorded == computed else [where]


def stale(assignment: str, folder: Path = CASES_DIR) -> list[str]:
    """Where the recorded file of `assignment` in `folder` differs from what the grader records
    now: empty when it is current, ``["missing"]`` without a file."""
    path = path_of(assignment, folder)
    if not path.is_file():
        return ["missing"]
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
    except ValueError:
        return ["not JSON"]
    return differences(recorded, record(assignment))


def write(
    assignments: Iterable[str] | None = None, folder: Path = CASES_DIR, *, check: bool = False
) -> list[str]:
    """Record the public cases of `assignments` (default: all) in `folder`.

    Returns
    -------
    list of str
        A line for each file written (or, with `check`, that would be).
    """
    changes = []
    for assignment in list(ASSIGNMENTS) if assignments is None else assignments:
        found = stale(assignment, folder)
        if not found:
            continue
        path = path_of(assignment, folder)
        shown = CASES_FOLDER / path.name if Path(folder) == CASES_DIR else path
        changes.append(f"{shown}: the public cases of {assignment} ({summary(found)})")
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(current_text(assignment), encoding="utf-8")
    return changes


def summary(found: Sequence[str]) -> str:
    """What :func:`stale` found, in a few words."""
    if found in (["missing"], ["not JSON"]):
        return found[0]
    shown = ", ".join(found[:3])
    return f"differs at {shown}" + (f" and {len(found) - 3} more" if len(found) > 3 else "")


def main(argv: Sequence[str] | None = None, *, out: Callable[[str], None] = print) -> int:
    """``python -m pendlab_grader.public_cases``: record the public cases, or check them."""
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.public_cases",
        description="Record the self-checks' public cases from the grader's answers into the "
        "course package (pendlab/selfcheck/cases).",
    )
    parser.add_argument("assignments", nargs="*", help="assignment ids (default: all)")
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if a file is not current"
    )
    args = parser.parse_args(argv)
    unknown = [a for a in args.assignments if a not in ASSIGNMENTS]
    if unknown:
        parser.error(f"unknown assignments {unknown}; expected some of {list(ASSIGNMENTS)}")
    changes = write(args.assignments or None, check=args.check)
    for line in changes:
        out(("not current: " if args.check else "wrote ") + line)
    return 1 if args.check and changes else 0


if __name__ == "__main__":  # pragma: no cover - python -m runs __main__.py
    sys.exit(main())
