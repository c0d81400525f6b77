"""The Dask engine: one task per submission, graded where a worker of the cluster runs.

``python -m pendlab_grader.batch --scheduler tls://host:8786`` hands each (assignment, student)
pair to the Dask scheduler at that address as one task, :func:`~.worker.grade`: a worker runs
the same sandboxed pipeline with the same course configuration as a process of the local pool
(the first task a worker process gets makes it the course's grader, and every later one reuses
it), and the task returns the submission's :class:`~.outcome.Outcome`.

The batch reaches the scheduler over TLS with the course's certificates, and the scheduler and
the workers accept nobody without one (:mod:`~pendlab_grader.classgrading.security`); a plain
``tcp://`` scheduler is refused unless asked for explicitly.

What the workers must have:

- the course directory at the same path, through a shared file system (the submissions, the
  gradebook, ``nbgrader_config.py`` and the course secret are read and written there);
- the same pendlab: :func:`check_workers` compares each worker's pendlab — its version and a
  digest of its source — with the batch's and refuses the cluster, naming the workers that
  differ, before anything is graded;
- a gradebook they can all write to: a PostgreSQL database named by ``CourseDirectory.db_url``
  (``postgresql+psycopg://user@host/db``), where every worker records its submissions directly
  and at the same time. A SQLite gradebook works only with workers on the batch's own machine,
  which take turns writing the file (as the local batch's processes do); workers on other
  machines are refused, since SQLite's locking does not hold over a network file system;
- bubblewrap, as for the local batch (a worker where the sandbox cannot be set up stops the
  batch: nothing runs unconfined).

Faults are Dask's to handle: the tasks of a worker that dies run again on another (a submission
is graded with ``--force``, so a second run replaces whatever the first had written), and a
task whose workers keep dying is reported as that submission's loss. If the scheduler goes
away, the batch stops and says which submissions were not graded.

A worker grades one submission at a time (the sandbox's spare child and nbgrader's state are
the process's own); start workers with one thread each and as many processes as cores
(:func:`~.security.worker_command`).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import socket
import ssl
from collections.abc import Iterator
from concurrent.futures import CancelledError
from pathlib import Path

from . import worker
from .outcome import Outcome, Status
from .security import scheduler_security, worker_command

__all__ = ["ClusterError", "check_workers", "connect", "fingerprint", "grade_on_cluster"]


class ClusterError(RuntimeError):
    """The cluster cannot grade this course: refused, unreachable, lost, or its workers differ."""


def fingerprint() -> dict[str, str]:
    """This process's pendlab: its version and a digest of every module's source."""
    import pendlab

    package = Path(pendlab.__file__).parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return {"version": pendlab.__version__, "digest": digest.hexdigest()[:16]}


def _worker_report(course: str) -> dict[str, str | bool]:
    """What a worker reports at the start: its pendlab, and whether it sees the course."""
    seen = os.path.isfile(os.path.join(course, "nbgrader_config.py"))
    return {**fingerprint(), "sees_course": seen, "host": socket.gethostname()}


def check_workers(
    client, course: str | os.PathLike, db_url: str = "", tls: str | os.PathLike = ""
) -> int:
    """Refuse a cluster whose workers cannot grade `course` as this process would.

    `db_url` is the course's gradebook: a SQLite one refuses workers on other machines. `tls`
    is the course's certificates directory, named in the command line to start a worker.

    Returns
    -------
    int
        The number of workers.

    Raises
    ------
    ClusterError
        If the cluster has no workers, a worker does not see the course directory at the same
        path, a worker's pendlab is not this one (another version, or the same version with
        other source), or the gradebook is SQLite and a worker runs on another machine.
    """
    course = str(Path(course).resolve())
    reports = client.run(_worker_report, course)
    address = client.scheduler.address
    if not reports:
        raise ClusterError(
            f"the scheduler at {address} has no workers: start some with "
            f"`{worker_command(address, tls)}`"
        )
    ours = fingerprint()
    problems = []
    for name, report in sorted(reports.items()):
        if not report["sees_course"]:
            problems.append(
                f"{name} does not see the course at {course} (share it at the same path)"
            )
        if db_url.startswith("sqlite") and report["host"] != socket.gethostname():
            problems.append(
                f"{name} runs on {report['host']}, and the gradebook is SQLite ({db_url}), "
                "which workers on other machines cannot share: set c.CourseDirectory.db_url "
                "in nbgrader_config.py to a PostgreSQL database"
            )
        theirs = {key: report[key] for key in ours}
        if theirs != ours:
            problems.append(
                f"{name} has pendlab {theirs['version']} (source {theirs['digest']}), "
                f"this batch {ours['version']} (source {ours['digest']})"
            )
    if problems:
        raise ClusterError(
            "the cluster's workers cannot grade this course as this batch would:\n  "
            + "\n  ".join(problems)
            + "\ninstall the same pendlab on every worker (pip install <the course's wheel>)"
        )
    return len(reports)


def connect(
    scheduler: str,
    course: str | os.PathLike,
    db_url: str = "",
    *,
    tls: str | os.PathLike,
    insecure_plain_tcp: bool = False,
):
    """A Dask client of the scheduler at `scheduler` whose workers can grade `course`.

    Parameters
    ----------
    scheduler : str
        ``tls://host:port``, or ``tcp://host:port`` with `insecure_plain_tcp`.
    course : path
        The course directory.
    db_url : str
        The course's gradebook (see :func:`check_workers`).
    tls : path
        The course's certificates directory (:mod:`~.security`).
    insecure_plain_tcp : bool
        Accept a plain ``tcp://`` scheduler: no encryption, no authentication.

    Returns
    -------
    (distributed.Client, int)
        The client (close it when done) and the number of workers.

    Raises
    ------
    ClusterError
        If the address is refused (plain TCP not asked for, the certificates missing), the
        scheduler cannot be reached or does not accept the course's certificate, or
        :func:`check_workers` refuses its workers.
    """
    from distributed import Client

    try:
        security = scheduler_security(scheduler, tls, insecure_plain_tcp=insecure_plain_tcp)
    except (ValueError, FileNotFoundError) as error:
        raise ClusterError(str(error)) from None
    try:
        client = Client(scheduler, security=security, timeout="30s", set_as_default=False)
    except (OSError, TimeoutError) as error:
        refused = _tls_failure(error)
        if refused is not None:
            raise ClusterError(
                f"the Dask scheduler at {scheduler} and this batch do not accept each other's "
                f"certificate ({refused}): start the scheduler and the workers with the "
                f"course's certificates in {tls}"
            ) from None
        raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
    try:
        return client, check_workers(client, course, db_url, tls)
    except BaseException:
        client.close()
        raise


def _tls_failure(error: BaseException) -> ssl.SSLError | None:
    """The TLS handshake's error behind `error` (Dask wraps it in a closed comm), if any."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, ssl.SSLError):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def grade_on_cluster(client, course: Path, pairs: list[tuple[str, str]]) -> Iterator[Outcome]:
    """Grade `pairs` through `client`; yield each outcome as it is done; close `client`.

    Raises
    ------
    ClusterError
        If the scheduler goes away, naming the pairs not graded.

    Closing the generator cancels the tasks not yet done.
    """
    from distributed import KilledWorker, as_completed

    address = client.scheduler.address
    with client:
        futures = {
            client.submit(worker.grade, str(course), *pair, key=_key(pair), pure=False): pair
            for pair in pairs
        }
        done: set[tuple[str, str]] = set()
        try:
            for future in as_completed(futures, loop=client.loop):
                pair = futures[future]
                try:
                    outcome = future.result()
                except (OSError, TimeoutError, CancelledError):
                    # CancelledError: the client cancels every future when it loses the
                    # scheduler, and nothing else cancels them while the batch runs.
                    raise
                except KilledWorker as error:
                    reason = f"every Dask worker that graded it died ({error})"
                    outcome = Outcome(*pair, Status.LOST, reason=reason)
                except Exception as error:  # worker.grade raises for no submission
                    reason = f"its task failed on a Dask worker: {type(error).__name__}: {error}"
                    outcome = Outcome(*pair, Status.LOST, reason=reason)
                done.add(pair)
                yield outcome
        except (OSError, TimeoutError, CancelledError) as error:
            left = [f"{a} {s}" for a, s in pairs if (a, s) not in done]
            why = getattr(error, "reason", None) or error
            raise ClusterError(
                f"lost the Dask scheduler at {address} ({why}); not graded: " + ", ".join(left)
            ) from None
        finally:
            with contextlib.suppress(OSError, TimeoutError):  # the scheduler may be gone
                client.cancel([f for f, pair in futures.items() if pair not in done])


def _key(pair: tuple[str, str]) -> str:
    # Readable in Dask's dashboard, unique per submission and per batch.
    return f"grade-{pair[0]}-{pair[1]}-{os.urandom(4).hex()}"
