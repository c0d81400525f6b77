"""The class batch on a Dask cluster: what it checks before it grades, its TLS, and real clusters.

First on a stand-in client (no cluster started): the checks of the workers. Then the course's
certificates and the scheduler addresses the batch accepts. Then real clusters on this
machine, over TLS with the course's certificates: a LocalCluster of two worker processes
grading a cross-section of the corpus into a PostgreSQL gradebook the test starts, a worker
killed on the way; a cluster of another pendlab refused; clients without the course's
certificate turned away; and a ``dask scheduler`` and a ``dask worker`` started from their
command lines as the chapter for instructors starts them, the scheduler killed mid-batch.
"""

from __future__ import annotations

import datetime
import io
import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import sqlalchemy
from corpus import submissions
from corpus.submissions import CORPUS, MODEL, PLACE
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.x509.oid import ExtendedKeyUsageOID
from nbgrader_helpers import ROOT, nbgrader
from postgres_server import postgres_server

from pendlab_grader import checks_for
from pendlab_grader.classgrading import Status, cluster, grade_class, security
from pendlab_grader.classgrading.certificates import make_certificates
from pendlab_grader.preprocessors import SandboxedGrade

SQLITE = "sqlite:////srv/course/gradebook.db"
POSTGRES = "postgresql+psycopg://grader@db.example.org/pendlab"


class _Client:
    """Answers `run` with the reports the test gives, as Dask's client would per worker."""

    def __init__(self, reports: dict[str, dict], address: str = "tls://scheduler:8786"):
        self.reports = reports
        self.scheduler = SimpleNamespace(address=address)

    def run(self, function, *args):
        return self.reports


def _report(host: str, **changes) -> dict:
    return {**cluster.fingerprint(), "sees_course": True, "host": host, **changes}


def test_workers_on_this_machine_may_share_a_sqlite_gradebook(tmp_path):
    here = socket.gethostname()
    client = _Client({"tls://w1": _report(here), "tls://w2": _report(here)})
    assert cluster.check_workers(client, tmp_path, SQLITE) == 2


def test_a_worker_on_another_machine_is_refused_with_a_sqlite_gradebook(tmp_path):
    client = _Client(
        {"tls://w1": _report(socket.gethostname()), "tls://w2": _report("node-7.cluster")}
    )
    with pytest.raises(cluster.ClusterError) as refused:
        cluster.check_workers(client, tmp_path, SQLITE)
    message = str(refused.value)
    assert "tls://w2 runs on node-7.cluster" in message
    assert "tls://w1" not in message
    assert "set c.CourseDirectory.db_url in nbgrader_config.py to a PostgreSQL" in message


def test_workers_on_other_machines_may_share_a_postgresql_gradebook(tmp_path):
    client = _Client({"tls://w1": _report("node-1"), "tls://w2": _report("node-2")})
    assert cluster.check_workers(client, tmp_path, POSTGRES) == 2


def test_every_reason_to_refuse_is_named_at_once(tmp_path):
    client = _Client(
        {
            "tls://w1": _report("node-1", sees_course=False),
            "tls://w2": _report(socket.gethostname(), version="0.0.1"),
        }
    )
    with pytest.raises(cluster.ClusterError) as refused:
        cluster.check_workers(client, tmp_path, SQLITE)
    message = str(refused.value)
    assert f"tls://w1 does not see the course at {tmp_path}" in message
    assert "tls://w1 runs on node-1" in message
    assert "tls://w2 has pendlab 0.0.1" in message


def test_a_cluster_without_workers_says_how_to_start_one_with_the_certificates(tmp_path):
    with pytest.raises(cluster.ClusterError) as refused:
        cluster.check_workers(_Client({}), tmp_path, SQLITE, tmp_path / "tls")
    assert (
        "dask worker tls://scheduler:8786 --nworkers auto --nthreads 1 "
        f"--tls-ca-file {tmp_path / 'tls' / 'ca.pem'} --tls-cert {tmp_path / 'tls' / 'worker.pem'} "
        f"--tls-key {tmp_path / 'tls' / 'worker-key.pem'}"
    ) in str(refused.value)


