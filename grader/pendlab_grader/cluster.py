"""Grade a class on a Dask cluster: one task per submission, graded where a worker runs.

``python -m pendlab_grader.batch --scheduler tcp://host:8786`` hands each (assignment, student)
pair to the Dask scheduler at that address as one task. A worker runs it with the same sandboxed
pipeline and course configuration as the local batch (:mod:`pendlab_grader.batch`): the first
task a worker process gets starts nbgrader's API for the course there, and every later one
reuses it. The task returns the submission's outcome (whether it was graded, the time, the
message and the score line), and the batch prints its progress and summary as it does locally.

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
task whose workers keep dying is reported as that submission's failure. If the scheduler goes
away, the batch stops and says which submissions were not graded.

A worker grades one submission at a time (the sandbox's spare child and nbgrader's API are the
process's own); start workers with one thread each and as many processes as cores, e.g.
``dask worker tcp://host:8786 --nworkers 8 --nthreads 1``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import socket
import threading
from collections.abc import Iterator
from concurrent.futures import CancelledError
from pathlib import Path

__all__ = ["ClusterError", "check_workers", "connect", "fingerprint", "grade_on_cluster"]


class ClusterError(RuntimeError):
    """The cluster cannot grade this course: unreachable, no workers, or workers that differ."""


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


def check_workers(client, course: str | os.PathLike, db_url: str = "") -> int:
    """Refuse a cluster whose workers cannot grade `course` as this process would.

    `db_url` is the course's gradebook: a SQLite one refuses workers on other machines.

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
    if not reports:
        raise ClusterError(
            f"the scheduler at {client.scheduler.address} has no workers: start some with "
            f"`dask worker {client.scheduler.address} --nthreads 1`"
        )
    ours = fingerprint()
    problems = []
    for worker, report in sorted(reports.items()):
        if not report["sees_course"]:
            problems.append(
                f"{worker} does not see the course at {course} (share it at the same path)"
            )
        if db_url.startswith("sqlite") and report["host"] != socket.gethostname():
            problems.append(
                f"{worker} runs on {report['host']}, and the gradebook is SQLite ({db_url}), "
                "which workers on other machines cannot share: set c.CourseDirectory.db_url "
                "in nbgrader_config.py to a PostgreSQL database"
            )
        theirs = {key: report[key] for key in ours}
        if theirs != ours:
            problems.append(
                f"{worker} has pendlab {theirs['version']} (source {theirs['digest']}), "
                f"this batch {ours['version']} (source {ours['digest']})"
            )
    if problems:
        raise ClusterError(
            "the cluster's workers cannot grade this course as this batch would:\n  "
            + "\n  ".join(problems)
            + "\ninstall the same pendlab on every worker (pip install <the course's wheel>)"
        )
    return len(reports)


#: A worker process's nbgrader API is made for one course and used by one task at a time.
_WORKER_LOCK = threading.Lock()
_WORKER_COURSE: str | None = None


def _grade_on_worker(course: str, assignment: str, student: str):
    """The task: grade one submission on this worker (see :func:`batch._grade_one`)."""
    global _WORKER_COURSE
    from . import batch

    with _WORKER_LOCK:
        if course != _WORKER_COURSE:
            batch._start_worker(course)
            _WORKER_COURSE = course
        return batch._grade_one(assignment, student)


def connect(scheduler: str, course: str | os.PathLike, db_url: str = ""):
    """A Dask client of the scheduler at `scheduler` whose workers can grade `course`.

    `db_url` is the course's gradebook (see :func:`check_workers`).

    Returns
    -------
    (distributed.Client, int)
        The client (close it when done) and the number of workers.

    Raises
    ------
    ClusterError
        If the scheduler cannot be reached, or :func:`check_workers` refuses its workers.
    """
    from distributed import Client

    try:
        client = Client(scheduler, timeout="30s", set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
    try:
        return client, check_workers(client, course, db_url)
    except BaseException:
        client.close()
        raise


def grade_on_cluster(
    client, course: Path, pairs: list[tuple[str, str]]
) -> Iterator[tuple[tuple[str, str], object]]:
    """Grade `pairs` through `client`; yield (pair, outcome) as each is done; close `client`.

    An outcome is what :func:`batch._grade_one` returns, or the exception its task raised. If
    the scheduler goes away, a :class:`ClusterError` names the pairs not graded.
    Closing the generator cancels the tasks not yet done.
    """
    from distributed import as_completed

    address = client.scheduler.address
    with client:
        futures = {
            client.submit(_grade_on_worker, str(course), *pair, key=_key(pair), pure=False): pair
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
                except Exception as error:  # the task failed: this submission alone is lost
                    outcome = error
                done.add(pair)
                yield pair, outcome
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
