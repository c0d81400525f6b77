"""The grade exports for Canvas and Moodle (``pendlab_grader.lms_export``) on a real gradebook.

The gradebook is an nbgrader sqlite database made with nbgrader's own API — three assignments,
the third without submissions; four students of the roster: graded, late, a real zero, graded
by hand and then marked for review again by a re-autograde, waiting for grading by hand, and
missing; and one gradebook student the roster does not have — so no notebook is executed. The
roster is the course's ``roster.csv`` as ``pendlab_grader.roster`` writes it. One test runs
``nbgrader export`` itself, with the course's configuration, to show that the exporter loads by
its dotted name.

What the files are checked against — the rows each platform's importer reads, and why a
student without a grade has no row — is in ``tests/test_term.py`` and the exporters' module
docstring.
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

from pendlab_grader.export import CourseCsvExport, grade_rows
from pendlab_grader.lms_export import CanvasExport, MoodleExport
from pendlab_grader.roster import Roster, RosterStudent, write_roster

LOG = logging.getLogger("pendlab.tests.lms_export")

FIRST, SECOND, LATER = "01-nonlinear-model", "04-saturation", "08-swing-up"

#: assignment → its graded cells: (grade_id, points, whether a person grades it).
CELLS = {
    FIRST: [("place_gain", 3, False), ("closed_loop", 2, False)],
    SECOND: [("largest_angle", 4, False), ("interpretation", 2, True)],
    LATER: [("swing_up_controller", 4, False)],
}

ROSTER = Roster(
    (
        RosterStudent(
            "ada", "101", "U1", "ALovelace", "Lovelace, Ada", "Ada", "Lovelace", "ada@example.org"
        ),
        RosterStudent("alan", "102", "", "aturing", "Turing, Alan", "Alan", "Turing", "", "B"),
        RosterStudent("grace", "103", "U3", "ghopper", "Hopper, Grace", "Grace", "Hopper", "g@x.y"),
        RosterStudent("nobody", "104", "U4", "nobody", "", "", "", "nobody@example.org"),
    )
)


def _hand_in(
    gb, assignment: str, student: str, scores: list, penalty: float = 0.0, review: bool = False
) -> None:
    """A graded submission: a score per cell of `CELLS`, None for one still to grade by hand.

    With `review`, a cell graded by hand is marked as needing a manual grade again, as nbgrader
    marks it at every autograde after the first (``SaveAutoGrades``).
    """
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
        grade.needs_manual_grade = score is None or (by_hand and review)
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
        for assignment, due in (
            (FIRST, "2025-01-10 12:00:00"),
            (SECOND, "2025-02-07 12:00:00"),
            (LATER, "2025-03-07 12:00:00"),
        ):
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
        gb.add_student("adamsalice")  # filed under a Canvas slug: not in the roster
        _hand_in(gb, FIRST, "ada", [3, 2])
        _hand_in(gb, SECOND, "ada", [4, None])  # the interpretation is still to be graded
        _hand_in(gb, FIRST, "alan", [1.5, 2], penalty=1.25)  # and nothing for SECOND
        _hand_in(gb, FIRST, "grace", [0, 0])
        _hand_in(gb, SECOND, "grace", [4, 1.5], review=True)  # graded by hand, re-autograded
        _hand_in(gb, FIRST, "adamsalice", [3, 2])
    return path


@pytest.fixture(scope="module")
def roster(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("roster") / "roster.csv"
    write_roster(ROSTER, path)
    return path


def identifier_kw(plugin) -> dict:
    """Moodle by username (alan has no email); Canvas needs nothing."""
    return {"identifier": "username"} if plugin is MoodleExport else {}


def export(plugin, gradebook: Path, roster: Path, to: Path, **options) -> dict[str, list]:
    """Run an exporter in this process: each file it wrote (by name) → its rows."""
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        plugin(to=str(to), roster=str(roster), log=LOG, **options).export(gb)
    written = {}
    for path in sorted(to.parent.glob(f"{to.stem}-*.csv")):
        with open(path, newline="", encoding="utf-8") as handle:
            written[path.name] = list(csv.reader(handle))
    return written


def test_canvas_file_per_graded_assignment_with_the_rosters_identities(gradebook, roster, tmp_path):
    files = export(CanvasExport, gradebook, roster, tmp_path / "canvas.csv")
    header = ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]
    assert files == {
        f"canvas-{FIRST}.csv": [
            [*header, FIRST],
            ["Points Possible", "", "", "", "", "5"],
            ["Lovelace, Ada", "101", "U1", "ALovelace", "", "5"],
            ["Turing, Alan", "102", "", "aturing", "B", "2.25"],
            ["Hopper, Grace", "103", "U3", "ghopper", "", "0"],
        ],
        f"canvas-{SECOND}.csv": [
            [*header, SECOND],
            ["Points Possible", "", "", "", "", "6"],
            ["Hopper, Grace", "103", "U3", "ghopper", "", "5.5"],
        ],
    }


def test_moodle_file_has_the_chosen_identifier_and_the_grade(gradebook, roster, tmp_path):
    files = export(MoodleExport, gradebook, roster, tmp_path / "m.csv", identifier="username")
    assert files == {
        f"m-{FIRST}.csv": [
            ["Username", FIRST],
            ["ALovelace", "5"],
            ["aturing", "2.25"],
            ["ghopper", "0"],
        ],
        f"m-{SECOND}.csv": [["Username", SECOND], ["ghopper", "5.5"]],
    }
    files = export(
        MoodleExport,
        gradebook,
        roster,
        tmp_path / "i.csv",
        identifier="idnumber",
        assignment=[SECOND],
    )
    assert files == {f"i-{SECOND}.csv": [["ID number", SECOND], ["U3", "5.5"]]}


def test_moodle_refuses_a_row_without_its_identifier(gradebook, roster, tmp_path):
    """Moodle keeps the previous row's user for a row whose identifier is empty."""
    with pytest.raises(ValueError, match=rf"{FIRST}: .*alan \(no email in the roster"):
        export(MoodleExport, gradebook, roster, tmp_path / "m.csv")
    assert not list(tmp_path.iterdir())  # not even the file of SECOND, which could be made
    files = export(MoodleExport, gradebook, roster, tmp_path / "s.csv", assignment=[SECOND])
    assert files == {f"s-{SECOND}.csv": [["Email address", SECOND], ["g@x.y", "5.5"]]}