@pytest.mark.parametrize(
    ("db_url", "socket_directory"),
    [
        ("postgresql+psycopg://grader@/pendlab?host=/run/pendlab-db", "/run/pendlab-db"),
        ("postgresql:///pendlab?host=/var/run/postgresql", "/var/run/postgresql"),
    ],
)
def test_the_child_must_not_see_a_postgresql_servers_socket(tmp_path, db_url, socket_directory):
    grader = SandboxedGrade()
    hidden = grader._hidden_paths({"nbgrader": {"db_url": db_url}})
    assert socket_directory in hidden


def test_a_postgresql_server_over_tcp_hides_no_extra_path():
    grader = SandboxedGrade()
    plain = grader._hidden_paths({"nbgrader": {"db_url": ""}})
    assert grader._hidden_paths({"nbgrader": {"db_url": POSTGRES}}) == plain


# -- the course's certificates and the addresses the batch accepts ------------------------------


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    """The course's certificates, and another CA's (a stranger's), made once for the module."""
    where = tmp_path_factory.mktemp("tls")
    make_certificates(where / "course")
    make_certificates(where / "stranger")
    return where / "course", where / "stranger"


def _load(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_the_certificates_are_signed_by_the_course_ca_and_readable_by_the_owner_only(
    certificates,
):
    course, stranger = certificates
    names = {p.name for p in course.iterdir()}
    assert names == {
        "ca.pem",
        ".gitignore",
        *(f"{role}.pem" for role in security.ROLES),
        *(f"{role}-key.pem" for role in security.ROLES),
    }, "the CA's key must not be kept"
    assert stat.S_IMODE(course.stat().st_mode) == 0o700
    for path in course.glob("*.pem"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert (course / ".gitignore").read_text().splitlines()[-1] == "*"
    ca = _load(course / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    now = datetime.datetime.now(datetime.UTC)
    for role in security.ROLES:
        cert = _load(security.certificate(course, role))
        cert.verify_directly_issued_by(ca)
        with pytest.raises(InvalidSignature):  # the stranger's CA did not sign it
            cert.verify_directly_issued_by(_load(stranger / "ca.pem"))
        usage = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        # A scheduler and a worker connect to each other: each end is client and server.
        assert set(usage) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
        assert cert.not_valid_before_utc < now < cert.not_valid_after_utc
        assert cert.not_valid_after_utc - now > datetime.timedelta(days=364)


def test_certificates_already_made_are_replaced_only_when_asked(tmp_path):
    first = make_certificates(tmp_path / "tls", days=30)
    before = (tmp_path / "tls" / "ca.pem").read_bytes()
    with pytest.raises(FileExistsError, match="pass --replace to make a new set"):
        make_certificates(tmp_path / "tls")
    assert (tmp_path / "tls" / "ca.pem").read_bytes() == before
    assert make_certificates(tmp_path / "tls", replace=True) == first
    assert (tmp_path / "tls" / "ca.pem").read_bytes() != before
    with pytest.raises(ValueError, match="days must be a positive whole number"):
        make_certificates(tmp_path / "other", days=0)


@pytest.mark.process
def test_the_certificates_command_says_how_to_start_the_cluster(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "pendlab_grader.classgrading.certificates"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    where = tmp_path / security.DEFAULT_DIRECTORY
    assert (where / "client-key.pem").is_file()
    assert f"dask scheduler --protocol tls --tls-ca-file {where / 'ca.pem'}" in done.stdout
    assert f"--tls-cert {where / 'worker.pem'} --tls-key {where / 'worker-key.pem'}" in done.stdout
    again = subprocess.run(
        [sys.executable, "-m", "pendlab_grader.classgrading.certificates"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert again.returncode == 2
    assert "already holds the cluster's certificates" in again.stderr


def test_a_tls_scheduler_is_reached_with_the_course_certificates_and_encryption_required(
    certificates,
):
    course, _ = certificates
    found = security.scheduler_security("tls://scheduler-host:8786", course)
    assert found.require_encryption
    assert found.tls_ca_file == str(course / "ca.pem")
    assert found.tls_client_cert == str(course / "client.pem")
    assert found.tls_client_key == str(course / "client-key.pem")


def test_a_tls_scheduler_without_the_certificates_says_how_to_make_them(tmp_path):
    with pytest.raises(FileNotFoundError, match="make cluster-certificates"):
        security.scheduler_security("tls://scheduler-host:8786", tmp_path / "nothing")


@pytest.mark.parametrize("address", ["tcp://scheduler-host:8786", "scheduler-host:8786"])
def test_a_plain_tcp_scheduler_is_refused_unless_asked_for(certificates, address):
    course, _ = certificates
    with pytest.raises(ValueError, match="refusing the plain TCP scheduler") as refused:
        security.scheduler_security(address, course)
    message = str(refused.value)
    assert message.startswith(f"refusing the plain TCP scheduler {address}:")
    assert "tls://scheduler-host:8786" in message
    assert "--insecure-plain-tcp" in message
    assert security.scheduler_security(address, course, insecure_plain_tcp=True) is None


def test_a_scheduler_of_another_protocol_is_refused(certificates):
    with pytest.raises(ValueError, match="expected the scheduler's address as tls://host:port"):
        security.scheduler_security("ws://scheduler-host:8786", certificates[0])
    with pytest.raises(ValueError, match="expected the scheduler's address as tls://host:port"):
        security.scheduler_security("", certificates[0])
    with pytest.raises(TypeError, match="must be a string"):
        security.scheduler_security(None, certificates[0])


def _small_course(where: Path) -> Path:
    """A course directory with the course's configuration and one submission, never graded."""
    where.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", where / "nbgrader_config.py")
    (where / "submitted" / "alice" / PLACE).mkdir(parents=True)
    return where


@pytest.mark.process
def test_the_batch_refuses_a_plain_tcp_scheduler_before_anything_is_graded(tmp_path):
    course = _small_course(tmp_path / "course")
    progress = io.StringIO()
    result = grade_class(course, scheduler="tcp://127.0.0.1:8786", progress=progress)
    assert result.fatal.startswith("refusing the plain TCP scheduler tcp://127.0.0.1:8786")
    assert "STOPPED: refusing the plain TCP scheduler" in progress.getvalue()
    assert result.graded == []
    assert not (course / "gradebook.db").exists()
    command = subprocess.run(
        [sys.executable, "-m", "pendlab_grader.batch", "--scheduler", "tcp://127.0.0.1:8786"],
        cwd=course,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert command.returncode == 2
    assert "--insecure-plain-tcp to grade over plain TCP" in command.stderr


# -- real clusters ------------------------------------------------------------------------------

#: Short timeouts keep the hanging submissions cheap; the course's own are longer.
TEST_TIMEOUTS = """
c.SandboxedGrade.call_timeout = 5
c.SandboxedGrade.cell_timeout = 6
"""

#: What the cluster grades: a cross-section of the corpus (the honest ones, answers that
#: crash, exhaust memory, hang, escape or tamper) — the pipeline on a worker is the local one,
#: whose scores ``test_corpus.py`` checks in full; the cluster has to give the same scores, the
#: corpus's, a worker lost.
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


#: The assignments the clusters grade.
ON_DASK = (PLACE, MODEL)


def _items(students) -> list:
    return [i for i in CORPUS if i.student in students and i.assignment in ON_DASK]


def _expected(students) -> dict[tuple[str, str], float]:
    """The corpus's score of each of these students' submissions of :data:`ON_DASK`."""
    return {
        (item.assignment, item.student): sum(
            checks_for(item.assignment)[grade_id].points for grade_id in item.passes
        )
        for item in _items(students)
    }


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """The corpus's cross-section in a course of its own, with a SQLite gradebook."""
    root = tmp_path_factory.mktemp("cluster-course")
    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, root / name)
    config = (ROOT / "nbgrader_config.py").read_text() + TEST_TIMEOUTS
    (root / "nbgrader_config.py").write_text(config)
    for assignment in ON_DASK:
        nbgrader(root, "generate_assignment", assignment, "--force")
    for path in submissions.planted(root):
        path.unlink(missing_ok=True)
    for item in _items(ON_THE_CLUSTER):  # as submissions.write puts the whole corpus
        folder = root / "submitted" / item.student / item.assignment
        folder.mkdir(parents=True, exist_ok=True)
        for name, content in item.build(root).items():
            (folder / name).write_bytes(content)
    return root


def _corpus_copy(course, where, students=None):
    def left_out(directory, names):
        if students is not None and os.path.basename(directory) == "submitted":
            return [name for name in names if name not in students]
        return [name for name in ("autograded", "feedback") if name in names]

    shutil.copytree(course, where, ignore=left_out)
    return where


@pytest.fixture(scope="module")
def dask_cluster(certificates):
    """A Dask cluster on this machine over TLS: a scheduler and 2 worker processes of one thread.

    Yields the cluster, a client of the test's own, and the course's certificates directory.
    """
    distributed = pytest.importorskip("distributed")
    course_tls, _ = certificates
    every_role = security.course_security(course_tls, security.ROLES)
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            protocol="tls",
            host="127.0.0.1",
            security=every_role,
        ) as local,
        distributed.Client(local, security=every_role, set_as_default=False) as client,
    ):
        assert local.scheduler_address.startswith("tls://")
        yield local, client, course_tls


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


@pytest.mark.slow
def test_a_tls_cluster_records_into_postgresql_the_corpus_scores_though_a_worker_dies(
    course, dask_cluster, postgres_url, tmp_path
):
    """Both workers record straight into one PostgreSQL gradebook while a worker is killed."""
    local, client, course_tls = dask_cluster
    assert {item.student for item in CORPUS} >= ON_THE_CLUSTER
    copy = _corpus_copy(course, tmp_path / "course")
    (copy / "gradebook.db").unlink()
    with open(copy / "nbgrader_config.py", "a") as config:
        config.write(f"\nc.CourseDirectory.db_url = {postgres_url!r}\n")
    for assignment in ON_DASK:  # the new gradebook learns the assignments' cells
        nbgrader(copy, "generate_assignment", assignment, "--force")
    progress = _LineWatcher(after=3, then=lambda: _kill_a_worker(client))
    result = grade_class(
        copy, list(ON_DASK), scheduler=local.scheduler_address, tls=course_tls, progress=progress
    )
    assert progress.fired, "no worker was killed during the batch"
    assert not result.fatal, result.fatal
    expected = _expected(ON_THE_CLUSTER)
    assert len(expected) == len(ON_THE_CLUSTER) + 1  # both assignments have an honest one
    assert result.scores() == expected
    assert all(outcome.status is Status.GRADED for outcome in result.graded)
    assert f"on the Dask cluster at {local.scheduler_address} (2 workers)" in progress.text
    assert not (copy / "gradebook.db").exists()
    # The killed worker's submission ran again elsewhere: still one row per submission.
    rows = _rows_per_submission(postgres_url)
    assert {(name, student) for name, student, _ in rows} == set(expected)
    assert all(count == 1 for *_, count in rows), rows


@pytest.mark.slow
def test_a_cluster_with_another_pendlab_is_refused_before_anything_is_graded(
    course, dask_cluster, tmp_path
):
    local, client, course_tls = dask_cluster
    copy = _corpus_copy(course, tmp_path / "course")
    before = (copy / "gradebook.db").read_bytes()
    client.run(_pretend_another_pendlab)
    try:
        progress = io.StringIO()
        result = grade_class(
            copy, [PLACE], scheduler=local.scheduler_address, tls=course_tls, progress=progress
        )
    finally:
        client.restart()  # fresh worker processes, with their own pendlab again
    assert "has pendlab 0.0.0-other (source 0000000000000000)" in result.fatal
    assert "install the same pendlab on every worker" in result.fatal
    assert result.graded == []
    assert (copy / "gradebook.db").read_bytes() == before


@pytest.mark.slow
def test_the_scheduler_turns_away_whoever_lacks_the_course_certificate(
    dask_cluster, certificates, tmp_path
):
    import distributed
    from distributed.comm.core import CommClosedError
    from distributed.security import Security

    local, _, course_tls = dask_cluster
    _, stranger = certificates
    address = local.scheduler_address
    strangers = {
        # Another CA's certificate, and another CA trusted: neither end accepts the other.
        "another course": security.course_security(stranger),
        # The course's CA trusted, but a certificate it did not sign: the scheduler refuses it.
        "a certificate of its own": Security(
            tls_ca_file=str(course_tls / "ca.pem"),
            tls_client_cert=str(stranger / "client.pem"),
            tls_client_key=str(stranger / "client-key.pem"),
            require_encryption=True,
        ),
    }
    for credentials in strangers.values():
        with pytest.raises(CommClosedError):
            distributed.Client(address, security=credentials, timeout="10s", set_as_default=False)
    with pytest.raises(CommClosedError):  # no TLS at all
        distributed.Client(address.replace("tls://", "tcp://"), timeout="10s", set_as_default=False)
    small = _small_course(tmp_path / "course")
    result = grade_class(small, [PLACE], scheduler=address, tls=stranger, progress=None)
    assert result.fatal.startswith(
        f"the Dask scheduler at {address} and this batch do not accept each other's certificate"
    ), result.fatal
    assert result.graded == []
    assert not (small / "gradebook.db").exists()


def test_plain_tcp_is_used_when_asked_for(tmp_path):
    distributed = pytest.importorskip("distributed")
    small = _small_course(tmp_path / "course")
    with distributed.LocalCluster(
        n_workers=0, processes=False, protocol="tcp", dashboard_address=":0", host="127.0.0.1"
    ) as plain:
        address = plain.scheduler_address
        assert address.startswith("tcp://")
        refused = grade_class(small, [PLACE], scheduler=address, progress=None)
        asked = grade_class(
            small, [PLACE], scheduler=address, insecure_plain_tcp=True, progress=None
        )
    assert refused.fatal.startswith(f"refusing the plain TCP scheduler {address}")
    # Connected, and refused only for having no workers to grade with.
    assert asked.fatal.startswith(f"the scheduler at {address} has no workers"), asked.fatal
    assert f"`dask worker {address} --nworkers auto --nthreads 1`" in asked.fatal


@pytest.mark.slow
def test_an_unreachable_scheduler_stops_the_batch_with_a_message(certificates, tmp_path):
    pytest.importorskip("distributed")
    small = _small_course(tmp_path / "course")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # nothing listens here once the socket is closed
    result = grade_class(
        small, [PLACE], scheduler=f"tls://127.0.0.1:{port}", tls=certificates[0], progress=None
    )
    assert result.fatal.startswith(f"cannot reach the Dask scheduler at tls://127.0.0.1:{port}")
    assert result.graded == []


def _tls_options(directory: Path, role: str) -> list[str]:
    return [
        "--tls-ca-file",
        str(directory / "ca.pem"),
        "--tls-cert",
        str(security.certificate(directory, role)),
        "--tls-key",
        str(security.key(directory, role)),
    ]


@pytest.mark.slow
def test_a_scheduler_that_goes_away_stops_the_batch_and_names_what_was_not_graded(
    course, certificates, tmp_path
):
    """A `dask scheduler` and a `dask worker` process over TLS; the scheduler is killed."""
    pytest.importorskip("distributed")
    course_tls, _ = certificates
    students = {"honest", "hard-coded", "deleted-test"}
    copy = _corpus_copy(course, tmp_path / "course", students)
    pairs = set(_expected(students))
    address_file = tmp_path / "scheduler.json"
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler = subprocess.Popen(
        [
            dask,
            "scheduler",
            "--protocol",
            "tls",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            *_tls_options(course_tls, "scheduler"),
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
        assert address.startswith("tls://127.0.0.1:")
        worker = subprocess.Popen(
            [
                dask,
                "worker",
                address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                *_tls_options(course_tls, "worker"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env={
                **os.environ,
                "PATH": f"{Path(sys.executable).parent}{os.pathsep}" + os.environ.get("PATH", ""),
            },
        )
        _wait_for_workers(address, 1, course_tls)
        progress = _LineWatcher(after=1, then=scheduler.kill)
        started = time.monotonic()
        result = grade_class(
            copy, list(ON_DASK), scheduler=address, tls=course_tls, progress=progress
        )
        took = time.monotonic() - started
    finally:
        for process in (scheduler, worker):
            if process is not None:
                process.kill()
                process.wait()
    assert progress.fired
    assert result.fatal.startswith(f"lost the Dask scheduler at {address}"), result.fatal
    graded = {outcome.pair for outcome in result.graded}
    assert graded
    assert len(graded) < len(pairs)
    left = result.fatal.split("not graded: ")[1].split(", ")
    assert {tuple(item.split(" ")) for item in left} == pairs - graded
    assert "STOPPED: lost the Dask scheduler" in progress.text
    assert took < 120, "the batch waited too long for a scheduler that is gone"


def _wait_for_workers(address: str, count: int, course_tls: Path) -> None:
    import distributed

    with distributed.Client(
        address,
        security=security.course_security(course_tls),
        set_as_default=False,
        timeout="30s",
    ) as client:
        client.wait_for_workers(count, timeout=120)


def _pretend_another_pendlab():
    from pendlab_grader.classgrading import cluster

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
