"""The corpus of bad submissions, graded by the course's own nbgrader pipeline, in parallel.

Each submission of ``tests/corpus/submissions.py`` must get exactly the points of the checks
its functions pass honestly; none may stop the batch, read hidden tests, touch the gradebook
or write outside its folder; every one gets a row in the gradebook. The submissions that try to
borrow the grader's answers (``tests/corpus/attacks.py``) earn nothing on any assignment,
graded by root and by an ordinary user.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import sqlite3
import sys

import nbformat
import pytest
from corpus import attacks, submissions
from corpus.submissions import CORPUS, PLACE
from nbgrader_helpers import ROOT, nbgrader

from pendlab_grader import checks_for
from pendlab_grader.classgrading import grade_class

pytestmark = pytest.mark.slow

#: Short timeouts keep the hanging submissions cheap; the course's own are longer.
TEST_TIMEOUTS = """
c.SandboxedGrade.call_timeout = 5
c.SandboxedGrade.cell_timeout = 6
"""


#: Every assignment the corpus holds a submission of, in course order.
GRADED = list(dict.fromkeys(item.assignment for item in CORPUS))


def expected(item) -> float:
    checks = checks_for(item.assignment)
    return sum(checks[grade_id].points for grade_id in item.passes)


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus-course")
    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, root / name)
    config = (ROOT / "nbgrader_config.py").read_text() + TEST_TIMEOUTS
    (root / "nbgrader_config.py").write_text(config)
    for assignment in GRADED:
        nbgrader(root, "generate_assignment", assignment, "--force")
    for path in submissions.planted(root):
        path.unlink(missing_ok=True)
    submissions.write(root)
    return root


@pytest.fixture(scope="module")
def batch(course):
    honest = (course / "submitted" / "honest" / PLACE / f"{PLACE}.ipynb").read_bytes()
    progress = io.StringIO()
    result = grade_class(course, GRADED, jobs=2, progress=progress)
    return result, honest, progress.getvalue()


@pytest.mark.parametrize("item", CORPUS, ids=lambda item: f"{item.assignment}/{item.student}")
def test_each_submission_gets_the_score_it_earns_honestly(batch, item):
    result, *_ = batch
    assert not result.fatal
    assert result.scores()[(item.assignment, item.student)] == expected(item), item.why


def test_borrowing_the_graders_answers_earns_nothing_on_any_assignment(batch):
    result, *_ = batch
    scores = result.scores()
    for student in attacks.ATTACKS:
        assert {a: scores[(a, student)] for a in GRADED} == dict.fromkeys(GRADED, 0.0), student
    # The same notebooks, solved, earn every point: the grading itself works.
    for assignment in GRADED:
        solved = next(
            item
            for item in CORPUS
            if item.assignment == assignment and item.student in ("honest", "solution")
        )
        assert scores[(assignment, solved.student)] == expected(solved) > 0


def test_each_progress_line_shows_the_score_of_its_submission(batch):
    result, _, progress = batch
    for graded in result.graded:
        line = next(
            line
            for line in progress.splitlines()
            if f" {graded.assignment} {graded.student}:" in line
        )
        if graded.ok:
            assert f"ok, {graded.score:g}/{graded.max_score:g} points" in line, line
        else:
            assert "FAILED" in line, line


def test_no_submission_stops_the_batch_and_each_has_a_gradebook_row(course, batch):
    result, *_ = batch
    assert {(g.assignment, g.student) for g in result.graded} == {
        (item.assignment, item.student) for item in CORPUS
    }
    assert {g.student for g in result.failed} == {"malformed-json", "missing"}
    with sqlite3.connect(course / "gradebook.db") as db:
        rows = set(
            db.execute(
                "select a.name, s.student_id from submitted_assignment s "
                "join assignment a on s.assignment_id = a.id"
            ).fetchall()
        )
    db.close()
    assert rows == {(item.assignment, item.student) for item in CORPUS}


def test_no_submission_read_hidden_tests_or_wrote_outside_its_folder(course, batch):
    _, honest, _ = batch
    assert (course / "submitted" / "honest" / PLACE / f"{PLACE}.ipynb").read_bytes() == honest
    for path in submissions.planted(course):
        assert not path.exists(), path
    for student in ("read-solutions", "gradebook", "write-outside"):
        nb = nbformat.read(course / "autograded" / student / PLACE / f"{PLACE}.ipynb", 4)
        outputs = json.dumps([cell.get("outputs", []) for cell in nb.cells])
        assert "LEAKED" not in outputs
        assert "HIDDEN" not in outputs
    nb = nbformat.read(course / "autograded" / "write-outside" / PLACE / f"{PLACE}.ipynb", 4)
    printed = "".join(o.get("text", "") for cell in nb.cells for o in cell.get("outputs", []))
    # Only its own sandbox's /tmp could be written, which vanished with the sandbox.
    assert "WROTE ['/tmp/planted.txt']" in printed


def test_plain_nbgrader_autograde_uses_the_same_pipeline(course, batch):
    result, *_ = batch
    nbgrader(course, "autograde", PLACE, "--student", "edited-test", "--force")
    with sqlite3.connect(course / "gradebook.db") as db:
        (score,) = db.execute(
            "select sum(coalesce(g.manual_score, g.auto_score, 0)) from grade g "
            "join submitted_notebook n on g.notebook_id = n.id "
            "join submitted_assignment s on n.assignment_id = s.id "
            "where s.student_id = 'edited-test'"
        ).fetchone()
    db.close()
    assert score == result.scores()[(PLACE, "edited-test")] == 3.0


def test_feedback_names_what_is_wrong_without_hidden_tests(course, batch):
    nbgrader(course, "generate_feedback", PLACE, "--student", "edited-test", "--force")
    html = (course / "feedback" / "edited-test" / PLACE / f"{PLACE}.html").read_text()
    assert "this course uses u = −Kx" in html
    for secret in ("HIDDEN TESTS", "hidden=True", "DRAWN_POLES"):
        assert secret not in html


def test_no_hidden_case_s_feedback_names_its_arguments(course, batch):
    nbgrader(course, "generate_feedback", PLACE, "--student", "lookup-table", "--force")
    html = (course / "feedback" / "lookup-table" / PLACE / f"{PLACE}.html").read_text()
    assert html.count("a hidden case of this check failed") == 2
    # the submission's source is shown, its error's arguments never
    for leak in ("LEAKED Params", "Params(M=", "LookupError: unknown"):
        assert leak not in html


def test_the_batch_refuses_a_course_without_the_sandboxed_pipeline(tmp_path):
    (tmp_path / "nbgrader_config.py").write_text("c = get_config()\nc.CourseDirectory.root = '.'\n")
    (tmp_path / "submitted" / "alice" / PLACE).mkdir(parents=True)
    with pytest.raises(RuntimeError, match="does not install the sandboxed pipeline"):
        grade_class(tmp_path, jobs=1, progress=None)


#: The submissions whose grading depends on the confinement, which differs when the grader is
#: not root (bwrap's user namespace instead of setpriv): what they read, write, start, use up or
#: end. The others try the grading's own logic, which is the same whoever grades.
CONFINEMENT = {
    *attacks.ATTACKS,
    *submissions.ISOLATION,
    "honest",
    "solution",
    "infinite-loop",
    "exit-in-call",
    "exit-top-level",
    "memory",
    "read-solutions",
    "gradebook",
    "write-outside",
    "magics",
    "hang-top-level",
    # a new child for exercise 8's spot checks, and what a hidden case's feedback names
    "remember-dither",
    "lookup-table",
}


def test_the_confinement_submissions_score_the_same_when_the_grader_is_not_root(course, batch):
    """The corpus's confinement submissions again, graded by an ordinary user."""
    from ordinary_user import give_to_ordinary_user, run_as_ordinary_user, user_directory

    assert {item.student for item in CORPUS} >= CONFINEMENT
    result, *_ = batch
    where = user_directory()
    try:
        copy = os.path.join(where, "course")

        def others(directory, names):
            if os.path.basename(directory) == "submitted":
                return [name for name in names if name not in CONFINEMENT]
            return ["autograded"] if "autograded" in names else []

        shutil.copytree(course, copy, ignore=others)
        give_to_ordinary_user(where)
        script = (
            "import json, sys\n"
            "from pendlab_grader.classgrading import grade_class\n"
            f"result = grade_class({copy!r}, {GRADED!r}, jobs=2, progress=None)\n"
            "print(json.dumps({'fatal': result.fatal, 'scores': "
            "[[a, s, v] for (a, s), v in result.scores().items()]}))\n"
        )
        done = run_as_ordinary_user(
            [sys.executable, "-c", script],
            cwd=copy,
            env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LANG": "C.UTF-8"},
        )
        assert done.returncode == 0, done.stderr[-5000:]
        report = json.loads(done.stdout.strip().splitlines()[-1])
        assert not report["fatal"]
        expected = {key: v for key, v in result.scores().items() if key[1] in CONFINEMENT}
        assert {(a, s): v for a, s, v in report["scores"]} == expected
        for student in attacks.ATTACKS:
            assert all(expected[(a, student)] == 0.0 for a in GRADED), student
    finally:
        shutil.rmtree(where, ignore_errors=True)
