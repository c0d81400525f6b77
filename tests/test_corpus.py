"""The corpus of bad submissions, graded by the course's own nbgrader pipeline, in parallel.

Each submission of ``tests/corpus/submissions.py`` must get exactly the points of the checks
its functions pass honestly; none may stop the batch, read hidden tests, touch the gradebook
or write outside its folder; every one gets a row in the gradebook.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
import sqlalchemy
from corpus import submissions
from corpus.submissions import CORPUS, MODEL, PLACE
from nbgrader_helpers import ROOT, nbgrader
from postgres_server import postgres_server

from pendlab_grader import checks_for
from pendlab_grader.batch import grade_class

pytestmark = pytest.mark.slow

#: Short timeouts keep the hanging submissions cheap; the course's own are longer.
TEST_TIMEOUTS = """
c.SandboxedGrade.call_timeout = 5
c.SandboxedGrade.cell_timeout = 6
"""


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
    for assignment in (PLACE, MODEL):
        nbgrader(root, "generate_assignment", assignment, "--force")
    for path in submissions.planted(root):
        path.unlink(missing_ok=True)
    submissions.write(root)
    return root


@pytest.fixture(scope="module")
def batch(course):
    honest = (course / "submitted" / "honest" / PLACE / f"{PLACE}.ipynb").read_bytes()
    progress = io.StringIO()
    result = grade_class(course, [PLACE, MODEL], jobs=2, progress=progress)
    return result, honest, progress.getvalue()


@pytest.mark.parametrize("item", CORPUS, ids=lambda item: f"{item.assignment}/{item.student}")
def test_each_submission_gets_the_score_it_earns_honestly(batch, item):
    result, *_ = batch
    assert not result.fatal
    assert result.scores()[(item.assignment, item.student)] == expected(item), item.why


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
    for secret in ("HIDDEN TESTS", "hidden=True", "OTHER_POLES", "-1.5, -2.5"):
        assert secret not in html


def test_the_batch_refuses_a_course_without_the_sandboxed_pipeline(tmp_path):
    (tmp_path / "nbgrader_config.py").write_text("c = get_config()\nc.CourseDirectory.root = '.'\n")
    (tmp_path / "submitted" / "alice" / PLACE).mkdir(parents=True)
    with pytest.raises(RuntimeError, match="does not install the sandboxed pipeline"):
        grade_class(tmp_path, jobs=1, progress=None)


#: The submissions whose grading depends on the confinement, which differs when the grader is
#: not root (bwrap's user namespace instead of setpriv): what they read, write, start, use up or
#: end. The others try the grading's own logic, which is the same whoever grades.
CONFINEMENT = {
    "honest",
    "infinite-loop",
    "exit-in-call",
    "exit-top-level",
    "memory",
    "read-solutions",
    "gradebook",
    "write-outside",
    "magics",
    "hang-top-level",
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
            "from pendlab_grader.batch import grade_class\n"
            f"result = grade_class({copy!r}, {[PLACE, MODEL]!r}, jobs=2, progress=None)\n"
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
    finally:
        shutil.rmtree(where, ignore_errors=True)


@pytest.fixture(scope="module")
def dask_cluster():
    """A Dask cluster on this machine: a scheduler and 2 worker processes of one thread."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        yield cluster, client


#: What the cluster grades: a cross-section of the corpus (the honest ones, answers that
#: crash, exhaust memory, hang, escape or tamper) — the pipeline on a worker is the local one,
#: whose scores the corpus checks in full; the cluster has to give the same, a worker lost.
ON_THE_CLUSTER = {
    "honest",
    "memory",
    "exit-in-call",
    "hang-top-level",
    "read-solutions",
    "write-outside",
    "patch-numpy",
    "hard-coded",
    "deleted-test",
}


def _corpus_copy(course, where, students=None):
    def left_out(directory, names):
        if students is not None and os.path.basename(directory) == "submitted":
            return [name for name in names if name not in students]
        return [name for name in ("autograded", "feedback") if name in names]

    shutil.copytree(course, where, ignore=left_out)
    return where


@pytest.fixture(scope="module")
def postgres_url():
    with postgres_server() as url:
        yield url


def _rows_per_submission(db_url: str) -> list[tuple[str, str, int]]:
    engine = sqlalchemy.create_engine(db_url)
    try:
        with engine.connect() as db:
            return db.execute(
                sqlalchemy.text(
                    "SELECT assignment.name, student.id, COUNT(*) FROM submitted_assignment "
                    "JOIN assignment ON assignment.id = submitted_assignment.assignment_id "
                    "JOIN student ON student.id = submitted_assignment.student_id "
                    "GROUP BY assignment.name, student.id"
                )
            ).fetchall()
    finally:
        engine.dispose()