def test_canvas_refuses_a_row_it_could_not_match(gradebook, tmp_path):
    bare = tmp_path / "roster.csv"
    write_roster(Roster((RosterStudent("grace", sortable_name="Hopper, Grace"),)), bare)
    with pytest.raises(ValueError, match=r"grace \(no Canvas ID, SIS User ID or SIS Login ID"):
        export(CanvasExport, gradebook, bare, tmp_path / "c.csv", assignment=[SECOND])


def test_a_manual_score_marked_for_review_again_is_exported(gradebook, roster, tmp_path):
    """A re-autograde marks grace's graded interpretation as needing a manual grade again."""
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        assert gb.find_grade("interpretation", SECOND, SECOND, "grace").needs_manual_grade
        [row] = grade_rows(gb, [SECOND], ["grace"])
    assert (row["status"], row["score"]) == ("graded", 5.5)
    files = export(CanvasExport, gradebook, roster, tmp_path / "c.csv", assignment=[SECOND])
    assert files[f"c-{SECOND}.csv"][2][-1] == "5.5"


@pytest.mark.parametrize(("plugin", "key"), [(CanvasExport, 1), (MoodleExport, 0)])
def test_missing_submission_has_no_row_unless_sent_as_zero(
    plugin, key, gradebook, roster, tmp_path
):
    files = export(plugin, gradebook, roster, tmp_path / "a.csv", **identifier_kw(plugin))
    second = {row[key] for row in files[f"a-{SECOND}.csv"][1:]}
    assert not {"102", "aturing"} & second  # alan handed nothing in
    files = export(
        plugin, gradebook, roster, tmp_path / "z.csv", **identifier_kw(plugin), missing_as_zero=True
    )
    rows = {row[key]: row[-1] for row in files[f"z-{SECOND}.csv"][1:]}
    alan, nobody = ("102", "104") if plugin is CanvasExport else ("aturing", "nobody")
    assert rows[alan] == rows[nobody] == "0"
    assert not {"ALovelace", "101"} & set(rows)  # ada's is pending, not missing: still no row


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_late_penalty_is_subtracted(plugin, gradebook, roster, tmp_path):
    files = export(plugin, gradebook, roster, tmp_path / "a.csv", **identifier_kw(plugin))
    assert files[f"a-{FIRST}.csv"][-2][-1] == "2.25"  # alan: 3.5 points, 1.25 off for lateness


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_manual_grading_pending_has_no_row_and_is_warned(
    plugin, gradebook, roster, tmp_path, caplog
):
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        files = export(plugin, gradebook, roster, tmp_path / "a.csv", **identifier_kw(plugin))
    assert len(files[f"a-{SECOND}.csv"]) == (3 if plugin is CanvasExport else 2)  # grace only
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    destination = tmp_path / f"a-{SECOND}.csv"
    assert f"Manual grading pending, left out of {destination} until it is done: ada" in warned


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_a_gradebook_student_not_in_the_roster_is_left_out_and_named(
    plugin, gradebook, roster, tmp_path, caplog
):
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        files = export(plugin, gradebook, roster, tmp_path / "a.csv", **identifier_kw(plugin))
    assert not any("adamsalice" in cell for rows in files.values() for r in rows for cell in r)
    [warning] = [r.getMessage() for r in caplog.records if "Not in the roster" in r.getMessage()]
    assert warning.endswith(": adamsalice")
    assert f"a-{FIRST}.csv" in warning


