"""Grading support for the exercise notebooks: the checks the test cells call.

A test cell runs ``run_check(assignment, grade_id, globals())``; the checks of each assignment
live in ``pendlab_grader.ex0N_*`` and are found through :data:`ASSIGNMENTS`. Nothing here
imports nbgrader, so the self-checks run wherever the student works.
"""

from .base import (
    ASSIGNMENTS,
    Answers,
    CheckFailed,
    GradedCheck,
    checks_for,
    graded_check,
    run_check,
)

__all__ = [
    "ASSIGNMENTS",
    "Answers",
    "CheckFailed",
    "GradedCheck",
    "checks_for",
    "graded_check",
    "run_check",
]
