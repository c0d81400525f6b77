"""The registry of graded checks that the exercise notebooks' test cells name.

A test cell of an exercise notebook calls ``run_check(assignment, grade_id, globals())``. The same
check runs in two places:

- in the student's own kernel, as a self-check, with the student's objects in the namespace;
- in the grader's clean process, which computes the authoritative score, with a namespace whose
  entries are stand-ins that forward every call to the student's code in an isolated child
  process and bring back plain data.

So a check only passes plain data to a student's function (floats, ints, strings, numpy arrays,
lists, :class:`pendlab.Params`) and only relies on plain data coming back (numbers, arrays,
lists, tuples, dicts of those): it converts every answer with ``numpy.asarray`` and never relies
on object identity or on anything else in the student's namespace.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from . import assignments
from .assignments import spec

#: Assignment id → the module that registers its checks: each slice's ``checks``, in course
#: order. A course of its own may add its assignments here before it registers their checks.
ASSIGNMENTS: dict[str, str] = {
    assignment: f"{package}.checks" for assignment, package in assignments.ASSIGNMENTS.items()
}

__all__ = [
    "ASSIGNMENTS",
    "Answers",
    "CheckFailed",
    "GradedCheck",
    "checks_for",
    "graded_check",
    "run_check",
]


class CheckFailed(AssertionError):
    """A graded check failed; the message tells the student what to fix, never the answer.

    `hint`, if given, is advice that names no case ("compute it from p instead of using
    numbers"): when the failing case is a hidden one, the feedback shows the hint and not the
    message, which may name the case.
    """

    def __init__(self, message: str = "", *, hint: str = "") -> None:
        super().__init__(message)
        self.hint = hint


class Answers:
    """The student's answers a check may use: a read-only view of a namespace.

    Looking up a name the notebook does not define raises :class:`CheckFailed` saying which
    name is missing, so a student who skipped a cell learns what to run.
    """

    def __init__(self, namespace: Mapping[str, Any], names: tuple[str, ...], assignment: str = ""):
        self._namespace = namespace
        self._names = names
        self.assignment = assignment

    def call(self, name: str, *args: Any, returns_function: bool = False) -> Any:
        """Call the student's function `name` as the check of that one function must.

        The grader's versions of the assignment's other graded functions stand in for the
        student's for the call (a mistake in one costs only its own points), and where `name`
        builds a loop pendlab's simulation functions are withheld
        (:mod:`pendlab_grader.reference`). The namespace's runner keeps these rules
        (:mod:`pendlab_grader.runners`): the sandbox's, whose child binds stand-ins that ask this
        process to run the grader's versions, so that they never enter it; or, on a plain
        namespace, a :class:`~pendlab_grader.runners.LocalRunner`.

        With `returns_function`, a function that `name` returns (exercise 8's controller) is
        returned so that each of its calls runs under the same rules; in the sandboxed grader it
        stays in the child and is called there.
        """
        from . import reference  # the references import the model; base stays light
        from .runners import LocalRunner, Runner

        function = self[name]
        if not callable(function):
            raise CheckFailed(
                f"`{name}` should be a function; your notebook defines it as a "
                f"{type(function).__name__}"
            )
        runner = self._namespace if isinstance(self._namespace, Runner) else None
        return (runner or LocalRunner(self._namespace)).call(
            name,
            args,
            bind=reference.served(self.assignment, reference.others(self.assignment, name)),
            withhold=reference.withheld_rules(self.assignment, name),
            returns_function=returns_function,
        )

    def fresh(self) -> Answers:
        """The same answers in a new process that holds nothing of the calls made so far.

        In the sandboxed grader the child is replaced by a new one that runs the answer cells
        again; a namespace of this process has no other process to offer and stays as it is.
        """
        from .runners import Runner

        if isinstance(self._namespace, Runner):
            return Answers(self._namespace.fresh(), self._names, self.assignment)
        return self

    def __getitem__(self, name: str) -> Any:
        if name not in self._names:
            raise KeyError(f"check asked for {name!r}, which it does not declare")
        try:
            return self._namespace[name]
        except KeyError:
            raise CheckFailed(
                f"your notebook does not define `{name}` — write it in its answer cell and run "
                "that cell before this one"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._names and name in self._namespace


CheckFunction = Callable[[Answers, bool], None]


@dataclass(frozen=True)
class GradedCheck:
    """One autograded test cell of an exercise notebook.

    Attributes
    ----------
    assignment : str
        The assignment id, e.g. ``"02-state-feedback"``.
    grade_id : str
        The nbgrader ``grade_id`` of the test cell.
    points : float
        The cell's points, defined here: the release step (:mod:`pendlab_grader.release`)
        writes them, and the grade_id, into the source notebook.
    names : tuple of str
        The names the student's notebook must define for this check.
    description : str
        What the check proves, in a sentence.
    check : callable
        ``check(answers, hidden)``: raises :class:`CheckFailed` if the answer is wrong. With
        ``hidden=True`` it also runs the hidden cases (other presets, unseen parameters).
    """

    assignment: str
    grade_id: str
    points: float
    names: tuple[str, ...]
    description: str
    check: CheckFunction

    def run(self, namespace: Mapping[str, Any], *, hidden: bool = False) -> None:
        """Run the check against a namespace; raise :class:`CheckFailed` if it fails."""
        self.check(Answers(namespace, self.names, self.assignment), hidden)


_REGISTRY: dict[str, dict[str, GradedCheck]] = {}


def graded_check(
    assignment: str,
    grade_id: str,
    *,
    points: float | None = None,
    names: tuple[str, ...] | None = None,
    description: str | None = None,
) -> Callable[[CheckFunction], CheckFunction]:
    """Register the decorated ``check(answers, hidden)`` as the check of one test cell.

    The cell's points, names and description come from the assignment's spec
    (``spec.CELLS[grade_id]``); a course of its own (one not among the slices) gives them here.
    """
    if assignment in assignments.ASSIGNMENTS:
        cells = spec(assignment).CELLS
        if grade_id not in cells:
            raise ValueError(
                f"{assignment}: its spec has no cell {grade_id!r}; it has {list(cells)}"
            )
        if (points, names, description) != (None, None, None):
            raise ValueError(
                f"{assignment}/{grade_id}: its points, names and description are its spec's"
            )
        cell = cells[grade_id]
        points, names, description = cell.points, cell.names, cell.description
    elif None in (points, names, description):
        raise ValueError(
            f"unknown assignment {assignment!r} (expected one of {list(ASSIGNMENTS)}): "
            "a check of a course of its own gives its points, names and description"
        )

    def register(check: CheckFunction) -> CheckFunction:
        checks = _REGISTRY.setdefault(assignment, {})
        if grade_id in checks:
            raise ValueError(f"{assignment}: grade_id {grade_id!r} is registered twice")
        checks[grade_id] = GradedCheck(
            assignment=assignment,
            grade_id=grade_id,
            points=float(points),
            names=tuple(names),
            description=description,
            check=check,
        )
        return check

    return register


def checks_for(assignment: str) -> dict[str, GradedCheck]:
    """The graded checks of an assignment, by grade_id.

    Raises
    ------
    ValueError
        For an unknown assignment id.
    """
    try:
        module = ASSIGNMENTS[assignment]
    except KeyError:
        raise ValueError(
            f"unknown assignment {assignment!r}; expected one of {list(ASSIGNMENTS)}"
        ) from None
    importlib.import_module(module)
    checks = dict(_REGISTRY.get(assignment, {}))
    cells = spec(assignment).CELLS if assignment in assignments.ASSIGNMENTS else {}
    unchecked = [grade_id for grade_id in cells if grade_id not in checks]
    if unchecked:
        raise RuntimeError(f"{assignment}: its spec's cells {unchecked} have no check registered")
    return checks


def _show_failures_as_messages() -> None:
    """In an IPython kernel, show a failed check as its message alone.

    The frames of pendlab's grading code tell a student nothing and push the message out of
    sight; the message says what is wrong, and where the student's own code raised
    (:func:`pendlab_grader.checks.call`). Other exceptions keep IPython's usual traceback.
    """
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with Jupyter
        return
    shell = get_ipython()
    if shell is None or CheckFailed in (getattr(shell, "custom_exceptions", None) or ()):
        return

    def message_only(shell, etype, value, tb, tb_offset=None):
        shell._showtraceback(etype, value, [f"{etype.__name__}: {value}"])

    shell.set_custom_exc((CheckFailed,), message_only)


def run_check(
    assignment: str, grade_id: str, namespace: Mapping[str, Any], *, hidden: bool = False
) -> None:
    """Run one graded check from a notebook's test cell.

    Parameters
    ----------
    assignment, grade_id : str
        Which check: the assignment id and the test cell's grade_id.
    namespace : mapping
        Where the student's answers live; in a notebook, ``globals()``.
    hidden : bool, default False
        Also run the hidden cases. The visible self-check runs the visible cases only.

    Raises
    ------
    CheckFailed
        With a message the student can act on.
    ValueError
        If the assignment or the grade_id is unknown.
    RuntimeError
        If nbgrader runs it while autograding: the authoritative scores come from the sandboxed
        grader, never from the student's kernel.
    """
    if os.environ.get("NBGRADER_EXECUTION") == "autograde":
        # The authoritative score is computed outside the student's kernel; if nbgrader runs a
        # test cell in that kernel, nbgrader_config.py failed to install the sandboxed pipeline
        # and a score from here could be forged. Refuse, so the instructor sees it at once.
        raise RuntimeError(
            "nbgrader is autograding this notebook in the student's kernel, so "
            "nbgrader_config.py did not install pendlab's sandboxed grader "
            "(pendlab_grader.autograde.configure); fix the configuration and grade again"
        )
    checks = checks_for(assignment)
    try:
        graded = checks[grade_id]
    except KeyError:
        raise ValueError(f"{assignment} has no graded check {grade_id!r}") from None
    _show_failures_as_messages()
    graded.run(namespace, hidden=hidden)
    print(f"✓ {graded.description}")
    if hidden:
        from . import secret

        if not secret.grading():
            print(secret.PUBLIC_NOTICE)
