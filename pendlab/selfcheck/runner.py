"""The self-check a test cell runs: ``run_check(assignment, grade_id, globals())``.

It runs the check's public cases, recorded at release (:mod:`pendlab.selfcheck.records`), on the
student's functions in their own kernel, and prints ``✓`` and what the check proves when they
pass. A failure raises :class:`CheckFailed`, which IPython then shows as its message alone.

Where the function a check grades calls another graded function of the notebook (exercise 4's
``largest_angle`` calls ``simulate_saturated``), the self-check runs that one's own public cases
first, quietly: if they fail, it says to fix that one first rather than blame the function it
grades. The grade itself is the grader's, which runs these cases and hidden ones elsewhere.
"""

from __future__ import annotations

import functools
import os
import types
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from . import reading, records, steps
from .errors import CheckFailed
from .properties import PROPERTIES

__all__ = ["HIDDEN_NOTICE", "StudentAnswers", "run_check"]

#: What ``run_check(..., hidden=True)`` adds in a student's kernel, after the public cases.
HIDDEN_NOTICE = (
    "The hidden cases of this check are run only by the course's grader, when the notebook is "
    "graded."
)


class StudentAnswers:
    """The student's functions as a self-check calls them (:class:`pendlab.selfcheck.reading.
    Answers`): looked up in the notebook's namespace, each call made with pendlab's simulation
    withheld where the exercise asks for the loop to be built, and the helpers that compute a
    graded quantity withheld while it is graded (:func:`pendlab.withholding.withheld`).

    Parameters
    ----------
    namespace : mapping
        The notebook's globals.
    names : iterable of str
        The names the check may look up.
    withheld : mapping
        For the functions that build a loop or compute what a helper would, the rules of
        :func:`pendlab.withholding.withheld` while they run.
    """

    def __init__(self, namespace: Mapping[str, Any], names: Iterable[str], withheld: Mapping):
        self._namespace = namespace
        self._names = frozenset(names)
        self._withheld = withheld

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

    def call(self, name: str, *args: Any, returns_function: bool = False) -> Any:
        """Call the student's `name`; with `returns_function`, what it returns is called under
        the same rules."""
        from ..simulation import withheld

        message = self._withheld.get(name)

        def under_the_rules(function: Callable[..., Any], *args: Any) -> Any:
            with withheld(message):
                return function(*args)

        value = under_the_rules(self[name], *args)
        if returns_function and callable(value):
            return functools.partial(under_the_rules, value)
        return value


def _run_case(answers: StudentAnswers, case: Mapping[str, Any]) -> None:
    kind = case.get("kind", "steps")
    if kind in PROPERTIES:
        PROPERTIES[kind](answers, case)
        return
    if kind != "steps":
        raise ValueError(f"unknown kind of case {kind!r}")
    value = reading.call(
        answers, case["call"], *records.decode(case["args"]), context=case.get("context", "")
    )
    parts = steps.read(value, case["read"])
    # Judged on arguments of its own: the student's function may have changed those it got.
    steps.judge(steps.Judged(case, records.decode(case["args"]), parts))


def _names_in(function: Any) -> set[str]:
    """The global names the code of `function` refers to, nested functions included."""
    function = getattr(function, "func", function)  # a functools.partial
    code = getattr(function, "__code__", None)
    names: set[str] = set()
    stack = [code] if code is not None else []
    while stack:
        code = stack.pop()
        names.update(code.co_names)
        stack.extend(const for const in code.co_consts if isinstance(const, types.CodeType))
    return names


def _used(namespace: Mapping[str, Any], name: str, candidates: Iterable[str]) -> set[str]:
    """Which of the graded functions `candidates` the student's `name` calls, directly or
    through another of them: the names its code refers to."""
    candidates, used, todo = set(candidates) - {name}, set(), [name]
    while todo:
        for other in _names_in(namespace.get(todo.pop())) & candidates - used:
            used.add(other)
            todo.append(other)
    return used


def _first_failing_dependency(
    namespace: Mapping[str, Any], record: Mapping[str, Any], check: Mapping[str, Any]
) -> str | None:
    """The message for the first graded function that the check's function calls and that fails
    its own public cases, in the notebook's order; None if none does."""
    used = set()
    for name in check["names"]:
        used |= _used(namespace, name, check.get("depends_on", ()))
    for other in record["checks"]:
        for case in other["cases"]:
            if case["call"] not in used:
                continue
            answers = StudentAnswers(namespace, [case["call"]], record.get("withheld", {}))
            try:
                _run_case(answers, case)
            except CheckFailed as failure:
                return f"fix `{case['call']}` first: its own self-check fails ({failure})"
        # A function is judged by the first check that calls it (exercise 3's gains by theirs).
        used -= {case["call"] for case in other["cases"]}
    return None


def _show_failures_as_messages() -> None:
    """In an IPython kernel, show a failed check as its message alone.

    The frames of the self-check's code tell a student nothing and push the message out of
    sight; the message says what is wrong, and where the student's own code raised
    (:func:`pendlab.selfcheck.frames.where_raised`). Other exceptions keep IPython's usual
    traceback, and a kernel that shows some exceptions its own way already keeps its way.
    """
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with Jupyter
        return
    shell = get_ipython()
    if shell is None or (getattr(shell, "custom_exceptions", None) or ()):
        return

    def message_only(shell, etype, value, tb, tb_offset=None):
        shell._showtraceback(etype, value, [f"{etype.__name__}: {value}"])

    shell.set_custom_exc((CheckFailed,), message_only)


def run_check(
    assignment: str, grade_id: str, namespace: Mapping[str, Any], *, hidden: bool = False
) -> None:
    """Run one self-check from a notebook's test cell.

    Parameters
    ----------
    assignment, grade_id : str
        Which check: the assignment id and the test cell's grade_id.
    namespace : mapping
        Where the student's answers live; in a notebook, ``globals()``.
    hidden : bool, default False
        The source notebook's hidden test line. Hidden cases are run only by the course's
        grader: here the public cases run, and a sentence says so.

    Raises
    ------
    CheckFailed
        With a message the student can act on.
    ValueError
        If the assignment or the grade_id is unknown, naming the known ones.
    RuntimeError
        If nbgrader runs it while autograding: the scores come from the sandboxed grader, never
        from the student's kernel.

    Examples
    --------
    >>> run_check("02-state-feedback", "place_gain", {})
    Traceback (most recent call last):
    ...
    pendlab.selfcheck.errors.CheckFailed: your notebook does not define `place_gain` — write it \
in its answer cell and run that cell before this one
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
    record = records.load(assignment)
    checks = {check["grade_id"]: check for check in record["checks"]}
    if grade_id not in checks:
        raise ValueError(
            f"{assignment} has no graded check {grade_id!r}; expected one of {list(checks)}"
        )
    check = checks[grade_id]
    _show_failures_as_messages()
    blamed = _first_failing_dependency(namespace, record, check)
    if blamed is not None:
        raise CheckFailed(blamed)
    answers = StudentAnswers(namespace, check["names"], record.get("withheld", {}))
    for case in check["cases"]:
        _run_case(answers, case)
    print(f"✓ {check['description']}")
    if hidden:
        print(HIDDEN_NOTICE)
