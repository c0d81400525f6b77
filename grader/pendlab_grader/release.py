"""The release step: the registry's grade_ids and points written into the solution notebooks.

The cells of each assignment's spec (``grader/pendlab_grader/ex0N_*/spec.py``, whose checks
:func:`~pendlab_grader.base.graded_check` registers) are the one place where the grade_id and the
points of an autograded test cell are defined. Before ``nbgrader generate_assignment`` copies the
instructor's notebooks from ``solutions/`` to ``exercises/``, ``make release`` runs this step::

    python -m pendlab_grader.release [--check] [ASSIGNMENT ...]

For every autograded test cell (a code cell that nbgrader grades and that holds no solution) it
writes what has to agree with the registry:

- the cell's nbgrader ``grade_id`` and ``points``;
- the assignment id and the grade_id in each of the cell's ``run_check("<assignment>",
  "<grade_id>", …)`` calls (the visible one and the hidden one).

A test cell runs the check that its grade_id or its ``run_check`` calls name; the step refuses,
naming the assignment, the cell and what it expected, a test cell that names no registered check
(or two different ones, or a check another cell already runs), a registered check that no test
cell runs, and a cell whose nbgrader metadata gives it no role (the gradebook records no such
cell; a cell the students may edit and nothing grades, nbgrader's "-", has no nbgrader metadata).
It writes nothing unless every notebook of the course passes. It changes nothing else in a
notebook, to the byte — its JSON is written back as Jupyter and ``ruff format`` write it — and
running it twice changes nothing.

It also writes each notebook's set-up cell, the first code cell (grade_id ``install-pendlab``),
which installs pendlab on Colab from the wheel the published book serves
(:func:`pendlab.publishing.setup_cell_source`): the cell is added when missing and rewritten
when the book's address (``html: baseurl:`` of ``_config.yml``) or pendlab's version changed.
A course directory without ``_config.yml`` (no book) keeps its set-up cells as they are.

It writes each notebook's limits: the paragraph ``**Limits.** …`` of the markdown cell that says
"**How this notebook is graded.**" gives how long a cell, a call of the student's function, one
check's calls and the whole notebook may run, as the course's ``nbgrader_config.py`` sets them
for the sandboxed grader (:func:`grading_limits`); the paragraph is added when missing and
rewritten when a limit changed.

It records, last, the public cases of every assignment's self-checks in the course package
(``pendlab/selfcheck/cases/<assignment>.json``, :mod:`pendlab_grader.public_cases`): the
expected values the students' self-checks compare with, computed from the grader's answers. A
course directory without that folder (one that uses an installed pendlab) has none to record.

Manually graded cells (the written answers, such as the interpretation in exercise 4) have no
registered check: their points are set in the solution notebook's nbgrader metadata, as nbgrader
has them, and this step leaves those cells alone.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pendlab.publishing import SETUP_CELL_ID, setup_cell_source

from . import public_cases
from .base import ASSIGNMENTS, GradedCheck, checks_for

__all__ = [
    "GRADED_HOW",
    "ReleaseError",
    "grading_limits",
    "limits_paragraph",
    "release",
    "sync_notebook",
]

#: The words that open the paragraph of a notebook on how it is graded; its cell gets the limits.
GRADED_HOW = "**How this notebook is graded.**"
_LIMITS = "**Limits.**"

#: A ``run_check`` call whose first two arguments are string literals: the assignment id and
#: the grade_id, which this step rewrites and leaves everything around them as it is.
_RUN_CHECK = re.compile(
    r"""\brun_check\(\s*(?P<q1>["'])(?P<assignment>[^"'\\\n]*)(?P=q1)\s*,"""
    r"""\s*(?P<q2>["'])(?P<grade_id>[^"'\\\n]*)(?P=q2)"""
)


class ReleaseError(ValueError):
    """A solution notebook and the registry disagree in a way the release step cannot repair."""


def _dump(notebook: Any) -> str:
    # How Jupyter (nbformat) and ruff write a notebook, keeping the keys in the file's order.
    return json.dumps(notebook, indent=1, ensure_ascii=False) + "\n"


def _is_test(cell: Mapping[str, Any]) -> bool:
    meta = cell.get("metadata", {}).get("nbgrader", {})
    return cell.get("cell_type") == "code" and bool(meta.get("grade")) and not meta.get("solution")


#: What nbgrader records a cell as: an answer, a test, a read-only cell or a task.
_ROLES = ("solution", "grade", "locked", "task")


def _label(index: int, cell: Mapping[str, Any]) -> str:
    grade_id = cell["metadata"]["nbgrader"].get("grade_id")
    where = f"cell {index}" + (f" (id {cell['id']!r})" if cell.get("id") else "")
    return f"test cell {grade_id!r}, {where}"


def _rewrite(source: str, assignment: str, grade_id: str) -> str:
    """`source` with the two leading arguments of each ``run_check`` call set; nothing else."""
    pieces, at = [], 0
    for call in _RUN_CHECK.finditer(source):
        for group, value in (("assignment", assignment), ("grade_id", grade_id)):
            pieces += [source[at : call.start(group)], value]
            at = call.end(group)
    return "".join(pieces) + source[at:]


def _set(meta: dict[str, Any], key: str, value: Any) -> None:
    """``meta[key] = value``; a new key goes where Jupyter, which sorts keys, would put it."""
    if key in meta or list(meta) != sorted(meta):
        meta[key] = value
        return
    items = sorted([*meta.items(), (key, value)])
    meta.clear()
    meta.update(items)


def _points(points: float) -> int | float:
    return int(points) if float(points).is_integer() else float(points)


def _cell_source(cell: Mapping[str, Any]) -> str:
    lines = cell.get("source", "")
    return "".join(lines) if isinstance(lines, list) else lines


def _sync_setup_cell(notebook: dict[str, Any], setup: str, name: str) -> list[str]:
    """Put `setup` into the notebook's set-up cell, adding the cell before the first code cell."""
    cells = notebook.setdefault("cells", [])
    found = [
        cell
        for cell in cells
        if cell.get("metadata", {}).get("nbgrader", {}).get("grade_id") == SETUP_CELL_ID
    ]
    if found:
        cell = found[0]
        if _cell_source(cell) == setup and cell.get("cell_type") == "code":
            return []
        cell["cell_type"] = "code"
        cell["source"] = setup.splitlines(True)
        return [f"{name}: set-up cell {SETUP_CELL_ID!r}: its source → the course's install lines"]
    first_code = next((i for i, c in enumerate(cells) if c.get("cell_type") == "code"), len(cells))
    cell = {
        "cell_type": "code",
        "execution_count": None,
        "metadata": {
            "nbgrader": {
                "grade": False,
                "grade_id": SETUP_CELL_ID,
                "locked": True,
                "schema_version": 3,
                "solution": False,
                "task": False,
            }
        },
        "outputs": [],
        "source": setup.splitlines(True),
    }
    if notebook.get("nbformat_minor", 0) >= 5 or any("id" in c for c in cells):
        cell = {"cell_type": "code", "execution_count": None, "id": SETUP_CELL_ID, **cell}
    cells.insert(first_code, cell)
    return [f"{name}: set-up cell {SETUP_CELL_ID!r} added before the first code cell"]


def grading_limits(root: str | os.PathLike[str] = ".") -> Any:
    """The sandboxed grader's timeouts as the course's ``nbgrader_config.py`` in `root` sets them
    (:class:`~pendlab_grader.sandbox.Timeouts`); the grader's defaults where it sets none or
    there is no such file."""
    from traitlets.config import Config
    from traitlets.config.loader import PyFileConfigLoader

    from .preprocessors import SandboxedGrade

    config = Config()
    if (Path(root) / "nbgrader_config.py").is_file():
        config = PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()
    return SandboxedGrade(config=config).timeouts()


def _seconds(value: float) -> str:
    return f"{value:g} s" if value < 120 else f"{value / 60:g} min"


def limits_paragraph(limits: Any) -> str:
    """The ``**Limits.**`` paragraph for `limits` (:func:`grading_limits`)."""
    return (
        f"{_LIMITS} When grading, each cell may run for {_seconds(limits.cell_timeout)}, each call "
        f"of one of your functions for {_seconds(limits.call_timeout)}, all the calls of one check "
        f"together for {_seconds(limits.check_timeout)}, and the whole notebook — its cells, "
        "their runs again after a crash, and every check — for "
        f"{_seconds(limits.notebook_timeout)}. What runs past a limit is stopped, and the "
        "notebook keeps the points it earned."
    )


def _sync_limits(notebook: dict[str, Any], paragraph: str, name: str) -> list[str]:
    """Put `paragraph` into the cell that says how the notebook is graded, right after the
    paragraph that says it."""
    for cell in notebook.get("cells", []):
        source = _cell_source(cell)
        if cell.get("cell_type") != "markdown" or GRADED_HOW not in source:
            continue
        kept = [part for part in source.split("\n\n") if not part.startswith(_LIMITS)]
        at = next(i for i, part in enumerate(kept) if GRADED_HOW in part) + 1
        new = "\n\n".join([*kept[:at], paragraph, *kept[at:]])
        if new == source:
            return []
        cell["source"] = new.splitlines(True)
        return [f"{name}: its limits → {paragraph.removeprefix(_LIMITS).strip()}"]
    raise ReleaseError(
        f"{name}: no markdown cell says {GRADED_HOW!r}; the release step writes the notebook's "
        "limits into that cell"
    )


def sync_notebook(
    text: str,
    assignment: str,
    checks: Mapping[str, GradedCheck],
    *,
    name: str = "notebook",
    setup: str | None = None,
    limits: str | None = None,
) -> tuple[str, list[str]]:
    """The notebook `text` with the registry's grading metadata written into its test cells.

    Parameters
    ----------
    text : str
        The notebook file's contents.
    assignment : str
        Its assignment id.
    checks : mapping
        The assignment's registered checks, by grade_id (:func:`~pendlab_grader.checks_for`).
    name : str
        How error messages name the notebook.
    setup : str, optional
        The source of the set-up cell (:func:`pendlab.publishing.setup_cell_source`); when
        given, the notebook's cell ``install-pendlab`` gets it, and is added if missing.
    limits : str, optional
        The ``**Limits.**`` paragraph (:func:`limits_paragraph`); when given, the cell that says
        how the notebook is graded gets it.

    Returns
    -------
    (str, list of str)
        The new contents — `text` itself when nothing changes — and a line for each change.

    Raises
    ------
    ReleaseError
        Naming every test cell whose check is not registered (or is ambiguous, or run twice),
        every registered check that no test cell runs, every cell whose nbgrader metadata gives
        it no role, and a notebook whose JSON layout could not be written back unchanged.
    """
    notebook = json.loads(text)
    problems: list[str] = []
    changes: list[str] = []
    runs: dict[str, str] = {}
    registered = ", ".join(repr(g) for g in checks) or "none"
    for index, cell in enumerate(notebook.get("cells", [])):
        meta = cell.get("metadata", {}).get("nbgrader")
        if isinstance(meta, dict) and not any(meta.get(role) for role in _ROLES):
            where = f"cell {index}" + (f" (id {cell['id']!r})" if cell.get("id") else "")
            problems.append(
                f"{name}: {where} has nbgrader metadata of no role (grade_id "
                f"{meta.get('grade_id')!r}): the gradebook records no such cell, and autograde "
                "reports it missing from the database; remove its nbgrader metadata (a cell the "
                "students may edit and nothing grades) or make it an answer, a test, a read-only "
                "cell or a task"
            )
            continue
        if not _is_test(cell):
            continue
        label = _label(index, cell)
        meta = cell["metadata"]["nbgrader"]
        lines = cell.get("source", "")
        source = "".join(lines) if isinstance(lines, list) else lines
        calls = list(_RUN_CHECK.finditer(source))
        if not calls:
            problems.append(
                f"{name}: {label} has no run_check({assignment!r}, <grade_id>, globals()) call; "
                f"an autograded test cell runs one of the registered checks ({registered})"
            )
            continue
        named = [meta.get("grade_id"), *(call["grade_id"] for call in calls)]
        known = sorted({g for g in named if g in checks}, key=named.index)
        if len(known) != 1:
            said = ", ".join(dict.fromkeys(repr(g) for g in named))
            problems.append(
                f"{name}: {label} names {said}: "
                + ("no registered check" if not known else "more than one registered check")
                + f"; expected exactly one of the checks registered for {assignment} ({registered})"
            )
            continue
        grade_id = known[0]
        if grade_id in runs:
            problems.append(
                f"{name}: {label} runs check {grade_id!r}, which {runs[grade_id]} runs already; "
                "expected one test cell per registered check"
            )
            continue
        runs[grade_id] = label
        points = checks[grade_id].points
        if meta.get("grade_id") != grade_id:
            changes.append(f"{name}: {label}: grade_id → {grade_id!r}")
            _set(meta, "grade_id", grade_id)
        now = meta.get("points")
        if isinstance(now, bool) or not isinstance(now, int | float) or now != points:
            changes.append(f"{name}: {label}: points {now!r} → {_points(points)!r}")
            _set(meta, "points", _points(points))
        rewritten = _rewrite(source, assignment, grade_id)
        if rewritten != source:
            changes.append(f'{name}: {label}: run_check("{assignment}", "{grade_id}", …)')
            cell["source"] = rewritten.splitlines(True) if isinstance(lines, list) else rewritten
    for grade_id, check in checks.items():
        if grade_id not in runs:
            problems.append(
                f"{name}: no test cell runs the registered check {grade_id!r} of {assignment} "
                f"({check.points:g} points); expected a test cell with grade_id {grade_id!r} "
                f'that calls run_check("{assignment}", "{grade_id}", globals())'
            )
    if problems:
        raise ReleaseError("\n".join(problems))
    if setup is not None:
        changes += _sync_setup_cell(notebook, setup, name)
    if limits is not None:
        changes += _sync_limits(notebook, limits, name)
    if not changes:
        return text, []
    if _dump(json.loads(text)) != text:
        raise ReleaseError(
            f"{name}: its JSON is not laid out as Jupyter and ruff write notebooks (one-space "
            "indents, characters unescaped), so writing its grading metadata would change more "
            "than that; save it from Jupyter and release again. What it needs: "
            + "; ".join(changes)
        )
    return _dump(notebook), changes


def release(
    root: str | os.PathLike[str] = ".",
    assignments: Iterable[str] | None = None,
    *,
    source: str = "solutions",
    check: bool = False,
) -> list[str]:
    """Write the registry's grade_ids and points into the course's solution notebooks.

    Parameters
    ----------
    root : path
        The course directory (where ``nbgrader_config.py`` is).
    assignments : iterable of str, optional
        The assignment ids; by default all of :data:`~pendlab_grader.ASSIGNMENTS`, and every
        folder of the source directory must be one of them.
    source : str, default ``"solutions"``
        The source directory below `root`, as ``nbgrader_config.py`` sets it
        (``CourseDirectory.source_directory``); the notebooks are ``<source>/<id>/<id>.ipynb``.
    check : bool, default False
        Only say what would change; write nothing.

    Returns
    -------
    list of str
        A line for each change (made, or with `check`, needed); empty when all agree.

    Raises
    ------
    ReleaseError
        Before anything is written, if any notebook disagrees with the registry in a way this
        step cannot repair (see :func:`sync_notebook`).
    """
    root = Path(root)
    folder = root / source
    problems: list[str] = []
    setup = None
    if (root / "_config.yml").is_file():
        try:
            setup = setup_cell_source(root)
        except ValueError as error:
            problems.append(f"the notebooks' set-up cell: {error}")
    if assignments is None:
        assignments = list(ASSIGNMENTS)
        if folder.is_dir():
            for other in sorted(p for p in folder.iterdir() if p.is_dir()):
                if other.name not in ASSIGNMENTS and any(other.glob("*.ipynb")):
                    problems.append(
                        f"{source}/{other.name}: not an assignment with registered checks; "
                        f"expected one of {list(ASSIGNMENTS)} (pendlab_grader.ASSIGNMENTS)"
                    )
    limits = limits_paragraph(grading_limits(root))
    writes: list[tuple[Path, str]] = []
    changes: list[str] = []
    recorded: list[str] = []
    for assignment in assignments:
        try:
            checks = checks_for(assignment)
        except ValueError as error:
            problems.append(str(error))
            continue
        recorded.append(assignment)
        name = f"{source}/{assignment}/{assignment}.ipynb"
        path = root / name
        if not path.is_file():
            problems.append(
                f"{assignment}: no notebook {name}; expected one with a test cell for each of "
                f"its registered checks ({', '.join(repr(g) for g in checks)})"
            )
            continue
        text = path.read_bytes().decode("utf-8")  # as it is: no newline translation
        try:
            new, done = sync_notebook(
                text, assignment, checks, name=name, setup=setup, limits=limits
            )
        except ReleaseError as error:
            problems.append(str(error))
            continue
        changes += done
        if new != text:
            writes.append((path, new))
    cases = root / public_cases.CASES_FOLDER
    if cases.is_dir() and not problems:  # recorded only when the release goes ahead
        for assignment in recorded:
            found = public_cases.stale(assignment, cases)
            if found:
                name = f"{public_cases.CASES_FOLDER / assignment}.json"
                changes.append(
                    f"{name}: the public cases of its self-checks ({public_cases.summary(found)})"
                )
                writes.append((cases / f"{assignment}.json", public_cases.current_text(assignment)))
    if problems:
        raise ReleaseError("\n".join(problems))
    if not check:
        for path, new in writes:
            path.write_bytes(new.encode("utf-8"))
    return changes


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pendlab_grader.release``: the release step, run from the course directory."""
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.release",
        description="Write the registered checks' grade_ids and points into the solution "
        "notebooks (run before nbgrader generate_assignment), and record the self-checks' public "
        "cases in the course package.",
    )
    parser.add_argument("assignments", nargs="*", help="assignment ids (default: all)")
    parser.add_argument("--root", default=".", help="the course directory (default: .)")
    parser.add_argument(
        "--source", default="solutions", help="its nbgrader source directory (default: solutions)"
    )
    parser.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if anything would change"
    )
    args = parser.parse_args(argv)
    try:
        changes = release(args.root, args.assignments or None, source=args.source, check=args.check)
    except ReleaseError as error:
        print(f"release refused:\n{error}", file=sys.stderr)
        return 2
    for line in changes:
        print(("would write " if args.check else "wrote ") + line)
    return 1 if args.check and changes else 0


if __name__ == "__main__":
    sys.exit(main())
