"""The grader's own versions of the graded functions, and how they are bound for a check.

A check grades one function. Where that function calls another graded function of the
student's — exercise 1's simulation calls ``invpend``, exercise 4's ``largest_angle`` calls
``simulate_saturated`` — the check runs with the grader's version of the other function bound
in the student's namespace, so that one mistake costs only its own points. The versions live in
each assignment's slice (``pendlab_grader.ex0N_*.answers``, made with
:func:`pendlab_grader.answering.answer`).

In the sandboxed grader these versions never enter the child that runs the student's code: the
child binds stand-ins, and the grader runs its version in its own process when one is called
(:func:`served`, :mod:`pendlab_grader.sandbox.callbacks`), each run ending at the deadline of
the call that asked for it; on a namespace of the grader's own process a
:class:`~pendlab_grader.runners.LocalRunner` binds stand-ins that run them in the same way.
Called as they are, they refuse (:class:`~pendlab_grader.answering.ReferenceUnavailable`). And
while a check calls a function that builds a loop, pendlab's simulation functions are withheld
(:func:`pendlab.simulation.withheld`): the exercise asks for the loop to be built with
python-control or ``solve_ivp``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

from pendlab.withholding import SIMULATION

from .answering import OutOfTime, ReferenceUnavailable, _deadline
from .assignments import ASSIGNMENTS, module_of, spec
from .sandbox.hooks import ChildHooks

__all__ = [
    "CHILD_HOOKS",
    "LOOP_FUNCTIONS",
    "OWN_DESIGN",
    "REFERENCES",
    "WITHHELD_HELPERS",
    "OutOfTime",
    "ReferenceUnavailable",
    "loop_message",
    "others",
    "served",
    "withheld_rules",
]

#: The grader's version of every graded function, per assignment.
REFERENCES: dict[str, dict[str, Callable]] = {
    assignment: dict(module_of(assignment, "answers").ANSWERS) for assignment in ASSIGNMENTS
}

#: The functions that build a loop, or write a controller: pendlab's simulation (and its
#: reference swing-up) is withheld while they are checked.
LOOP_FUNCTIONS: dict[str, frozenset[str]] = {
    assignment: spec(assignment).LOOP_FUNCTIONS
    for assignment in ASSIGNMENTS
    if spec(assignment).LOOP_FUNCTIONS
}

#: What the sandbox's child runs around a check's calls: pendlab's simulation withheld with the
#: call's message, a returned controller run as the digital loop of exercise 8, and where in the
#: student's cells an error was raised.
CHILD_HOOKS = ChildHooks(
    withhold="pendlab.simulation:withheld",
    loop="pendlab.swing_up.requirement:forces_until_held",
    where="pendlab.selfcheck.frames:where_raised",
)

#: pendlab's helpers withheld while a function computing the same quantity is graded, per
#: assignment: graded name → {helper's public name: what it says}.
WITHHELD_HELPERS: dict[str, dict[str, dict[str, str]]] = {
    assignment: spec(assignment).WITHHELD_HELPERS
    for assignment in ASSIGNMENTS
    if hasattr(spec(assignment), "WITHHELD_HELPERS")
}

#: What the withheld functions say where an exercise asks for more than a loop.
OWN_DESIGN: dict[str, str] = {
    assignment: spec(assignment).OWN_DESIGN
    for assignment in ASSIGNMENTS
    if hasattr(spec(assignment), "OWN_DESIGN")
}


def withheld_rules(assignment: str, name: str) -> str | dict[str, str] | None:
    """What is withheld while `name` of `assignment` is checked (:func:`pendlab.withholding.
    withheld`'s rules): the simulation's message for a loop, a mapping where pendlab's helpers
    that compute the graded quantity are withheld too, or None."""
    loop = loop_message(assignment, name)
    helpers = WITHHELD_HELPERS.get(assignment, {}).get(name)
    if not helpers:
        return loop
    return {**({SIMULATION: loop} if loop else {}), **helpers}


def loop_message(assignment: str, name: str) -> str | None:
    """What pendlab's simulation functions say while `name` of `assignment` is checked, or None
    if they stay available."""
    if name not in LOOP_FUNCTIONS.get(assignment, ()):
        return None
    if assignment in OWN_DESIGN:
        return OWN_DESIGN[assignment]
    return (
        f"exercise {int(assignment[:2])} asks you to build this loop yourself, with "
        "python-control (control.nlsys blocks joined by control.interconnect, run by "
        "control.input_output_response) or with scipy.integrate.solve_ivp"
    )


#: The names OpenBLAS builds give the setter of their thread count.
_BLAS_SETTERS = (
    "openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "scipy_openblas_set_num_threads64_",
)


@functools.cache
def _one_blas_thread() -> None:
    """Hold the OpenBLAS libraries this process has loaded (numpy's, scipy's) to one thread.

    The grader's versions run here on matrices of four rows; after a call it ran threaded,
    OpenBLAS's pool spins for a tenth of a second, on the processor the child that asked is
    waiting for. The child runs with one thread (``OPENBLAS_NUM_THREADS=1``), as these did there.
    """
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    except OSError:
        return
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _BLAS_SETTERS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter(1)
                break


def served(assignment: str, names: Sequence[str]) -> dict[str, Callable[[list, dict, float], Any]]:
    """The grader's versions of `names` as a runner binds them for a call's stand-ins.

    Each is ``run(args, kwargs, deadline)``: the undecorated version called in this process
    (its decorated self refuses to be called), ending its run, with :class:`OutOfTime`, at
    `deadline`, the ``time.monotonic()`` by which the call that asked for it must end. The first
    call holds this process's BLAS to one thread (:func:`_one_blas_thread`).
    """
    references = REFERENCES.get(assignment, {})
    _one_blas_thread()

    def serving(function: Callable) -> Callable[[list, dict, float], Any]:
        def run(args: list, kwargs: dict, deadline: float) -> Any:
            limit = _deadline.set(deadline)
            try:
                return function(*args, **kwargs)
            finally:
                _deadline.reset(limit)

        return run

    return {
        name: serving(references[name].__wrapped__)
        for name in sorted(set(names))
        if name in references
    }


def others(assignment: str, name: str) -> tuple[str, ...]:
    """The graded functions of `assignment` other than `name`: bound while `name` is checked."""
    return tuple(other for other in REFERENCES.get(assignment, {}) if other != name)
