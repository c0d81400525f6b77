"""A PostgreSQL server of the test's own, for the gradebook of a class graded on a cluster.

:func:`postgres_server` initialises a database cluster in a new temporary directory with
Debian's ``postgresql`` binaries (``initdb``, ``pg_ctl``), starts it listening on a Unix socket
in that directory only (no TCP port), creates one database and yields its SQLAlchemy URL
(``postgresql+psycopg://pendlab@/gradebook?host=<socket directory>``). The server is stopped
and the directory removed at the end.

PostgreSQL refuses to run as root: as root the server runs as the ``postgres`` account that
Debian's package makes. Without the binaries or the driver the test skips, except under
``CI=true`` (``.ci/run`` installs both), where it fails.
"""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shutil
import subprocess
import tempfile
from collections.abc import Iterator

import pytest

DATABASE = "gradebook"
ROLE = "pendlab"


def _unavailable(reason: str):
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"cannot start a PostgreSQL server for the test: {reason}")
    pytest.skip(f"cannot start a PostgreSQL server for the test: {reason}")


def _binaries() -> str:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    if not found and shutil.which("pg_ctl"):
        found = [shutil.which("pg_ctl")]
    if not found:
        _unavailable("no pg_ctl (install Debian's postgresql package)")
    return os.path.dirname(found[-1])


@contextlib.contextmanager
def postgres_server() -> Iterator[str]:
    """Start a server, yield the URL of its empty database ``gradebook``, stop the server."""
    try:
        import psycopg  # noqa: F401
    except ImportError:
        _unavailable("the psycopg driver is not installed (the grading extra has it)")
    bin_dir = _binaries()
    where = tempfile.mkdtemp(prefix="pendlab-postgres-")
    prefix: list[str] = []
    if os.geteuid() == 0:
        try:
            owner = pwd.getpwnam("postgres")
        except KeyError:
            shutil.rmtree(where)
            _unavailable("running as root and there is no postgres account to run the server")
        os.chown(where, owner.pw_uid, owner.pw_gid)
        prefix = ["setpriv", f"--reuid={owner.pw_uid}", f"--regid={owner.pw_gid}"]
        prefix += ["--init-groups", "--"]
    data = os.path.join(where, "data")
    log = os.path.join(where, "server.log")

    def run(*command: str) -> None:
        done = subprocess.run(
            [*prefix, *command], capture_output=True, text=True, cwd=where, timeout=120
        )
        if done.returncode != 0:
            detail = done.stdout + done.stderr
            if os.path.exists(log):
                with open(log) as file:
                    detail += file.read()[-2000:]
            raise RuntimeError(f"{os.path.basename(command[0])} failed:\n{detail}")

    try:
        run(f"{bin_dir}/initdb", "-D", data, "-U", ROLE, "-A", "trust", "-E", "UTF8", "--no-sync")
        options = f"-k {where} -c listen_addresses='' -c fsync=off -c max_connections=50"
        run(f"{bin_dir}/pg_ctl", "-D", data, "-l", log, "-o", options, "-w", "start")
        try:
            run(f"{bin_dir}/createdb", "-h", where, "-U", ROLE, DATABASE)
            yield f"postgresql+psycopg://{ROLE}@/{DATABASE}?host={where}"
        finally:
            run(f"{bin_dir}/pg_ctl", "-D", data, "-m", "immediate", "-w", "stop")
    finally:
        shutil.rmtree(where, ignore_errors=True)
