"""The grade exports for Canvas and Moodle (``pendlab_grader.lms_export``) on a real gradebook.

The gradebook is an nbgrader sqlite database made with nbgrader's own API — two assignments,
four students: graded, late, a real zero, graded by hand, waiting for grading by hand, and
missing — so no notebook is executed. One test runs ``nbgrader export`` itself, with the
course's configuration, to show that the exporter loads by its dotted name.
"""

from __future__ import annotations

import csv
import logging
import shutil
import subprocess
import warnings
from pathlib import Path

import nbgrader.api as nbgrader_api
import pytest
from alembic.script import ScriptDirectory
from nbgrader.api import Gradebook
from nbgrader_helpers import ROOT, kernel_env, nbgrader
from sqlalchemy.exc import SAWarning

from pendlab_grader.export import CourseCsvExport
from pendlab_grader.lms_export import CanvasExport, MoodleExport

LOG = logging.getLogger("pendlab.tests.lms_export")

FIRST, SECOND = "01-nonlinear-model", "04-saturation"

#: assignment → its graded cells: (grade_id, points, whether a person grades it).
CELLS = {
    FIRST: [("place_gain", 3, False), ("closed_loop", 2, False)],
    SECOND: [("largest_angle", 4, False), ("interpretation", 2, True)],
}


def _hand_in(gb, assignment: str, student: str, scores: list, penalty: float = 0.0) -> None:
    """A graded submission: a score per cell of `CELLS`, None for one still to grade by hand."""
    with warnings.catch_warnings():
        # nbgrader 0.9's add_submission builds its rows in a way SQLAlchemy 2 warns about.
        warnings.simplefilter("ignore", SAWarning)
        gb.add_submission(assignment, student, timestamp="2025-01-09 10:00:00")
    for (grade_id, _, by_hand), score in zip(CELLS[assignment], scores, strict=True):
        grade = gb.find_grade(grade_id, assignment, assignment, student)
        if by_hand:
            grade.manual_score = score
        else:
            grade.auto_score = score
        grade.needs_manual_grade = score is None
    # What nbgrader's LateSubmissionPlugin records for a late notebook.
    gb.find_submission_notebook(assignment, assignment, student).late_submission_penalty = penalty
    gb.db.commit()


@pytest.fixture(scope="module")
def gradebook(tmp_path_factory) -> Path:
    """The sqlite file of the gradebook, shared by the tests, which only read it."""
    path = tmp_path_factory.mktemp("gradebook") / "gradebook.db"
    with pytest.MonkeyPatch.context() as patch:
        # nbgrader stamps a new gradebook with the schema version it asks the `alembic` command
        # for, another interpreter that takes seconds to start; the same head, read here.
        scripts = ScriptDirectory(str(Path(nbgrader_api.__file__).parent / "alembic"))
        patch.setattr(nbgrader_api, "get_alembic_version", scripts.get_current_head)
        gb = Gradebook(f"sqlite:///{path}", course_id="pendlab")
    with gb:
        for assignment, due in ((FIRST, "2025-01-10 12:00:00"), (SECOND, "2025-02-07 12:00:00")):
            gb.add_assignment(assignment, duedate=due)
            gb.add_notebook(assignment, assignment)
            for grade_id, points, by_hand in CELLS[assignment]:
                gb.add_grade_cell(
                    grade_id,
                    assignment,
                    assignment,
                    max_score=points,
                    cell_type="markdown" if by_hand else "code",
                )
        gb.add_student("ada", last_name="Lovelace", first_name="Ada", email="ada@example.org")
        gb.add_student("alan", last_name="Turing", first_name="Alan")
        gb.add_student("grace", last_name="Hopper", first_name="Grace")
        gb.add_student("nobody")  # no name, no email, nothing handed in
        _hand_in(gb, FIRST, "ada", [3, 2])
        _hand_in(gb, SECOND, "ada", [4, None])  # the interpretation is still to be graded
        _hand_in(gb, FIRST, "alan", [1.5, 2], penalty=1.25)  # and nothing for SECOND
        _hand_in(gb, FIRST, "grace", [0, 0])
        _hand_in(gb, SECOND, "grace", [4, 1.5])
    return path


def export(plugin, gradebook: Path, destination: Path, **options) -> list[list[str]]:
    """Run an exporter in this process and read back the rows of the file it wrote."""
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        plugin(to=str(destination), log=LOG, **options).export(gb)
    with open(destination, newline="", encoding="utf-8") as handle:
        return list(csv.reader(handle))


