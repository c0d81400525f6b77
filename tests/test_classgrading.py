"""The class batch's parts, each on its own: the import arrows, the outcome, its reasons, the lines.

The batch itself grades the corpus in ``test_corpus.py``, and on Dask clusters in
``test_cluster.py``.
"""

from __future__ import annotations

import ast
import dataclasses
import sqlite3
from pathlib import Path

import pytest
import sqlalchemy.exc
from nbformat.reader import NotJSONError
from nbgrader.converters.base import NbGraderException

import pendlab_grader
from pendlab_grader.classgrading import BatchResult, Outcome, Status, worker
from pendlab_grader.classgrading.report import progress_line, summary
from pendlab_grader.sandbox import SandboxUnavailable

PACKAGE = Path(pendlab_grader.__file__).parent / "classgrading"


def _imports(path: Path) -> set[str]:
    """The modules of the class-grading package that `path` imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module.split(".")[0])
            else:
                found.update(alias.name for alias in node.names)
    return found


def test_the_modules_import_one_way():
    modules = {p.stem: _imports(p) for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    # Depth-first: a module met again on the path it is being visited from is a circle.
    done: set[str] = set()

    def visit(name: str, path: tuple[str, ...]) -> None:
        assert name not in path, f"import circle: {' → '.join((*path, name))}"
        if name in done:
            return
        for other in modules[name]:
            visit(other, (*path, name))
        done.add(name)

    for name in modules:
        visit(name, ())
    assert not any("command" in imported for imported in modules.values())
    for engine in ("local", "cluster"):
        assert "worker" in modules[engine]
        assert not {"local", "cluster", "run"} & modules[engine]
    assert not {"local", "cluster", "run", "gradebook", "report"} & modules["worker"]
    # The old command keeps its name and is nothing but the command line.
    shim = ast.parse((PACKAGE.parent / "batch.py").read_text())
    imported = [n for n in ast.walk(shim) if isinstance(n, ast.ImportFrom) and n.level == 1]
    assert [(n.module, [a.name for a in n.names]) for n in imported] == [
        ("classgrading.command", ["main"])
    ]


def test_an_outcome_is_frozen_and_typed():
    outcome = Outcome("02-state-feedback", "alice", Status.GRADED, score=6.0, max_score=6.0)
    assert outcome.ok
    assert outcome.pair == ("02-state-feedback", "alice")
    with pytest.raises(dataclasses.FrozenInstanceError):
        outcome.score = 0.0
    with pytest.raises(TypeError, match="status must be a Status"):
        Outcome("02-state-feedback", "alice", "graded")
    assert not Outcome("02-state-feedback", "bob", Status.LOST).ok


def _locked(tmp_path) -> sqlite3.OperationalError:
    """The error a SQLite writer gets from a database another connection holds locked."""
    path = tmp_path / "gradebook.db"
    holder = sqlite3.connect(path, isolation_level=None)
    other = sqlite3.connect(path, timeout=0)
    try:
        holder.execute("CREATE TABLE grade (score REAL)")
        holder.execute("BEGIN EXCLUSIVE")
        with pytest.raises(sqlite3.OperationalError) as raised:
            other.execute("INSERT INTO grade VALUES (1)")
        return raised.value
    finally:
        other.close()
        holder.close()


def test_a_locked_sqlite_gradebook_is_told_apart_by_its_error_code(tmp_path):
    locked = sqlalchemy.exc.OperationalError("INSERT", {}, _locked(tmp_path))
    assert worker._gradebook_busy(locked)
    with sqlite3.connect(tmp_path / "other.db") as db, pytest.raises(sqlite3.OperationalError) as e:
        db.execute("SELECT * FROM no_such_table")
    db.close()
    assert not worker._gradebook_busy(sqlalchemy.exc.OperationalError("SELECT", {}, e.value))
    assert not worker._gradebook_busy(NbGraderException("database is locked"))
    assert not worker._gradebook_busy(None)
    assert "stayed locked by other writers" in worker._reason(locked, "02-state-feedback")


@pytest.mark.parametrize(
    ("error", "reason"),
    [
        (
            NotJSONError("Notebook does not appear to be JSON: '{\"cel'"),
            "02-state-feedback.ipynb is not a notebook: it is not JSON",
        ),
        (
            SandboxUnavailable("bwrap is not installed"),
            "SandboxUnavailable: bwrap is not installed",
        ),
        (
            NbGraderException("No assignment with ID '09-x' exists in the database"),
            "No assignment with ID '09-x' exists in the database",
        ),
        (KeyError("grade_id"), "KeyError: 'grade_id'"),
    ],
)
def test_a_failures_reason_comes_from_its_exceptions_type(error, reason):
    assert worker._reason(error, "02-state-feedback").startswith(reason)


def test_the_progress_line_shows_the_score_or_why_not():
    graded = Outcome(
        "02-state-feedback",
        "alice",
        Status.GRADED,
        score=4.0,
        max_score=6.0,
        needs_manual_grade=True,
        seconds=3.21,
    )
    assert progress_line(graded, 3, 40) == (
        "[  3/40] 02-state-feedback alice: ok, 4/6 points, some to be graded by hand (3.2 s)"
    )
    unread = Outcome("02-state-feedback", "alice", Status.GRADED)
    assert ": ok (0.0 s)" in progress_line(unread, 1, 1)
    failed = Outcome("02-state-feedback", "bob", Status.LOST, reason="worker died\ndetails")
    assert progress_line(failed, 4, 40).endswith("bob: FAILED worker died (0.0 s)")


def test_the_summary_names_each_submission_not_graded_and_why():
    result = BatchResult(
        graded=[
            Outcome("02-state-feedback", "alice", Status.GRADED, score=6.0, max_score=6.0),
            Outcome(
                "02-state-feedback",
                "bob",
                Status.FAILED,
                score=0.0,
                max_score=6.0,
                reason="not a notebook",
            ),
        ],
        seconds=12.0,
        jobs=2,
    )
    assert result.scores() == {
        ("02-state-feedback", "alice"): 6.0,
        ("02-state-feedback", "bob"): 0.0,
    }
    assert summary(result).splitlines() == [
        "graded 1 of 2 submissions, failed 1, in 12.0 s with 2 workers",
        "  02-state-feedback: 2 submissions, mean 3.00 / 6",
        "  failed 02-state-feedback bob: not a notebook",
    ]
