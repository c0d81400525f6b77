"""The answers of an exercise notebook as its kernel holds them, and its self-checks run on them.

The set-up cells and the answer cells that define the graded functions are executed into one
namespace, so that the functions call each other through it as a notebook's do. Used by
``test_selfcheck.py``, also in a process where the grader cannot be imported.
"""

from __future__ import annotations

import ast
import contextlib
import io
import re

import nbformat
from nbgrader_helpers import EXERCISES, SOLUTIONS, notebook_path

from pendlab.selfcheck import CheckFailed, records, run_check

SOLUTION_REGION = re.compile(r"^[ \t]*### (BEGIN|END) SOLUTION\n?", re.MULTILINE)


def graded(assignment: str) -> set[str]:
    """The names of the functions the self-checks of `assignment` grade."""
    return {name for check in records.load(assignment)["checks"] for name in check["names"]}


def answers(assignment: str, *, blank: bool = False, replace=None, edit=None) -> dict:
    """The namespace of a notebook whose set-up cells and the answer cells that define its
    graded functions have run: the solution's, or with `blank` the release's. `replace` maps an
    answer cell's grade_id to other source; `edit` (old, new) changes the one answer cell
    holding `old`."""
    nb = nbformat.read(notebook_path(EXERCISES if blank else SOLUTIONS, assignment), 4)
    names, namespace, edited = graded(assignment), {}, 0
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        grade_id = meta.get("grade_id", "")
        if cell.cell_type != "code":
            continue
        source = (replace or {}).get(grade_id, SOLUTION_REGION.sub("", cell.source))
        if edit is not None and meta.get("solution") and edit[0] in source:
            source, edited = source.replace(*edit), edited + 1
        defines = {n.name for n in ast.parse(source).body if isinstance(n, ast.FunctionDef)}
        if grade_id.startswith("setup") or (meta.get("solution") and defines & names):
            with contextlib.redirect_stdout(io.StringIO()):  # the set-up cells print
                exec(compile(source, grade_id, "exec"), namespace)
    if edit is not None and edited != 1:
        raise ValueError(f"the edit {edit[0]!r} applies to {edited} answer cells, not one")
    return namespace


def outcome(assignment: str, grade_id: str, namespace: dict, *, hidden: bool = False) -> str:
    """What the self-check printed, or ``"CheckFailed: <message>"``."""
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            run_check(assignment, grade_id, namespace, hidden=hidden)
    except CheckFailed as failure:
        return f"CheckFailed: {failure}"
    return printed.getvalue()


def run_every_solution() -> None:
    """Print what every self-check of every solution prints."""
    for assignment in records.assignments():
        namespace = answers(assignment)
        for check in records.load(assignment)["checks"]:
            print(outcome(assignment, check["grade_id"], namespace), end="")
