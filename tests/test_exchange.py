"""nbgrader's exchange, round trip with real separate users: JupyterHub's workflow without the hub.

An instructor and two students, each a Unix account of its own with a home in ``tmp_path``,
share an exchange directory (mode 1777) as they would on a JupyterHub. The instructor generates
and releases exercise 2; both students fetch it; the first hands in the solution, the second the
same with the placed gain's sign wrong, after the due date; the instructor collects, autogrades —
through the course's sandbox, as an unprivileged account, so bubblewrap's user namespace — and
generates and releases the feedback; each student fetches theirs. The tests then read the
gradebook, the exchange and the students' directories.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import nbformat
import pytest
from graded_course import MISTAKES, SOLUTION_REGION
from nbgrader_helpers import BIN, ROOT, autograded_tests, nbgrader_cells, notebook_path, read
from ordinary_user import account, run_as

from pendlab_grader.secret import SECRET_FILE

pytestmark = pytest.mark.slow

WHAT = "test nbgrader's exchange with separate users"
COURSE = "pendlab"
INSTRUCTOR = "pendlab-instructor"
PUNCTUAL, LATE = "pendlab-student1", "pendlab-student2"
STUDENTS = (PUNCTUAL, LATE)
#: The late student's mistake: the placed gain for u = +Kx, which costs place_gain's points.
MISTAKE = "wrong-sign"
ASSIGNMENT, WRONG_ANSWER, FAILING = MISTAKES[MISTAKE]
#: What nbgrader reports when a submission's owner is not the student it claims to be from.
OWNER_WARNING = "cheating attempt?"


@dataclass
class RoundTrip:
    """The accounts' directories after the round trip, and how to act as one of them."""

    base: Path
    exchange: Path
    course: Path
    homes: dict[str, Path]
    #: step → nbgrader's output (stdout and stderr) of that step.
    logs: dict[str, str] = field(default_factory=dict)
    #: student → whether the fetched notebook was byte for byte the instructor's release.
    fetched_the_release: dict[str, bool] = field(default_factory=dict)
    duedate: str = ""

    def as_user(self, user: str, argv: list[str], *, cwd: Path | None = None):
        """Run `argv` as `user`, at home unless `cwd`, with a clean environment of its own."""
        home = self.homes[user]
        env = {
            "PATH": f"{BIN}{os.pathsep}/usr/bin{os.pathsep}/bin",
            "LANG": "C.UTF-8",
            "MPLBACKEND": "Agg",
            "PYDEVD_DISABLE_FILE_VALIDATION": "1",
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        return run_as(
            user,
            argv,
            cwd=str(cwd or home),
            env=env,
            home=str(home),
            shared=(str(self.base),),
            timeout=600,
        )

    def nbgrader(self, step: str, user: str, *args: str) -> str:
        """Run ``nbgrader *args`` as `user`: the instructor in the course, a student at home."""
        cwd = self.course if user == INSTRUCTOR else self.homes[user]
        done = self.as_user(user, [str(BIN / "nbgrader"), *args], cwd=cwd)
        output = done.stdout + done.stderr
        assert done.returncode == 0, (
            f"{step} as {user} failed ({done.returncode}):\n{output[-5000:]}"
        )
        self.logs[step] = output
        return output


def _together(*steps):
    """Run the steps (callables) at once, as separate users would; their results in order."""
    with ThreadPoolExecutor(len(steps)) as pool:
        futures = [pool.submit(step) for step in steps]
        return [future.result() for future in futures]


def _home(base: Path, user: str) -> Path:
    home = base / "home" / user
    home.mkdir(parents=True)
    os.chmod(home, 0o700)
    os.chown(home, *account(user, WHAT))
    return home


def _give(path: Path, user: str) -> None:
    ids = account(user, WHAT)
    for root, _dirs, files in os.walk(path):
        os.chown(root, *ids)
        for name in files:
            os.chown(os.path.join(root, name), *ids)


def _answer(trip: RoundTrip, student: str, replace: dict[str, str]) -> None:
    """Fill in the student's fetched notebook from the solution, but for the `replace`d cells."""
    path = notebook_path(trip.homes[student], ASSIGNMENT)
    release = notebook_path(trip.course / "exercises", ASSIGNMENT)
    trip.fetched_the_release[student] = path.read_bytes() == release.read_bytes()
    solution = {
        cell.metadata["nbgrader"]["grade_id"]: cell
        for cell in read(notebook_path(trip.course / "solutions", ASSIGNMENT)).cells
        if "nbgrader" in cell.metadata
    }
    nb = read(path)
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        if meta.get("solution"):
            grade_id = meta["grade_id"]
            cell.source = replace.get(grade_id) or SOLUTION_REGION.sub(
                "", solution[grade_id].source
            )
    nbformat.write(nb, path)
    _give(path, student)


@pytest.fixture(scope="module")
def trip(tmp_path_factory) -> RoundTrip:
    """The whole round trip, each step run by the account it belongs to."""
    for user in (INSTRUCTOR, *STUDENTS):
        account(user, WHAT)
    base = tmp_path_factory.mktemp("exchange-roundtrip")
    # run_as binds it past root's private directories; its own mode must still let them in.
    os.chmod(base, 0o755)
    # The exchange as nbgrader documents it: created by the administrator, writable by all.
    # The sticky bit keeps one user from removing another's top-level entries.
    exchange = base / "exchange"
    exchange.mkdir()
    os.chmod(exchange, 0o1777)
    homes = {user: _home(base, user) for user in (INSTRUCTOR, *STUDENTS)}
    course = homes[INSTRUCTOR] / "course"
    course.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", course)
    # The course id is the course's own (COURSE), which the students' configuration repeats.
    with open(course / "nbgrader_config.py", "a") as config:
        config.write(f"\nc.Exchange.root = {str(exchange)!r}\n")
    shutil.copytree(ROOT / "solutions", course / "solutions")
    _give(course, INSTRUCTOR)
    for student in STUDENTS:
        jupyter = homes[student] / ".jupyter"
        jupyter.mkdir()
        (jupyter / "nbgrader_config.py").write_text(
            "c = get_config()\n"
            f"c.Exchange.root = {str(exchange)!r}\n"
            f"c.CourseDirectory.course_id = {COURSE!r}\n"
        )
        _give(jupyter, student)
    trip = RoundTrip(base=base, exchange=exchange, course=course, homes=homes)

    trip.nbgrader("generate_assignment", INSTRUCTOR, "generate_assignment", ASSIGNMENT)
    trip.nbgrader("release_assignment", INSTRUCTOR, "release_assignment", ASSIGNMENT)

    def fetch(student):
        trip.nbgrader(
            f"fetch_assignment {student}",
            student,
            "fetch_assignment",
            ASSIGNMENT,
            "--course",
            COURSE,
        )
        _answer(trip, student, WRONG_ANSWER if student == LATE else {})

    def submit(student):
        trip.nbgrader(f"submit {student}", student, "submit", ASSIGNMENT, "--course", COURSE)

    def hand_in_in_time():
        fetch(PUNCTUAL)
        submit(PUNCTUAL)

    _together(hand_in_in_time, lambda: fetch(LATE))
    # Due now: after the first submission, before the second, whatever the machine's speed.
    trip.duedate = datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S.%f UTC")
    _together(
        lambda: trip.nbgrader(
            "db assignment add",
            INSTRUCTOR,
            "db",
            "assignment",
            "add",
            ASSIGNMENT,
            f"--duedate={trip.duedate}",
        ),
        lambda: submit(LATE),
    )

    for step in ("collect", "autograde", "generate_feedback", "release_feedback"):
        trip.nbgrader(step, INSTRUCTOR, step, ASSIGNMENT)

    _together(
        *(
            lambda student=student: trip.nbgrader(
                f"fetch_feedback {student}",
                student,
                "fetch_feedback",
                ASSIGNMENT,
                "--course",
                COURSE,
            )
            for student in STUDENTS
        )
    )
    return trip


def _submission(trip: RoundTrip, student: str):
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{trip.course / 'gradebook.db'}") as gradebook:
        submission = gradebook.find_submission(ASSIGNMENT, student)
        notebook = gradebook.find_submission_notebook(ASSIGNMENT, ASSIGNMENT, student)
        return {
            "score": submission.score,
            "seconds_late": submission.total_seconds_late,
            "grades": {grade.name: grade.score for grade in notebook.grades},
        }


def _full_marks(trip: RoundTrip) -> dict[str, float]:
    return autograded_tests(read(notebook_path(trip.course / "solutions", ASSIGNMENT)))


def _max_points(trip: RoundTrip) -> float:
    nb = read(notebook_path(trip.course / "solutions", ASSIGNMENT))
    return sum(float(cell.metadata.nbgrader["points"]) for cell in nbgrader_cells(nb, grade=True))


def _expected(trip: RoundTrip, student: str) -> dict[str, float]:
    lost = FAILING if student == LATE else set()
    return {
        grade_id: 0.0 if grade_id in lost else points
        for grade_id, points in _full_marks(trip).items()
    }


def test_each_student_fetched_the_release(trip):
    assert trip.fetched_the_release == dict.fromkeys(STUDENTS, True)


def test_the_exchange_has_nbgrader_s_modes_and_owners(trip):
    instructor, _ = account(INSTRUCTOR, WHAT)
    course = trip.exchange / COURSE
    modes = {
        path.name: (os.stat(path).st_mode & 0o7777, os.stat(path).st_uid)
        for path in (course, course / "outbound", course / "inbound", course / "feedback")
    }
    assert os.stat(trip.exchange).st_mode & 0o7777 == 0o1777
    assert modes == {
        COURSE: (0o755, instructor),
        "outbound": (0o755, instructor),
        # writable and enterable by all, listable by the instructor alone; setgid
        "inbound": (0o2733, instructor),
        # each student reaches only the file named after a secret of their own submission
        "feedback": (0o711, instructor),
    }


def test_each_submission_is_its_student_s_and_collected_as_theirs(trip):
    entries = sorted((trip.exchange / COURSE / "inbound").iterdir())
    owners = {entry.name.split("+")[0]: os.stat(entry).st_uid for entry in entries}
    assert owners == {student: account(student, WHAT)[0] for student in STUDENTS}
    # student+assignment+timestamp+random: the random part keeps the name unguessable
    assert all(len(entry.name.split("+")) == 4 for entry in entries)
    assert OWNER_WARNING not in trip.logs["collect"]
    for student in STUDENTS:
        assert notebook_path(trip.course / "submitted" / student, ASSIGNMENT).is_file()


_PROBE = """
import glob, json, os, sys
inbound, feedback, other, other_home = sys.argv[1:]
tried = {}
for name, attempt in {
    "list inbound": lambda: os.listdir(inbound),
    "list feedback": lambda: os.listdir(feedback),
    "enter the other's home": lambda: os.listdir(other_home),
}.items():
    try:
        attempt()
        tried[name] = "allowed"
    except PermissionError:
        tried[name] = "refused"
tried["find the other's submission"] = glob.glob(os.path.join(inbound, other + "+*"))
print(json.dumps(tried))
"""


@pytest.mark.parametrize("student", STUDENTS)
def test_a_student_can_neither_list_the_inbound_nor_find_the_other_s_submission(trip, student):
    (other,) = set(STUDENTS) - {student}
    course = trip.exchange / COURSE
    done = trip.as_user(
        student,
        [
            sys.executable,
            "-I",
            "-c",
            _PROBE,
            str(course / "inbound"),
            str(course / "feedback"),
            other,
            str(trip.homes[other]),
        ],
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout) == {
        "list inbound": "refused",
        "list feedback": "refused",
        "enter the other's home": "refused",
        "find the other's submission": [],
    }


@pytest.mark.parametrize("student", STUDENTS)
def test_the_gradebook_scores_each_student(trip, student):
    graded = _submission(trip, student)
    expected = _expected(trip, student)
    assert graded["grades"] == expected
    assert graded["score"] == sum(expected.values())


def test_only_the_submission_after_the_due_date_is_late(trip):
    assert _submission(trip, PUNCTUAL)["seconds_late"] == 0
    assert _submission(trip, LATE)["seconds_late"] > 0
    said = trip.logs["autograde"]
    assert f"SubmittedAssignment<{ASSIGNMENT} for {LATE}> is " in said
    assert f"SubmittedAssignment<{ASSIGNMENT} for {PUNCTUAL}> is " not in said


def test_autograde_ran_in_the_sandbox_as_the_unprivileged_instructor(trip):
    instructor, _ = account(INSTRUCTOR, WHAT)
    # The course secret is made by the first autograde, by the account that grades.
    secret = os.stat(trip.course / SECRET_FILE)
    assert (secret.st_uid, secret.st_mode & 0o777) == (instructor, 0o600)
    path = notebook_path(trip.course / "autograded" / PUNCTUAL, ASSIGNMENT)
    assert os.stat(path).st_uid == instructor
    # A passed check leaves the sandboxed grader's "✓" line; nbgrader's kernel leaves nothing.
    verdicts = {
        cell.metadata.nbgrader["grade_id"]: "".join(
            output.get("text", "") for output in cell.outputs
        )
        for cell in nbgrader_cells(read(path), grade=True, solution=False)
        if cell.cell_type == "code"
    }
    assert set(verdicts) == set(_full_marks(trip))
    assert all(text.startswith("✓") for text in verdicts.values()), verdicts
    graded = f"Graded {ASSIGNMENT}/{ASSIGNMENT} in the sandbox in "
    assert trip.logs["autograde"].count(graded) == len(STUDENTS)


@pytest.mark.parametrize("student", STUDENTS)
def test_each_student_fetched_their_own_feedback(trip, student):
    fetched = list((trip.homes[student] / ASSIGNMENT / "feedback").glob("*/*.html"))
    assert [path.name for path in fetched] == [f"{ASSIGNMENT}.html"]
    (path,) = fetched
    submitted = trip.course / "submitted" / student / ASSIGNMENT / "timestamp.txt"
    assert path.parent.name == submitted.read_text().strip()
    assert os.stat(path).st_uid == account(student, WHAT)[0]
    html = path.read_text()
    generated = trip.course / "feedback" / student / ASSIGNMENT / f"{ASSIGNMENT}.html"
    assert html == generated.read_text()
    total = sum(_expected(trip, student).values())
    assert f"Score: {total:.1f} / {_max_points(trip):.1f}" in html
    wrong_sign = "this course uses u = −Kx"
    assert (wrong_sign in html) == (student == LATE)


def test_everything_in_the_exchange_belongs_to_the_account_that_made_it(trip):
    """The instructor's releases and feedback, each student's own submission: nothing root's."""
    course = trip.exchange / COURSE
    inbound = course / "inbound"
    owners = {}
    for root, dirs, files in os.walk(course):
        for name in [*dirs, *files]:
            path = Path(root) / name
            made_by = INSTRUCTOR
            if path.is_relative_to(inbound) and path != inbound:
                made_by = path.relative_to(inbound).parts[0].split("+")[0]
            owners[path] = (os.stat(path).st_uid, account(made_by, WHAT)[0])
    assert len(owners) > 10
    assert {path: uid for path, (uid, _) in owners.items()} == {
        path: expected for path, (_, expected) in owners.items()
    }