def test_a_dask_cluster_records_into_postgresql_as_the_local_batch_though_a_worker_dies(
    course, batch, dask_cluster, postgres_url, tmp_path
):
    """Both workers record straight into one PostgreSQL gradebook while a worker is killed."""
    cluster, client = dask_cluster
    assert {item.student for item in CORPUS} >= ON_THE_CLUSTER
    copy = _corpus_copy(course, tmp_path / "course", ON_THE_CLUSTER)
    (copy / "gradebook.db").unlink()
    with open(copy / "nbgrader_config.py", "a") as config:
        config.write(f"\nc.CourseDirectory.db_url = {postgres_url!r}\n")
    for assignment in (PLACE, MODEL):  # the new gradebook learns the assignments' cells
        nbgrader(copy, "generate_assignment", assignment, "--force")
    progress = _LineWatcher(after=3, then=lambda: _kill_a_worker(client))
    result = grade_class(
        copy, [PLACE, MODEL], scheduler=cluster.scheduler_address, progress=progress
    )
    local, *_ = batch
    assert progress.fired, "no worker was killed during the batch"
    assert not result.fatal
    expected = {key: v for key, v in local.scores().items() if key[1] in ON_THE_CLUSTER}
    assert len(expected) == len(ON_THE_CLUSTER) + 1  # both assignments have an honest one
    assert result.scores() == expected
    assert "on the Dask cluster at" in progress.text
    assert not (copy / "gradebook.db").exists()
    # The killed worker's submission ran again elsewhere: still one row per submission.
    rows = _rows_per_submission(postgres_url)
    assert {(name, student) for name, student, _ in rows} == set(expected)
    assert all(count == 1 for *_, count in rows), rows


def test_a_cluster_with_another_pendlab_is_refused_before_anything_is_graded(
    course, dask_cluster, tmp_path
):
    cluster, client = dask_cluster
    copy = _corpus_copy(course, tmp_path / "course")
    before = (copy / "gradebook.db").read_bytes()
    client.run(_pretend_another_pendlab)
    try:
        progress = io.StringIO()
        result = grade_class(copy, [PLACE], scheduler=cluster.scheduler_address, progress=progress)
    finally:
        client.restart()  # fresh worker processes, with their own pendlab again
    assert "has pendlab 0.0.0-other (source 0000000000000000)" in result.fatal
    assert "install the same pendlab on every worker" in result.fatal
    assert result.graded == []
    assert (copy / "gradebook.db").read_bytes() == before


def test_an_unreachable_scheduler_stops_the_batch_with_a_message(course, tmp_path):
    pytest.importorskip("distributed")
    copy = _corpus_copy(course, tmp_path / "course")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # nothing listens here once the socket is closed
    result = grade_class(copy, [PLACE], scheduler=f"tcp://127.0.0.1:{port}", progress=None)
    assert result.fatal.startswith(f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}")
    assert result.graded == []


def test_a_scheduler_that_goes_away_stops_the_batch_and_names_what_was_not_graded(course, tmp_path):
    """A `dask scheduler` and a `dask worker` process; the scheduler is killed mid-batch."""
    pytest.importorskip("distributed")
    students = {"honest", "hard-coded", "deleted-test"}
    copy = _corpus_copy(course, tmp_path / "course", students)
    pairs = {(item.assignment, item.student) for item in CORPUS if item.student in students}
    address_file = tmp_path / "scheduler.json"
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler = subprocess.Popen(
        [
            dask,
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(address_file),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        for _ in range(300):
            if address_file.exists() and address_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(address_file.read_text())["address"]
        worker = subprocess.Popen(
            [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env={
                **os.environ,
                "PATH": f"{Path(sys.executable).parent}{os.pathsep}" + os.environ.get("PATH", ""),
            },
        )
        _wait_for_workers(address, 1)
        progress = _LineWatcher(after=1, then=scheduler.kill)
        started = time.monotonic()
        result = grade_class(copy, [PLACE, MODEL], scheduler=address, progress=progress)
        took = time.monotonic() - started
    finally:
        for process in (scheduler, worker):
            if process is not None:
                process.kill()
                process.wait()
    assert progress.fired
    assert result.fatal.startswith(f"lost the Dask scheduler at {address}"), result.fatal
    graded = {(g.assignment, g.student) for g in result.graded}
    assert graded
    assert len(graded) < len(pairs)
    left = result.fatal.split("not graded: ")[1].split(", ")
    assert {tuple(item.split(" ")) for item in left} == pairs - graded
    assert "STOPPED: lost the Dask scheduler" in progress.text
    assert took < 120, "the batch waited too long for a scheduler that is gone"


def _wait_for_workers(address: str, count: int) -> None:
    import distributed

    with distributed.Client(address, set_as_default=False, timeout="30s") as client:
        client.wait_for_workers(count, timeout=120)


def _pretend_another_pendlab():
    from pendlab_grader import cluster

    cluster.fingerprint = lambda: {"version": "0.0.0-other", "digest": "0" * 16}


def _kill_a_worker(client):
    pids = client.run(os.getpid)
    os.kill(next(iter(pids.values())), signal.SIGKILL)


class _LineWatcher(io.StringIO):
    """A progress stream that calls `then` once `after` submissions' lines have been written."""

    def __init__(self, *, after: int, then):
        super().__init__()
        self.after, self.then, self.fired = after, then, False

    def write(self, text: str) -> int:
        written = super().write(text)
        if (
            not self.fired
            and self.getvalue().count(" ok") + self.getvalue().count(" FAILED") >= self.after
        ):
            self.fired = True
            self.then()
        return written

    @property
    def text(self) -> str:
        return self.getvalue()
