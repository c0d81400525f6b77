"""What the cluster batch checks before it grades, on a stand-in client (no cluster started).

The real cluster — a LocalCluster of two worker processes grading the corpus into a PostgreSQL
gradebook — is tested in ``test_corpus.py``.
"""

from __future__ import annotations

import socket
from types import SimpleNamespace

import pytest

from pendlab_grader import cluster
from pendlab_grader.autograde import SandboxedGrade

SQLITE = "sqlite:////srv/course/gradebook.db"
POSTGRES = "postgresql+psycopg://grader@db.example.org/pendlab"


class _Client:
    """Answers `run` with the reports the test gives, as Dask's client would per worker."""

    def __init__(self, reports: dict[str, dict]):
        self.reports = reports
        self.scheduler = SimpleNamespace(address="tcp://scheduler:8786")

    def run(self, function, *args):
        return self.reports


def _report(host: str, **changes) -> dict:
    return {**cluster.fingerprint(), "sees_course": True, "host": host, **changes}


def test_workers_on_this_machine_may_share_a_sqlite_gradebook(tmp_path):
    here = socket.gethostname()
    client = _Client({"tcp://w1": _report(here), "tcp://w2": _report(here)})
    assert cluster.check_workers(client, tmp_path, SQLITE) == 2


def test_a_worker_on_another_machine_is_refused_with_a_sqlite_gradebook(tmp_path):
    client = _Client(
        {"tcp://w1": _report(socket.gethostname()), "tcp://w2": _report("node-7.cluster")}
    )
    with pytest.raises(cluster.ClusterError) as refused:
        cluster.check_workers(client, tmp_path, SQLITE)
    message = str(refused.value)
    assert "tcp://w2 runs on node-7.cluster" in message
    assert "tcp://w1" not in message
    assert "set c.CourseDirectory.db_url in nbgrader_config.py to a PostgreSQL" in message


def test_workers_on_other_machines_may_share_a_postgresql_gradebook(tmp_path):
    client = _Client({"tcp://w1": _report("node-1"), "tcp://w2": _report("node-2")})
    assert cluster.check_workers(client, tmp_path, POSTGRES) == 2


def test_every_reason_to_refuse_is_named_at_once(tmp_path):
    client = _Client(
        {
            "tcp://w1": _report("node-1", sees_course=False),
            "tcp://w2": _report(socket.gethostname(), version="0.0.1"),
        }
    )
    with pytest.raises(cluster.ClusterError) as refused:
        cluster.check_workers(client, tmp_path, SQLITE)
    message = str(refused.value)
    assert f"tcp://w1 does not see the course at {tmp_path}" in message
    assert "tcp://w1 runs on node-1" in message
    assert "tcp://w2 has pendlab 0.0.1" in message


def test_a_cluster_without_workers_says_how_to_start_one(tmp_path):
    with pytest.raises(cluster.ClusterError, match="dask worker tcp://scheduler:8786"):
        cluster.check_workers(_Client({}), tmp_path, SQLITE)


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
