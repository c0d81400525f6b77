"""The course's assignments, in course order: one slice of the grader each.

A slice ``pendlab_grader.ex0N_<topic>`` holds its ``spec`` (id, graded cells and their points,
the functions that build a loop, the design constants its checks use), its ``checks``, the
grader's ``answers`` and the ``public`` cases of its self-checks. Everything that lists the
assignments reads :data:`SLICES` through this module: the registry of checks
(:data:`pendlab_grader.base.ASSIGNMENTS`), the release step, the public record and the exercise
pages, and ``scripts/grade-class.sh``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["ASSIGNMENTS", "SLICES", "module_of", "spec"]

#: The slices of the grader, in course order.
SLICES = (
    "ex01_nonlinear_model",
    "ex02_state_feedback",
    "ex03_feedback_on_nonlinear",
    "ex04_saturation",
    "ex05_observer",
    "ex06_output_feedback",
    "ex07_sampled_control",
    "ex08_swing_up",
)

_SPECS: dict[str, ModuleType] = {
    module.ID: module
    for module in (importlib.import_module(f"{__package__}.{name}.spec") for name in SLICES)
}
#: Assignment id → its slice's package, in course order.
ASSIGNMENTS: dict[str, str] = {
    assignment: module.__name__.rpartition(".")[0] for assignment, module in _SPECS.items()
}


def _known(assignment: str) -> str:
    if assignment not in ASSIGNMENTS:
        raise ValueError(f"unknown assignment {assignment!r}; expected one of {list(ASSIGNMENTS)}")
    return assignment


def spec(assignment: str) -> ModuleType:
    """The ``spec`` module of `assignment`'s slice.

    Raises
    ------
    ValueError
        For an unknown assignment id.
    """
    return _SPECS[_known(assignment)]


def module_of(assignment: str, part: str) -> ModuleType:
    """One part of `assignment`'s slice: ``"checks"``, ``"answers"`` or ``"public"``."""
    if part not in ("spec", "checks", "answers", "public"):
        raise ValueError(f'part must be "spec", "checks", "answers" or "public", not {part!r}')
    return importlib.import_module(f"{ASSIGNMENTS[_known(assignment)]}.{part}")