def test_only_assignments_with_submissions_unless_named(gradebook, roster, tmp_path):
    files = export(CanvasExport, gradebook, roster, tmp_path / "c.csv")
    assert LATER not in " ".join(files)
    files = export(CanvasExport, gradebook, roster, tmp_path / "n.csv", assignment=[LATER])
    assert files == {
        f"n-{LATER}.csv": [
            ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", LATER],
            ["Points Possible", "", "", "", "", "4"],
        ]
    }


def test_filtering_by_student(gradebook, roster, tmp_path):
    files = export(
        MoodleExport,
        gradebook,
        roster,
        tmp_path / "m.csv",
        identifier="username",
        student=["alan", "ada"],
    )
    assert files == {
        f"m-{FIRST}.csv": [["Username", FIRST], ["ALovelace", "5"], ["aturing", "2.25"]],
        f"m-{SECOND}.csv": [["Username", SECOND]],
    }


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_an_unknown_assignment_or_student_is_refused(plugin, gradebook, roster, tmp_path):
    with pytest.raises(ValueError, match=r"not in the gradebook: assignment 02-typo$"):
        export(plugin, gradebook, roster, tmp_path / "out.csv", assignment=[FIRST, "02-typo"])
    with pytest.raises(ValueError, match=r"student grace-h$"):
        export(plugin, gradebook, roster, tmp_path / "out.csv", student=["grace-h"])
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("plugin", [CanvasExport, MoodleExport])
def test_without_a_roster_the_export_says_how_to_make_one(plugin, gradebook, tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no roster at .*make roster ROSTER=<file>"):
        export(plugin, gradebook, tmp_path / "roster.csv", tmp_path / "out.csv")


@pytest.mark.parametrize(
    ("plugin", "names"),
    [
        (CanvasExport, [f"grades-canvas-{FIRST}.csv", f"grades-canvas-{SECOND}.csv"]),
        (MoodleExport, [f"grades-moodle-{FIRST}.csv", f"grades-moodle-{SECOND}.csv"]),
    ],
)
def test_without_to_each_writes_its_own_files(
    plugin, names, gradebook, roster, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        plugin(roster=str(roster), log=LOG, **identifier_kw(plugin)).export(gb)
    assert sorted(path.name for path in tmp_path.iterdir()) == names


def test_course_csv_has_the_assignments_handed_in(gradebook, tmp_path):
    """grades.csv is made from the same rows as the platforms' files, in its own layout."""
    with Gradebook(f"sqlite:///{gradebook}", course_id="pendlab") as gb:
        CourseCsvExport(to=str(tmp_path / "grades.csv"), log=LOG).export(gb)
    due_1, due_2, handed_in = "2025-01-10 12:00:00", "2025-02-07 12:00:00", "2025-01-09 10:00:00"
    assert (tmp_path / "grades.csv").read_bytes().decode().split("\r\n") == [
        "assignment,duedate,timestamp,student_id,last_name,first_name,email,raw_score,"
        "late_submission_penalty,score,max_score,status",
        f"{FIRST},{due_1},,nobody,,,,,,,5.0,missing",
        f"{FIRST},{due_1},{handed_in},adamsalice,,,,5.0,0.0,5.0,5.0,graded",
        f"{FIRST},{due_1},{handed_in},grace,Hopper,Grace,,0.0,0.0,0.0,5.0,graded",
        f"{FIRST},{due_1},{handed_in},ada,Lovelace,Ada,ada@example.org,5.0,0.0,5.0,5.0,graded",
        f"{FIRST},{due_1},{handed_in},alan,Turing,Alan,,3.5,1.25,2.25,5.0,graded",
        f"{SECOND},{due_2},,nobody,,,,,,,6.0,missing",
        f"{SECOND},{due_2},,adamsalice,,,,,,,6.0,missing",
        f"{SECOND},{due_2},{handed_in},grace,Hopper,Grace,,5.5,0.0,5.5,6.0,graded",
        f"{SECOND},{due_2},{handed_in},ada,Lovelace,Ada,ada@example.org,4.0,0.0,4.0,6.0,"
        "manual grading pending",
        f"{SECOND},{due_2},,alan,Turing,Alan,,,,,6.0,missing",
        "",
    ]


@pytest.mark.slow
def test_nbgrader_export_loads_the_exporter_by_its_dotted_name(gradebook, roster, tmp_path):
    course = tmp_path / "course"
    course.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", course / "nbgrader_config.py")
    shutil.copy2(gradebook, course / "gradebook.db")
    shutil.copy2(roster, course / "roster.csv")
    exporter = "pendlab_grader.lms_export.CanvasExport"
    result = nbgrader(course, "export", "--exporter", exporter, "--to", "grades-canvas.csv")
    assert "Using exporter: CanvasExport" in result.stderr
    assert f"left out of grades-canvas-{SECOND}.csv until it is done: ada" in result.stderr
    in_process = export(CanvasExport, gradebook, roster, tmp_path / "in-process.csv")
    for assignment in (FIRST, SECOND):
        with open(course / f"grades-canvas-{assignment}.csv", newline="", encoding="utf-8") as f:
            assert list(csv.reader(f)) == in_process[f"in-process-{assignment}.csv"]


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


def test_make_export_passes_the_assignments_and_the_options():
    result = make_export(
        "--dry-run",
        "LMS=moodle",
        f"ASSIGNMENTS={FIRST} {SECOND}",
        "MISSING=zero",
        "MOODLE_ID=username",
    )
    assert result.returncode == 0, result.stderr
    command = " ".join(result.stdout.replace("\\\n", " ").split())
    assert (
        f"--assignment={FIRST} --assignment={SECOND} --LmsExport.missing_as_zero=True "
        "--MoodleExport.identifier=username"
    ) in command


def test_make_export_refuses_an_unknown_lms():
    result = make_export("LMS=blackboard")
    assert result.returncode == 2
    assert "usage: make export [LMS=course|canvas|moodle]" in result.stdout
