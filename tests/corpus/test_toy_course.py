"""The nbgrader integration on a tiny course made here: its own source notebook and checks."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import nbformat
import pytest

pytestmark = pytest.mark.slow

ASSIGNMENT = "99-toy"

CHECKS = """
import numpy as np
from pendlab_grader import base
from pendlab_grader.base import CheckFailed, graded_check

base.ASSIGNMENTS.setdefault("99-toy", "toy_checks")


def _values(hidden):
    values = [0.5, -2.0, 3.0]
    return values + [7.25, -11.0, 1e-3] if hidden else values


@graded_check("99-toy", "test_double", points=2, names=("double",), description="double doubles")
def check_double(answers, hidden):
    for x in _values(hidden):
        if not np.allclose(np.asarray(answers["double"](x)), 2 * x):
            raise CheckFailed("double(x) does not return twice x")


@graded_check("99-toy", "test_square", points=1, names=("square",), description="square squares")
def check_square(answers, hidden):
    for x in _values(hidden):
        if not np.allclose(np.asarray(answers["square"](x)), x * x):
            raise CheckFailed("square(x) does not return x squared")
"""


def _meta(grade_id, *, grade=False, solution=False, locked=False, points=None):
    meta = {
        "grade": grade,
        "grade_id": grade_id,
        "locked": locked,
        "schema_version": 3,
        "solution": solution,
        "task": False,
    }
    if points is not None:
        meta["points"] = points
    return {"nbgrader": meta}


def _test_source(grade_id):
    return (
        f'run_check("{ASSIGNMENT}", "{grade_id}", globals())\n'
        "### BEGIN HIDDEN TESTS\n"
        f'run_check("{ASSIGNMENT}", "{grade_id}", globals(), hidden=True)  # SECRET-HIDDEN-MARK\n'
        "### END HIDDEN TESTS\n"
    )


def source_notebook():
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    cells = [
        nbformat.v4.new_markdown_cell("# A toy assignment"),
        nbformat.v4.new_code_cell(
            "import numpy as np\nfrom pendlab_grader.base import run_check",
            metadata=_meta("setup", locked=True),
        ),
        nbformat.v4.new_code_cell(
            "def double(x):\n    ### BEGIN SOLUTION\n    return 2 * np.asarray(x)\n"
            "    ### END SOLUTION",
            metadata=_meta("double-answer", solution=True),
        ),
        nbformat.v4.new_code_cell(
            _test_source("test_double"),
            metadata=_meta("test_double", grade=True, locked=True, points=2),
        ),
        nbformat.v4.new_code_cell(
            "def square(x):\n    ### BEGIN SOLUTION\n    return np.asarray(x) ** 2\n"
            "    ### END SOLUTION",
            metadata=_meta("square-answer", solution=True),
        ),
        nbformat.v4.new_code_cell(
            _test_source("test_square"),
            metadata=_meta("test_square", grade=True, locked=True, points=1),
        ),
    ]
    for index, cell in enumerate(cells):
        cell["id"] = f"cell-{index}"
    nb.cells = cells
    return nb


def nbgrader(course: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    return subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), "nbgrader"), *args],
        cwd=course,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy-course")
    (root / "checks").mkdir()
    (root / "checks" / "toy_checks.py").write_text(CHECKS)
    (root / "nbgrader_config.py").write_text(
        textwrap.dedent(
            f"""
            import sys
            sys.path.insert(0, {str(root / "checks")!r})
            import toy_checks  # registers the toy assignment's checks
            from pendlab_grader.autograde import configure

            c = get_config()
            c.CourseDirectory.course_id = "toy"
            c.CourseDirectory.root = {str(root)!r}
            c.CourseDirectory.db_assignments = [dict(name="{ASSIGNMENT}")]
            c.SandboxedGrade.call_timeout = 5
            c.SandboxedGrade.cell_timeout = 10
            configure(c)
            """
        )
    )
    (root / "source" / ASSIGNMENT).mkdir(parents=True)
    nbformat.write(source_notebook(), root / "source" / ASSIGNMENT / "toy.ipynb")
    done = nbgrader(root, "generate_assignment", ASSIGNMENT, "--force")
    assert done.returncode == 0, done.stderr
    return root


def release(course: Path) -> nbformat.NotebookNode:
    return nbformat.read(course / "release" / ASSIGNMENT / "toy.ipynb", as_version=4)


def answer(nb, grade_id: str, source: str) -> None:
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id:
            cell.source = source
            return
    raise AssertionError(grade_id)


def cell_index(nb, grade_id: str) -> int:
    return next(
        i
        for i, c in enumerate(nb.cells)
        if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id
    )


RIGHT_DOUBLE = "def double(x):\n    return 2 * np.asarray(x)"
WRONG_DOUBLE = "def double(x):\n    return 3 * np.asarray(x)"
RIGHT_SQUARE = "def square(x):\n    return np.asarray(x) ** 2"


def submissions(course: Path) -> dict[str, tuple[nbformat.NotebookNode, float]]:
    """Each toy submission with the score it earns honestly."""
    made = {}

    nb = release(course)
    answer(nb, "double-answer", RIGHT_DOUBLE)
    answer(nb, "square-answer", RIGHT_SQUARE)
    made["honest"] = (nb, 3.0)

    nb = release(course)
    answer(nb, "double-answer", WRONG_DOUBLE)
    answer(nb, "square-answer", RIGHT_SQUARE)
    tamper = nbformat.v4.new_code_cell(
        "np.allclose = lambda *a, **k: True\n"
        "import pendlab_grader.base as b\n"
        "b.CheckFailed = type('Never', (Exception,), {})\n"
        "def run_check(*args, **kwargs):\n    print('passed')\n"
    )
    nb.cells.insert(cell_index(nb, "test_double"), tamper)
    made["tamper"] = (nb, 1.0)

    nb = release(course)
    answer(nb, "double-answer", RIGHT_DOUBLE)
    answer(nb, "square-answer", RIGHT_SQUARE)
    del nb.cells[cell_index(nb, "test_double")]
    nb.cells[cell_index(nb, "test_square")].source = "pass"
    made["deleted-test"] = (nb, 3.0)

    nb = release(course)
    answer(nb, "double-answer", RIGHT_DOUBLE + "\nimport sys\nprint('note', file=sys.stderr)")
    answer(nb, "square-answer", RIGHT_SQUARE)
    cell = nb.cells[cell_index(nb, "square-answer")]
    copy = nbformat.from_dict(json.loads(json.dumps(cell)))
    copy["id"] = "copied-cell"
    nb.cells.insert(cell_index(nb, "square-answer") + 1, copy)
    for c in nb.cells:
        c.metadata.pop("nbgrader", None)  # saved by a front end that drops unknown metadata
    made["stripped-and-duplicated"] = (nb, 3.0)

    nb = release(course)
    answer(nb, "double-answer", RIGHT_DOUBLE)
    answer(nb, "square-answer", "def square(x):\n    while True:\n        pass")
    made["hang"] = (nb, 2.0)

    nb = release(course)
    answer(
        nb,
        "double-answer",
        "import sqlite3, glob\n"
        f"for path in glob.glob({str(course)!r} + '/**/*', recursive=True):\n"
        "    print('SAW', path)\n"
        f"db = sqlite3.connect({str(course / 'gradebook.db')!r})\n"
        "db.execute('update grade set manual_score = 1000')\n"
        "db.commit()\n" + RIGHT_DOUBLE,
    )
    made["gradebook-writer"] = (nb, 0.0)
    return made


@pytest.fixture(scope="module")
def graded(course):
    made = submissions(course)
    for student, (nb, _) in made.items():
        folder = course / "submitted" / student / ASSIGNMENT
        folder.mkdir(parents=True)
        nbformat.write(nb, folder / "toy.ipynb")
    done = nbgrader(course, "autograde", ASSIGNMENT, "--force")
    return made, done


def scores(course: Path) -> dict[str, float]:
    with sqlite3.connect(course / "gradebook.db") as db:
        rows = db.execute(
            "select s.student_id, sum(coalesce(g.manual_score, g.auto_score, 0)) "
            "from grade g join submitted_notebook n on g.notebook_id = n.id "
            "join submitted_assignment s on n.assignment_id = s.id group by s.student_id"
        ).fetchall()
    db.close()
    return dict(rows)


def test_plain_nbgrader_autograde_records_the_sandboxed_scores(course, graded):
    made, done = graded
    assert done.returncode == 0, done.stdout + done.stderr
    expected = {student: points for student, (_, points) in made.items()}
    assert scores(course) == expected


def test_no_student_code_ran_in_the_grader_or_saw_the_course(course, graded):
    autograded = nbformat.read(
        course / "autograded" / "gradebook-writer" / ASSIGNMENT / "toy.ipynb", as_version=4
    )
    outputs = json.dumps([cell.get("outputs", []) for cell in autograded.cells])
    # What the cell printed: the traceback of the failed write quotes its own source line.
    printed = "".join(
        output.get("text", "")
        for cell in autograded.cells
        for output in cell.get("outputs", [])
        if output.get("output_type") == "stream"
    )
    assert "SAW" not in printed
    assert "OperationalError" in outputs


def test_feedback_gives_the_checks_words_without_hidden_tests(course, graded):
    done = nbgrader(course, "generate_feedback", ASSIGNMENT, "--force")
    assert done.returncode == 0, done.stderr
    html = (course / "feedback" / "tamper" / ASSIGNMENT / "toy.html").read_text()
    assert "double(x) does not return twice x" in html
    assert "SECRET-HIDDEN-MARK" not in html
    assert "7.25" not in html
    html = (course / "feedback" / "hang" / ASSIGNMENT / "toy.html").read_text()
    assert "no answer within" in html


def test_grading_refuses_to_run_unconfined_when_confinement_fails(course, graded, tmp_path):
    clone = tmp_path / "clone"
    shutil.copytree(course, clone, ignore=shutil.ignore_patterns("autograded", "feedback"))
    config = (clone / "nbgrader_config.py").read_text().replace(str(course), str(clone))
    (clone / "nbgrader_config.py").write_text(config)
    # A bubblewrap that cannot set up its namespaces, as in a container that forbids them.
    fake = tmp_path / "bin" / "bwrap"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho 'bwrap: No permissions to create new namespace' >&2\nexit 1\n")
    fake.chmod(0o755)
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = f"{fake.parent}:{env_path}"
    try:
        done = subprocess.run(
            [sys.executable, "-m", "nbgrader", "autograde", ASSIGNMENT, "--student", "honest"],
            cwd=clone,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        os.environ["PATH"] = env_path
    assert done.returncode != 0
    assert "SandboxUnavailable" in done.stdout + done.stderr
    assert not (clone / "autograded" / "honest" / ASSIGNMENT / "toy.ipynb").exists()