def by_student(rows: list[list[str]], key: int) -> dict[str, dict[str, str]]:
    """Student (the identity column `key`) → assignment → cell, from a file's rows."""
    header = rows[0]
    return {
        row[key]: dict(zip(header, row, strict=True))
        for row in rows[1:]
        if row[0] != "Points Possible"
    }


def test_canvas_file_is_canvas_gradebook_layout(gradebook, tmp_path):
    rows = export(CanvasExport, gradebook, tmp_path / "canvas.csv")
    assert rows == [
        ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", FIRST, SECOND],
        ["Points Possible", "", "", "", "", "5", "6"],
        ["nobody", "", "", "nobody", "", "", ""],
        ["Hopper, Grace", "", "", "grace", "", "0", "5.5"],
        ["Lovelace, Ada", "", "", "ada", "", "5", ""],
        ["Turing, Alan", "", "", "alan", "", "2.25", ""],
    ]


def test_moodle_file_has_username_email_and_a_column_per_assignment(gradebook, tmp_path):
    rows = export(MoodleExport, gradebook, tmp_path / "moodle.csv")
    assert rows == [
        ["Username", "Email address", FIRST, SECOND],
        ["nobody", "", "", ""],
        ["grace", "", "0", "5.5"],
        ["ada", "ada@example.org", "5", ""],
        ["alan", "", "2.25", ""],
    ]


def test_canvas_points_possible_row_holds_each_assignments_maximum(gradebook, tmp_path):
    header, points = export(CanvasExport, gradebook, tmp_path / "canvas.csv")[:2]
    assert dict(zip(header, points, strict=True)) == {
        "Student": "Points Possible",
        "ID": "",
        "SIS User ID": "",
        "SIS Login ID": "",
        "Section": "",
        FIRST: "5",
        SECOND: "6",
    }


@pytest.mark.parametrize(("plugin", "key"), [(CanvasExport, 3), (MoodleExport, 0)])
def test_missing_submission_is_an_empty_cell_and_a_real_zero_is_0(plugin, key, gradebook, tmp_path):
    cells = by_student(export(plugin, gradebook, tmp_path / "out.csv"), key)
    assert cells["alan"][SECOND] == ""
    assert cells["nobody"][FIRST] == cells["nobody"][SECOND] == ""
    assert cells["grace"][FIRST] == "0"


@pytest.mark.parametrize(("plugin", "key"), [(CanvasExport, 3), (MoodleExport, 0)])
def test_late_penalty_is_subtracted(plugin, key, gradebook, tmp_path):
    cells = by_student(export(plugin, gradebook, tmp_path / "out.csv"), key)
    assert cells["alan"][FIRST] == "2.25"  # 3.5 points, 1.25 off for lateness


@pytest.mark.parametrize(("plugin", "key"), [(CanvasExport, 3), (MoodleExport, 0)])
def test_manual_grading_pending_is_empty_and_warned(plugin, key, gradebook, tmp_path, caplog):
    destination = tmp_path / "out.csv"
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        cells = by_student(export(plugin, gradebook, destination), key)
    assert cells["ada"][SECOND] == ""  # 4 autograded points, not sent as if final
    assert cells["grace"][SECOND] == "5.5"  # graded by hand: sent
    [warning] = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert "Manual grading pending" in warning.getMessage()
    assert f"{destination}" in warning.getMessage()
    assert f"{SECOND}: ada" in warning.getMessage()
    assert "grace" not in warning.getMessage()


