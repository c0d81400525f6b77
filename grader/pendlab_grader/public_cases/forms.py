"""The forms the recorded cases take: a case, how its answer is read, its steps and conditions.

They build the JSON that :mod:`pendlab.selfcheck.steps` reads, so that each assignment's module
reads like its checks: ``require(message, close("answer", expected, within(1e-6, 1e-9)))``.
Messages are the checks' own words. What the self-check fills in when a case fails is written
``⟨t:.2f⟩`` here and becomes ``{t:.2f}`` in the data; every other brace is kept as text.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "accept",
    "arg",
    "case",
    "close",
    "fail",
    "law",
    "norm_within",
    "part",
    "parts",
    "reader",
    "reject",
    "require",
    "template",
    "within",
]


def template(text: str) -> str:
    """`text` as a message the self-check formats: ``⟨field⟩`` is filled in, braces are text."""
    escaped = text.replace("{", "{{").replace("}", "}}")
    return escaped.replace("⟨", "{").replace("⟩", "}")


def case(
    call: str,
    args: list,
    read: dict,
    steps: list,
    *,
    context: str = "",
    params: Any = None,
    model: dict | None = None,
) -> dict:
    """One call of the student's function `call` and how its answer is judged."""
    made = {"call": call, "args": list(args), "context": context, "read": read, "steps": steps}
    if params is not None:
        made["params"] = params
    if model is not None:
        made["model"] = model
    return made


def reader(kind: str, what: str, **options: Any) -> dict:
    """How the answer is read (:func:`pendlab.selfcheck.steps.read`); a ``message`` option is
    a template."""
    if "message" in options:
        options["message"] = template(options["message"])
    return {"as": kind, "what": what, **options}


def accept(*conditions: dict) -> dict:
    """The case passes if every condition holds."""
    return {"accept": list(conditions)}


def reject(message: str, *conditions: dict) -> dict:
    """The case fails with `message` if every condition holds: a mistake recognised."""
    return {"reject": list(conditions), "message": template(message)}


def require(message: str, *conditions: dict) -> dict:
    """The case fails with `message` unless every condition holds."""
    return {"require": list(conditions), "message": template(message)}


def fail(message: str) -> dict:
    """The case fails with `message`."""
    return {"fail": template(message)}


def within(rtol: float, atol: float) -> dict:
    """Entries close as numpy's ``isclose``: |a − b| ≤ atol + rtol |b|."""
    return {"rtol": float(rtol), "atol": float(atol)}


def norm_within(expected: Any, rtol: float) -> dict:
    """Close in norm: ‖a − b‖ ≤ rtol ‖expected‖."""
    return {"norm": float(rtol * np.linalg.norm(np.asarray(expected, dtype=float)))}


def close(selection: Any, to: Any, tolerance: dict, **options: Any) -> dict:
    """The answer (or a part of it) is close to `to`: a recorded value, :func:`arg` or
    :func:`law`."""
    return {"close": selection, "to": to, "tolerance": tolerance, **options}


def arg(index: int) -> dict:
    """The call's argument `index`, as the student's function got it."""
    return {"arg": index}


def law(gain: Any, states: str, **options: Any) -> dict:
    """The force u = −K x along the states of the answer part `states`."""
    return {"law": {"gain": gain, "states": states, **options}}


def parts(message: str, *readers: dict, **options: Any) -> dict:
    """An answer of several parts, a tuple: each read by its reader, which names it."""
    for option in ("object_message",):
        if option in options:
            options[option] = template(options[option])
    return {"as": "parts", "message": template(message), "parts": list(readers), **options}


def part(name: str, spec: dict) -> dict:
    """The reader of one part of a tuple, by name."""
    return {"name": name, **spec}
