"""A term in miniature, on real nbgrader: the instructors' path of ``book/instructors.md``.

Four students — one hands in correct work, one the blank release, one a wrong cell, one nothing —
and two of the course's eight assignments, exercise 2 and exercise 5 (the cheapest to grade).
The course is released with ``make release``; then, once with Canvas and once with Moodle:

1. ``make roster ROSTER=…``: the class list as the platform exports it (Canvas's gradebook
   export, Moodle's participants), into the roster and the gradebook's students;
2. ``make grade SUBMISSIONS=…``: exercise 2 from the platform's download — two downloads, in
   which a student hands in again (Canvas: a late ``-1`` file; Moodle: a re-upload ``(1)``) —
   and a file of a student the roster does not have;
3. ``nbgrader zip_collect`` and ``make grade-parallel`` for exercise 5;
4. a manual grade in the Formgrader (the server extension, through its REST API, as its page
   sends it): partial credit for the wrong cell of exercise 2;
5. ``make grade-parallel`` again for exercise 2: a re-autograde, which marks that cell for
   review again;
6. ``make feedback`` (two assignments of eight have anything to show) and ``make export``,
   ``make export LMS=canvas`` or ``make export LMS=moodle MISSING=zero``.

The files are read back as each platform's importer reads them — these are the sources checked,
and what the simulations below keep of them:

- Canvas, ``app/models/gradebook_importer.rb`` (canvas-lms): the header must start with
  ``Student`` and ``ID`` (``row_has_student_headers?``), then ``SIS User ID``, ``SIS Login ID``
  and ``Section`` (``update_column_count``, ``last_student_info_column``); a row whose first
  cell holds ``Points Possible`` is the points row (``check_for_non_student_row``); a student is
  found by ``ID``, else ``SIS User ID``, else ``SIS Login ID`` — exact, case included — else by
  name, else becomes a new, unknown student (``process_student``); a cell is "no change" only
  when it equals the current grade or both are blank or ``-`` (``no_change_to_value?``,
  ``no_score?``), and ``ui/features/gradebook_uploads/jquery/process_gradebook_upload.js``
  (``populateGradeDataPerSubmission``) posts any other cell as the new grade, a blank one
  removing the grade there is.
- Moodle, ``grade/import/csv/classes/load_data.php``: a row whose identifier is empty keeps the
  previous row's user (``map_user_data_with_value``, "Skip invalid row with blank user field");
  a user is looked up with ``get_record`` on the mapped field, which fails for none or several
  (``check_user_exists``); in an existing grade item an empty cell or ``-`` is stored as no
  grade (``update_grade_item``), which ``grade_item::update_final_grade``
  (``lib/grade/grade_item.php``) writes over the grade there; in a new grade item only ``-`` is
  no grade (``import_new_grade_item``); a grade above 100 stops the import
  (``insert_grade_record``, ``gradepointmax``).
- The downloads are named as Canvas's ``lib/content_zipper.rb`` (``get_filename``,
  ``add_upload_submission``, ``sanitize_user_name``) and Moodle's ``mod/assign/locallib.php``
  (``download_submissions``) name them; the participant id of Moodle's folders is the
  assignment's own (``get_uniqueid_for_user``), different for each assignment.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from graded_course import MISTAKES, submission
from nbformat import write
from nbgrader.api import Gradebook, MissingEntry
from nbgrader_helpers import BIN, ROOT, autograded_tests, kernel_env, nbgrader, notebook_path, read

from pendlab_grader.lms_collect import Filed, Skipped, file_downloads, parse_download_name
from pendlab_grader.roster import Roster, RosterStudent, name_key, read_platform_export

EX2, EX5 = "02-state-feedback", "05-observer"
GRADED = (EX2, EX5)
#: The wrong cell of each assignment and the check it fails (tests/test_nbgrader_roundtrip.py).
WRONG = {EX2: MISTAKES["wrong-sign"], EX5: MISTAKES["transposed-l"]}
NAMED_REGEXP = r".*/(?P<student_id>[A-Za-z0-9.@-]+)_(?:.*_)?(?P<file_id>\d\d-[a-z-]+\.ipynb)$"


@dataclass(frozen=True)
class Person:
    """A student as both platforms know them (Moodle's usernames are lower case)."""

    first: str
    last: str
    canvas_id: str
    sis_id: str
    canvas_login: str
    email: str
    #: What the student hands in: "correct", "blank", "wrong" or nothing.
    hands_in: str | None

    @property
    def username(self) -> str:
        return self.canvas_login.lower()

    @property
    def slug(self) -> str:
        """Canvas's name of the student in a download: the sortable name's word characters."""
        return re.sub(r"\W", "", f"{self.last}, {self.first}").lower()


PEOPLE = (
    Person("Alice", "Adams", "340934", "S1001", "AAdams", "alice.adams@uni.example", "correct"),
    Person("Bo", "Baker", "340935", "S1002", "bbaker", "bo.baker@uni.example", "blank"),
    Person("Chi", "Chen", "340936", "S1003", "cchen", "chi.chen@uni.example", "wrong"),
    Person("Dana", "Diaz", "340937", "S1004", "ddiaz", "dana.diaz@uni.example", None),
)
ALICE, BO, CHI, DANA = PEOPLE
#: A student who handed in but joined after the class list was exported.
LATECOMER = Person("Noa", "Nobody", "341000", "S1099", "nnobody", "noa@uni.example", "correct")


def nbgrader_id(person: Person, platform: str) -> str:
    """The id the roster files `person` under: the platform's login."""
    return person.canvas_login if platform == "canvas" else person.username


# -- the platforms' files -------------------------------------------------------------------


def canvas_gradebook_export(path: Path) -> Path:
    """Canvas's *Export Entire Gradebook*: the points row, the Test Student, totals columns."""
    student_columns = ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]
    rows = [
        [*student_columns, f"{EX2} (51202)", f"{EX5} (51205)", "Current Score", "Final Score"],
        ["    Points Possible", "", "", "", "", "6.00", "6.00", "(read only)", "(read only)"],
    ]
    for p in PEOPLE:
        rows.append([f"{p.last}, {p.first}", p.canvas_id, p.sis_id, p.canvas_login, "PENDLAB 26"])
        rows[-1] += ["", "", "", ""]
    rows.append(["Student, Test", "340999", "", "", "PENDLAB 26", "", "", "", ""])
    with open(path, "w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerows(rows)
    return path


def moodle_participants(path: Path) -> Path:
    """Moodle's participants, *Download table data as* CSV, with the site's identity fields."""
    header = ["First name", "Last name", "Username", "ID number", "Email address", "Roles"]
    rows = [[*header, "Groups", "Last access to course"]]
    for p in PEOPLE:
        rows.append([p.first, p.last, p.username, p.sis_id, p.email, "Student", "", "Never"])
    with open(path, "w", newline="", encoding="utf-8-sig") as handle:  # Moodle writes a BOM
        csv.writer(handle).writerows(rows)
    return path


def notebook(assignment: str, hands_in: str):
    """The notebook a student hands in: the solution, the blank release or one wrong cell."""
    if hands_in == "wrong":
        return submission(assignment, filled=True, replace=WRONG[assignment][1])
    return submission(assignment, filled=hands_in == "correct")


def zip_of(path: Path, files: dict[str, object]) -> Path:
    """A download: archive name → notebook (or text)."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in files.items():
            if isinstance(content, str):
                archive.writestr(name, content)
            else:
                staged = path.parent / "staged.ipynb"
                write(content, staged)
                archive.write(staged, name)
                staged.unlink()
    return path


def canvas_downloads(where: Path) -> dict[str, list[Path]]:
    """Canvas's *Download Submissions* of each assignment (the files at the archive's top).

    Exercise 2 is downloaded twice: before the due date, when Chi had handed in the blank
    release, and after it, when Chi had handed in again, late (``LATE``, ``-1``); the second
    download also has a latecomer the roster does not have. Exercise 5 has Chi late too, and a
    file that is not a notebook.
    """
    ids = iter(range(9001001, 9009999))

    def name(p: Person, assignment: str, *, late=False, again=False) -> str:
        flag = "_LATE" if late else ""
        return f"{p.slug}{flag}_{p.canvas_id}_{next(ids)}_{assignment}{'-1' if again else ''}.ipynb"

    first = {
        name(ALICE, EX2): notebook(EX2, "correct"),
        name(BO, EX2): notebook(EX2, "blank"),
        name(CHI, EX2): notebook(EX2, "blank"),
    }
    second = {**first, name(CHI, EX2, late=True, again=True): notebook(EX2, "wrong")}
    second[name(LATECOMER, EX2)] = notebook(EX2, "correct")
    ex5 = {name(p, EX5, late=p is CHI): notebook(EX5, p.hands_in) for p in (ALICE, BO, CHI)}
    ex5[f"{BO.slug}_{BO.canvas_id}_{next(ids)}_notes.txt"] = "my notes"
    return {
        EX2: [
            zip_of(where / "canvas-02-before-due.zip", first),
            zip_of(where / "canvas-02-after-due.zip", second),
        ],
        EX5: [zip_of(where / "canvas-05.zip", ex5)],
    }


def moodle_downloads(where: Path) -> dict[str, list[Path]]:
    """Moodle's *Download all submissions* of each assignment.

    Exercise 2 is downloaded without folders (each file prefixed), exercise 5 with a folder per
    student (Moodle's default); the participant ids are each assignment's own. Chi uploads
    exercise 2 again, which the browser saved as a copy, ``… (1).ipynb``; a student the roster
    does not have handed in too.
    """

    def prefix(p: Person, assignment: str) -> str:
        participant = 1180000 + 100 * GRADED.index(assignment) + PEOPLE.index(p)
        return f"{p.first} {p.last}_{participant}_assignsubmission_file_"

    ex2 = {f"{prefix(p, EX2)}{EX2}.ipynb": notebook(EX2, p.hands_in) for p in (ALICE, BO)}
    ex2[f"{prefix(CHI, EX2)}{EX2}.ipynb"] = notebook(EX2, "blank")
    ex2[f"{prefix(CHI, EX2)}{EX2} (1).ipynb"] = notebook(EX2, "wrong")
    ex2[f"Noa Nobody_1189999_assignsubmission_file_{EX2}.ipynb"] = notebook(EX2, "correct")
    ex5 = {f"{prefix(p, EX5)}/{EX5}.ipynb": notebook(EX5, p.hands_in) for p in (ALICE, BO, CHI)}
    ex5[f"{prefix(BO, EX5).replace('_file_', '_onlinetext_')}/onlinetext.html"] = "<p>hi</p>"
    return {
        EX2: [zip_of(where / "moodle-02.zip", ex2)],
        EX5: [zip_of(where / "moodle-05.zip", ex5)],
    }


# -- what the platforms' importers do with the files -----------------------------------------


def canvas_import(rows: list[list[str]]) -> dict[tuple[str, str], str]:
    """(Canvas user id, column) → the grade Canvas's import would post, as the importer reads
    the file (see the module's docstring); fails where Canvas would refuse a row or not know
    its student."""
    header = rows[0]
    assert len(header) > 3, header
    assert "Student" in header[0], header
    assert "ID" in header[1], header
    assert re.fullmatch(r"SIS\s+User\s+ID", header[2]), header
    assert re.fullmatch(r"SIS\s+Login\s+ID", header[3]), header
    assert "Section" in header[4], header
    by_id = {p.canvas_id: p for p in PEOPLE}
    by_sis = {p.sis_id: p for p in PEOPLE}
    by_login = {p.canvas_login: p for p in PEOPLE}
    posted = {}
    for row in rows[1:]:
        if "Points Possible" in row[0]:
            assert all(re.fullmatch(r"\d+(\.\d+)?", cell) for cell in row[5:]), row
            continue
        student = by_id.get(row[1]) or by_sis.get(row[2]) or by_login.get(row[3])
        assert student is not None, f"Canvas would not know the student of {row}"
        for column, grade in zip(header[5:], row[5:], strict=True):
            # Blank or "-" over a grade Canvas has would remove it: never sent.
            assert re.fullmatch(r"\d+(\.\d+)?", grade), (row, column)
            assert (student.canvas_id, column) not in posted, "two rows for one student"
            posted[(student.canvas_id, column)] = grade
    return posted


def moodle_import(rows: list[list[str]], field: str) -> dict[tuple[str, str], str]:
    """(Moodle username, grade item) → the grade Moodle's CSV import would store, the first
    column mapped to the user field `field` (``email``, ``username``, ``idnumber``)."""
    users = [{"username": p.username, "email": p.email, "idnumber": p.sis_id} for p in PEOPLE]
    header, stored, user = rows[0], {}, None
    for line in rows[1:]:
        if len(line) <= 1:
            continue
        value = line[0].strip()
        assert value, f"a blank identifier would give {line} to the previous row's user"
        [user] = [u for u in users if u[field] == value]  # get_record: exactly one user
        for item, grade in zip(header[1:], line[1:], strict=True):
            assert grade.strip() not in ("", "-"), "no grade, which replaces a grade there is"
            assert 0 <= float(grade) <= 100, grade
            assert (user["username"], item) not in stored, "two rows for one user"
            stored[(user["username"], item)] = grade
    return stored


# -- the fast part: the roster and the collector's decisions ---------------------------------


def test_roster_from_a_canvas_gradebook_export(tmp_path):
    roster = read_platform_export(canvas_gradebook_export(tmp_path / "canvas.csv"))
    assert [s.nbgrader_id for s in roster.students] == ["AAdams", "bbaker", "cchen", "ddiaz"]
    assert roster.students[0] == RosterStudent(
        nbgrader_id="AAdams",
        lms_user_id="340934",
        sis_user_id="S1001",
        login="AAdams",
        sortable_name="Adams, Alice",
        first_name="Alice",
        last_name="Adams",
        section="PENDLAB 26",
    )  # no points row, no Test Student, no assignment or total columns


def test_roster_from_moodle_participants(tmp_path):
    roster = read_platform_export(moodle_participants(tmp_path / "moodle.csv"))
    assert roster.students[2] == RosterStudent(
        nbgrader_id="cchen",
        sis_user_id="S1003",
        login="cchen",
        sortable_name="Chen, Chi",
        first_name="Chi",
        last_name="Chen",
        email="chi.chen@uni.example",
    )
    by_email = read_platform_export(tmp_path / "moodle.csv", id_from="email")
    assert by_email.students[0].nbgrader_id == "alice.adams@uni.example"


def test_roster_refuses_what_cannot_be_an_nbgrader_id(tmp_path):
    path = tmp_path / "list.csv"
    path.write_text("First name,Last name,Email address\nAda,Lovelace,ada@example.org\n")
    with pytest.raises(ValueError, match=r"no login to file these students under: line 2"):
        read_platform_export(path)
    path.write_text('Student,ID,SIS Login ID,Section\n"Lovelace, Ada",7,ada lovelace,\n')
    with pytest.raises(ValueError, match=r"'ada lovelace' cannot be an nbgrader id"):
        read_platform_export(path)
    path.write_text('Student,ID,SIS Login ID,Section\n"A, B",7,ab,\n"A, C",8,ab,\n')
    with pytest.raises(ValueError, match=r"more than one student with nbgrader_id \['ab'\]"):
        read_platform_export(path)
    with pytest.raises(ValueError, match=r"id_from must be one of"):
        read_platform_export(path, id_from="name")


RELEASED = {f"{EX2}.ipynb"}


MOODLE = "assignsubmission_file_"


@pytest.mark.parametrize(
    ("path", "layout", "user_id", "name", "late", "copy"),
    [
        (f"d/adamsalice_340934_9001001_{EX2}.ipynb", "canvas", "340934", "adamsalice", False, 0),
        (f"d/chenchi_LATE_340936_9001017_{EX2}-1.ipynb", "canvas", "340936", "chenchi", True, 1),
        (f"d/o_brienpat_22_33_{EX2} (2).ipynb", "canvas", "22", "o_brienpat", False, 2),
        (f"d/anon_Xk2p9_9001030_{EX2}.ipynb", "canvas", "anon_Xk2p9", "", False, 0),
        (f"d/Chi Chen_1180003_{MOODLE}{EX2}.ipynb", "moodle", "", "Chi Chen", False, 0),
        (f"d/z/Chi Chen_1180103_{MOODLE}/{EX2} (1).ipynb", "moodle", "", "Chi Chen", False, 1),
        (f"d/Bo Baker_1_{MOODLE}/sub/{EX2}.ipynb", "moodle", "", "Bo Baker", False, 0),
        (f"d/zoe_attempt_2026-12-01_{EX2}.ipynb", "named", "", "zoe", False, 0),
    ],
)
def test_download_names_as_the_platforms_write_them(path, layout, user_id, name, late, copy):
    download = parse_download_name(path, RELEASED, NAMED_REGEXP)
    assert download.layout == layout
    assert download.notebook == f"{EX2}.ipynb"
    assert (download.user_id, download.name, download.late) == (user_id, name, late)
    assert download.order[-1] == copy


def test_a_file_that_names_no_notebook_is_kept_as_named():
    download = parse_download_name("d/bakerbo_340935_9001031_notes-1.ipynb", RELEASED)
    assert (download.layout, download.notebook) == ("canvas", "notes-1.ipynb")
    assert parse_download_name("d/my work.ipynb", RELEASED, NAMED_REGEXP) is None


def test_every_file_is_filed_by_the_roster_or_listed_with_the_reason():
    roster = Roster(
        (
            RosterStudent("AAdams", "340934", login="AAdams", sortable_name="Adams, Alice"),
            RosterStudent("cchen", "340936", first_name="Chi", last_name="Chen"),
            RosterStudent("chen2", "340938", first_name="Chi", last_name="Chen"),
            RosterStudent("bbaker", "340935", first_name="Bo", last_name="Baker"),
        )
    )
    files = {
        "a": f"x/adamsalice_340934_9001001_{EX2}.ipynb",
        "a_again": f"x/adamsalice_LATE_340934_9001017_{EX2}-1.ipynb",
        "bo_renamed": f"x/smithbo_340935_9001018_{EX2}.ipynb",
        "stranger": f"x/ngenoe_341000_9001020_{EX2}.ipynb",
        "anonymous": f"x/anon_Xk2p9_9001021_{EX2}.ipynb",
        "tie": f"x/Chi Chen_1180003_{MOODLE}{EX2}.ipynb",
        "bo_moodle": f"y/Bo Baker_1180002_{MOODLE}/{EX2}.ipynb",
        "unknown": f"y/Nils Holm_1180009_{MOODLE}/{EX2}.ipynb",
        "login": f"z/AAdams_attempt_1_{EX2}.ipynb",
        "nobody": f"z/ghost_attempt_1_{EX2}.ipynb",
    }
    decided = file_downloads(files.values(), roster, RELEASED, NAMED_REGEXP)
    by = {key: decided[path] for key, path in files.items()}
    assert by["a_again"] == Filed("AAdams", f"{EX2}.ipynb", "Canvas marked it late")
    latest = Skipped(f"superseded by the later {os.path.basename(files['a_again'])}")
    assert by["a"] == by["login"] == latest  # the highest attachment id wins
    assert by["bo_renamed"].student_id == "bbaker"  # Canvas's ID wins over the name
    assert "differs from the roster's" in by["bo_renamed"].note
    assert by["stranger"] == Skipped(
        "Canvas user 341000 (ngenoe) is not in the roster: export the gradebook again and "
        "import it (make roster ROSTER=<file>)"
    )
    assert "graded anonymously" in by["anonymous"].reason
    assert by["tie"] == Skipped(
        "more than one student of the roster is called 'Chi Chen' (cchen, chen2)"
    )
    assert isinstance(by["bo_moodle"], Skipped)  # Bo's Canvas file has the higher order
    assert by["unknown"] == Skipped("no student of the roster is called 'Nils Holm'")
    assert by["nobody"] == Skipped("'ghost' is neither an nbgrader id nor a login of the roster")


def test_without_a_roster_only_the_courses_own_names_are_filed():
    files = [f"x/adamsalice_340934_9001001_{EX2}.ipynb", f"z/zoe_attempt_1_{EX2}.ipynb"]
    decided = file_downloads(files, None, RELEASED, NAMED_REGEXP)
    assert decided[files[1]] == Filed("zoe", f"{EX2}.ipynb")
    assert decided[files[0]].reason.startswith("no roster to find the Canvas student in")


def test_name_keys_match_canvas_slugs_and_moodle_names():
    assert name_key("Adams, Alice") == "adamsalice" == ALICE.slug
    assert name_key("Müller, Jörg") == "müllerjörg"  # Canvas keeps every word character
    assert name_key("Jörg Müller") == name_key("jörg  müller")
    assert name_key("Zoë O'Brien-Smith") == "zoëobriensmith"


def test_grade_files_the_roster_and_feedback_are_git_ignored():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    names = [
        "grades.csv",
        f"grades-canvas-{EX2}.csv",
        f"grades-moodle-{EX5}.csv",
        "roster.csv",
        f"feedback/AAdams/{EX2}/{EX2}.html",
        "downloaded/canvas-gradebook.csv",
    ]
    result = subprocess.run(
        ["git", "check-ignore", "--no-index", *names], cwd=ROOT, capture_output=True, text=True
    )
    assert result.stdout.split() == names


def test_the_chapter_opens_the_formgrader_as_nbgrader_0_9_does():
    chapter = (ROOT / "book" / "instructors.md").read_text()
    assert "nbgrader formgrader" not in chapter  # not a command of nbgrader 0.9
    assert "*Nbgrader* › *Formgrader*" in chapter
    assert "/formgrader" in chapter


@pytest.mark.process
def test_a_symlinked_environment_confines_and_grades(tmp_path):
    """The sandbox binds the environment's real path, so it runs Python by the real path too.

    A course whose ``.venv`` is a symlink (to a shared environment) runs the grader as
    ``<link>/bin/python``; the child must be started by a path that exists inside the
    confinement. Fails until the sandbox starts ``os.path.realpath`` of the interpreter's
    folder (see the term's report).
    """
    link = tmp_path / "course" / ".venv"
    link.parent.mkdir()
    link.symlink_to(Path(sys.prefix).resolve(), target_is_directory=True)
    code = (
        "from pendlab_grader.sandbox import Sandbox\n"
        "with Sandbox(['def double(x):\\n    return 2 * x']) as box:\n"
        "    print(box.namespace()['double'](21))\n"
    )
    result = subprocess.run(
        [str(link / "bin" / Path(sys.executable).name), "-c", code],
        cwd=link.parent,
        env=kernel_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.split() == ["42"]


# -- the term ----------------------------------------------------------------------------------


def make(course: Path, *args: str) -> str:
    """``make`` in a course copy with this environment (``BIN``), never rebuilding it."""
    result = subprocess.run(
        ["make", "--no-print-directory", "-o", ".venv/.installed", f"BIN={BIN}", *args],
        cwd=course,
        env=kernel_env(),
        capture_output=True,
        text=True,
        timeout=900,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, f"make {' '.join(args)} failed:\n{output[-6000:]}"
    return output


@pytest.fixture(scope="module")
def released(tmp_path_factory) -> Path:
    """The course, released with ``make release``: every assignment in the gradebook."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    course = tmp_path_factory.mktemp("released") / "course"
    course.mkdir()
    for name in ("nbgrader_config.py", "Makefile"):
        shutil.copy2(ROOT / name, course / name)
    for name in ("solutions", "scripts"):
        shutil.copytree(ROOT / name, course / name)
    make(course, "release")
    return course


@contextlib.contextmanager
def formgrader(course: Path):
    """A Jupyter server in `course` with nbgrader's Formgrader; yields a call of its REST API."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    token = secrets.token_hex(16)
    env = kernel_env()
    env["JUPYTER_RUNTIME_DIR"] = str(course.parent / "jupyter-runtime")
    log = open(course.parent / "jupyter-server.log", "w")  # noqa: SIM115
    options = ["--no-browser", f"--port={port}", "--ServerApp.port_retries=0"]
    options += ["--ServerApp.ip=127.0.0.1", f"--IdentityProvider.token={token}"]
    if os.geteuid() == 0:  # a CI container: Jupyter refuses root unless told
        options.append("--ServerApp.allow_root=True")
    server = subprocess.Popen(
        [str(BIN / "jupyter"), "server", *options],
        cwd=course,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )

    def api(method: str, path: str, body: dict | None = None):
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}{path}",
            method=method,
            data=None if body is None else json.dumps(body).encode(),
            headers={"Authorization": f"token {token}"},
        )
        with urllib.request.urlopen(request, timeout=60) as response:
            return json.loads(response.read() or b"null")

    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                api("GET", "/formgrader/api/status")
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    raise AssertionError(
                        (course.parent / "jupyter-server.log").read_text()[-4000:]
                    ) from None
                time.sleep(0.5)
        yield api
    finally:
        server.terminate()
        server.wait(timeout=60)
        log.close()


@dataclass
class Term:
    """A course after the term's steps, and what each step said."""

    platform: str
    course: Path
    logs: dict[str, str] = field(default_factory=dict)
    #: step → its wall-clock time, s.
    seconds: dict[str, float] = field(default_factory=dict)
    #: The cell of Chi's exercise 2 graded by hand.
    manual_cell: str = ""

    def step(self, name: str, run, *args) -> str:
        """Run one step of the term (``make``, ``nbgrader``), keeping its output and time."""
        started = time.perf_counter()
        self.logs[name] = output = run(*args)
        self.seconds[name] = time.perf_counter() - started
        return output


#: Chi's partial credit, given in the Formgrader, for the cell the wrong answer fails.
PARTIAL_CREDIT = 1.5


@pytest.fixture(scope="module", params=["canvas", "moodle"])
def term(request, released, tmp_path_factory) -> Term:
    platform = request.param
    base = tmp_path_factory.mktemp(f"term-{platform}")
    course = base / "course"
    shutil.copytree(released, course)
    downloads = base / "lms"
    downloads.mkdir()
    done = Term(platform, course)
    (course / "downloaded").mkdir()
    if platform == "canvas":
        roster = canvas_gradebook_export(course / "downloaded" / "canvas-gradebook.csv")
        zips = canvas_downloads(downloads)
    else:
        roster = moodle_participants(course / "downloaded" / "moodle-participants.csv")
        zips = moodle_downloads(downloads)
    done.step("roster", make, course, "roster", f"ROSTER=downloaded/{roster.name}")
    submissions = f"SUBMISSIONS={' '.join(map(str, zips[EX2]))}"
    done.step("grade", make, course, "grade", submissions, f"ASSIGNMENTS={EX2}")
    archive = course / "downloaded" / EX5 / "archive"
    archive.mkdir(parents=True)
    for download in zips[EX5]:
        shutil.copy2(download, archive)
    done.step("zip_collect", lambda: nbgrader(course, "zip_collect", EX5).stderr)
    done.step("grade-parallel", make, course, "grade-parallel", f"ASSIGNMENTS={EX5}")

    done.manual_cell = next(iter(WRONG[EX2][2]))

    def grade_by_hand() -> str:
        """What the Formgrader's page sends when Chi's failed cell is given partial credit."""
        chi = nbgrader_id(CHI, platform)
        with formgrader(course) as api:
            submitted = api("GET", f"/formgrader/api/submitted_notebooks/{EX2}/{EX2}")
            [notebook_id] = [s["id"] for s in submitted if s["student"] == chi]
            grades = api("GET", f"/formgrader/api/grades?submission_id={notebook_id}")
            [grade] = [g for g in grades if g["name"] == done.manual_cell]
            change = {"manual_score": PARTIAL_CREDIT}
            return json.dumps(api("PUT", f"/formgrader/api/grade/{grade['id']}", change))

    done.step("Formgrader", grade_by_hand)

    done.step("re-autograde", make, course, "grade-parallel", f"ASSIGNMENTS={EX2}")
    done.step("feedback", make, course, "feedback")
    done.step("export", make, course, "export")
    if platform == "canvas":
        done.step("export-lms", make, course, "export", "LMS=canvas")
    else:
        done.step("export-lms", make, course, "export", "LMS=moodle", "MISSING=zero")
    print(f"the {platform} term:", ", ".join(f"{k} {v:.1f} s" for k, v in done.seconds.items()))
    return done


def gradebook(course: Path) -> Gradebook:
    return Gradebook(f"sqlite:///{course / 'gradebook.db'}")


def full(assignment: str) -> float:
    return sum(autograded_tests(read(notebook_path(ROOT / "solutions", assignment))).values())


def expected_score(person: Person, assignment: str) -> float | None:
    """The score of `person`'s submission after the term, None for no submission."""
    if person.hands_in is None:
        return None
    if person.hands_in == "blank":
        return 0.0
    if person.hands_in == "correct":
        return full(assignment)
    _, _, failing = WRONG[assignment]
    points = autograded_tests(read(notebook_path(ROOT / "solutions", assignment)))
    lost = sum(points[grade_id] for grade_id in failing)
    return full(assignment) - lost + (PARTIAL_CREDIT if assignment == EX2 else 0.0)


def read_csv(path: Path) -> list[list[str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.reader(handle))


@pytest.mark.slow
def test_the_roster_is_the_gradebooks_students(term):
    assert "roster: 4 students" in term.logs["roster"]
    assert "gradebook: 4 added, 0 updated" in term.logs["roster"]
    with gradebook(term.course) as gb:
        students = {s.id: s for s in gb.students}
        assert set(students) == {nbgrader_id(p, term.platform) for p in PEOPLE}
        alice = students[nbgrader_id(ALICE, term.platform)]
        assert (alice.first_name, alice.last_name) == ("Alice", "Adams")
        if term.platform == "canvas":
            assert alice.lms_user_id == ALICE.canvas_id
        else:
            assert alice.email == ALICE.email


@pytest.mark.slow
def test_downloads_are_filed_under_the_rosters_students(term):
    submitted = term.course / "submitted"
    for assignment in GRADED:
        filed = sorted(p.parent.name for p in submitted.glob(f"*/{assignment}"))
        expected = sorted(nbgrader_id(p, term.platform) for p in (ALICE, BO, CHI))
        assert filed == expected, assignment
    # The later of Chi's two files: the wrong cell, not the blank release.
    chi = read(submitted / nbgrader_id(CHI, term.platform) / EX2 / f"{EX2}.ipynb")
    [(cell_id, wrong)] = WRONG[EX2][1].items()
    [cell] = [c for c in chi.cells if c.metadata.get("nbgrader", {}).get("grade_id") == cell_id]
    assert cell.source == wrong


@pytest.mark.slow
def test_a_file_of_no_roster_student_is_listed_and_not_collected(term):
    log = term.logs["grade"]
    if term.platform == "canvas":
        reason = f"Canvas user {LATECOMER.canvas_id} ({LATECOMER.slug}) is not in the roster"
    else:
        reason = "no student of the roster is called 'Noa Nobody'"
    assert re.search(rf"Not collected: \S*.*{EX2}.*: {re.escape(reason)}", log), log[-3000:]
    assert "superseded by the later" in log
    assert not list((term.course / "submitted").glob(f"*{LATECOMER.last.lower()}*"))


@pytest.mark.slow
def test_scores_and_a_manual_grade_that_survives_a_re_autograde(term):
    with gradebook(term.course) as gb:
        for assignment in GRADED:
            for person in PEOPLE:
                student = nbgrader_id(person, term.platform)
                if person.hands_in is None:
                    with pytest.raises(MissingEntry):
                        gb.find_submission(assignment, student)
                    continue
                score = gb.find_submission(assignment, student).score
                assert score == pytest.approx(expected_score(person, assignment)), (
                    assignment,
                    student,
                )
        grade = gb.find_grade(term.manual_cell, EX2, EX2, nbgrader_id(CHI, term.platform))
        assert grade.manual_score == PARTIAL_CREDIT
        assert grade.auto_score == 0.0
        assert grade.needs_manual_grade  # the re-autograde's review mark, kept in nbgrader's view


@pytest.mark.slow
def test_feedback_for_the_two_assignments_with_submissions(term):
    log = term.logs["feedback"]
    others = [a for a in (p.name for p in (ROOT / "solutions").iterdir()) if a not in GRADED]
    for assignment in others:
        assert f"{assignment}: nothing autograded yet" in log
    feedback = term.course / "feedback"
    pages = sorted(page.relative_to(feedback) for page in feedback.rglob("*.html"))
    students = [nbgrader_id(p, term.platform) for p in (ALICE, BO, CHI)]
    assert pages == sorted(Path(s) / a / f"{a}.html" for a in GRADED for s in students)
    chi = nbgrader_id(CHI, term.platform)
    html = (term.course / "feedback" / chi / EX2 / f"{EX2}.html").read_text()
    total = expected_score(CHI, EX2)
    assert f"Score: {total:.1f} / {full(EX2):.1f}" in html
    assert f"Score: {PARTIAL_CREDIT:.1f} / 3.0" in html


@pytest.mark.slow
def test_course_csv_has_the_two_assignments(term):
    print("grades.csv:", *(term.course / "grades.csv").read_text().splitlines()[:4], sep="\n  ")
    header, *lines = read_csv(term.course / "grades.csv")
    rows = [dict(zip(header, line, strict=True)) for line in lines]
    assert {r["assignment"] for r in rows} == set(GRADED)
    chi = {r["assignment"]: r for r in rows if r["student_id"] == nbgrader_id(CHI, term.platform)}
    assert (chi[EX2]["status"], float(chi[EX2]["score"])) == ("graded", expected_score(CHI, EX2))
    dana = [r for r in rows if r["student_id"] == nbgrader_id(DANA, term.platform)]
    assert [r["status"] for r in dana] == ["missing", "missing"]


@pytest.mark.slow
def test_lms_files_are_what_the_platforms_import(term):
    course = term.course
    files = sorted(course.glob(f"grades-{term.platform}-*.csv"))
    assert [f.name for f in files] == [f"grades-{term.platform}-{a}.csv" for a in GRADED]
    for path, assignment in zip(files, GRADED, strict=True):
        rows = read_csv(path)
        if term.platform == "canvas":
            posted = canvas_import(rows)
            expected = {
                (p.canvas_id, assignment): f"{expected_score(p, assignment):g}"
                for p in PEOPLE
                if p.hands_in  # Dana's missing submission: no row, Canvas keeps what it has
            }
        else:
            posted = moodle_import(rows, "email")  # MoodleExport's default identifier
            expected = {
                (p.username, assignment): f"{expected_score(p, assignment) or 0:g}"
                for p in PEOPLE  # MISSING=zero: Dana's missing submission is a 0
            }
        assert posted == expected
        print(f"{path.name}:", *path.read_text().splitlines()[:4], sep="\n  ")