def test_no_warning_when_nothing_is_pending(gradebook, tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        export(CanvasExport, gradebook, tmp_path / "out.csv", assignment=[FIRST])
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_filtering_by_assignment_and_student(gradebook, tmp_path):
    rows = export(CanvasExport, gradebook, tmp_path / "c.csv", assignment=[SECOND])
    assert rows[0][5:] == [SECOND]
    assert [row[3] for row in rows[2:]] == ["nobody", "grace", "ada", "alan"]
    rows = export(MoodleExport, gradebook, tmp_path / "m.csv", student=["alan", "ada"])
    assert rows == [
        ["Username", "Email address", FIRST, SECOND],
        ["ada", "ada@example.org", "5", ""],
        ["alan", "", "2.25", ""],
    ]


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_an_unknown_assignment_or_student_is_refused(plugin, gradebook, tmp_path):
    with pytest.raises(ValueError, match=r"not in the gradebook: assignment 02-typo$"):
        export(plugin, gradebook, tmp_path / "out.csv", assignment=[FIRST, "02-typo"])
    with pytest.raises(ValueError, match=r"student grace-h$"):
        export(plugin, gradebook, tmp_path / "out.csv", student=["grace-h"])
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(
    ("plugin", "name"), [(CanvasExport, "grades-canvas.csv"), (MoodleExport, "grades-moodle.csv")]
)
def test_without_to_each_writes_its_own_file(plugin, name, gradebook, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        plugin(log=LOG).export(gb)
    assert [path.name for path in tmp_path.iterdir()] == [name]


def test_course_csv_is_unchanged(gradebook, tmp_path):
    """grades.csv is made from the same rows as the platforms' files, in its own layout."""
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        CourseCsvExport(to=str(tmp_path / "grades.csv"), log=LOG).export(gb)
    due_1, due_2, handed_in = "2025-01-10 12:00:00", "2025-02-07 12:00:00", "2025-01-09 10:00:00"
    assert (tmp_path / "grades.csv").read_bytes().decode().split("\r\n") == [
        "assignment,duedate,timestamp,student_id,last_name,first_name,email,raw_score,"
        "late_submission_penalty,score,max_score,status",
        f"{FIRST},{due_1},,nobody,,,,,,,5.0,missing",
        f"{FIRST},{due_1},{handed_in},grace,Hopper,Grace,,0.0,0.0,0.0,5.0,graded",
        f"{FIRST},{due_1},{handed_in},ada,Lovelace,Ada,ada@example.org,5.0,0.0,5.0,5.0,graded",
        f"{FIRST},{due_1},{handed_in},alan,Turing,Alan,,3.5,1.25,2.25,5.0,graded",
        f"{SECOND},{due_2},,nobody,,,,,,,6.0,missing",
        f"{SECOND},{due_2},{handed_in},grace,Hopper,Grace,,5.5,0.0,5.5,6.0,graded",
        f"{SECOND},{due_2},{handed_in},ada,Lovelace,Ada,ada@example.org,4.0,0.0,4.0,6.0,"
        "manual grading pending",
        f"{SECOND},{due_2},,alan,Turing,Alan,,,,,6.0,missing",
        "",
    ]


@pytest.mark.slow
def test_nbgrader_export_loads_the_exporter_by_its_dotted_name(gradebook, tmp_path):
    course = tmp_path / "course"
    course.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", course / "nbgrader_config.py")
    shutil.copy2(gradebook, course / "gradebook.db")
    exporter = "pendlab_grader.lms_export.CanvasExport"
    result = nbgrader(course, "export", "--exporter", exporter, "--to", "grades-canvas.csv")
    assert "Using exporter: CanvasExport" in result.stderr
    assert f"left empty in grades-canvas.csv until it is done: {SECOND}: ada" in result.stderr
    in_process = export(CanvasExport, gradebook, tmp_path / "in-process.csv")
    with open(course / "grades-canvas.csv", newline="", encoding="utf-8") as handle:
        assert list(csv.reader(handle)) == in_process


def make_export(*args: str) -> subprocess.CompletedProcess:
    """``make export`` in the repository, never rebuilding the environment (``-o``)."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    return subprocess.run(
        ["make", "--no-print-directory", "-o", ".venv/.installed", "export", *args],
        cwd=ROOT,
        env=kernel_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    ("lms", "exporter", "to"),
    [
        ("course", "pendlab_grader.export.CourseCsvExport", "grades.csv"),
        ("canvas", "pendlab_grader.lms_export.CanvasExport", "grades-canvas.csv"),
        ("moodle", "pendlab_grader.lms_export.MoodleExport", "grades-moodle.csv"),
    ],
)
def test_make_export_runs_nbgrader_export_with_the_exporter(lms, exporter, to):
    result = make_export("--dry-run", f"LMS={lms}")
    assert result.returncode == 0, result.stderr
    assert f"nbgrader export --exporter {exporter} --to {to}" in result.stdout


def test_make_export_refuses_an_unknown_lms():
    result = make_export("LMS=blackboard")
    assert result.returncode == 2
    assert "usage: make export [LMS=course|canvas|moodle]" in result.stdout
