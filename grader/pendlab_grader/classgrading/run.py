"""One batch: a class's submissions handed to an engine, reported as they are done, recorded.

:func:`grade_class` finds the submissions in ``submitted/``, copies a lone notebook saved under
another name to the name the assignment expects, prepares the gradebook, hands the
submissions to the local pool (:mod:`~.local`) or a Dask cluster (:mod:`~.cluster`), prints a
line as each is done, and at the end gives every submission nbgrader could not grade a row of
zero points and reads every score from the gradebook (:mod:`~.gradebook`).

No submission stops the batch. Two things do, and say so: a sandbox that cannot be set up
(nothing runs unconfined), and a cluster that is refused, cannot be reached or goes away
(with the submissions not graded).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from .cluster import ClusterError, connect, grade_on_cluster
from .course import course_directory, load_config, recover_renamed, require_sandboxed, submissions
from .gradebook import open_gradebook, record
from .local import grade_locally
from .outcome import BatchResult, Outcome, Status
from .report import progress_line, summary
from .security import DEFAULT_DIRECTORY

__all__ = ["grade_class"]


def grade_class(
    course: str | os.PathLike = ".",
    assignments: list[str] | None = None,
    *,
    students: list[str] | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    tls: str | os.PathLike | None = None,
    insecure_plain_tcp: bool = False,
    progress=sys.stderr,
) -> BatchResult:
    """Autograde every submission of ``assignments`` (default: all) in parallel.

    Parameters
    ----------
    course : path
        The course directory, holding ``nbgrader_config.py``.
    assignments, students : list of str, optional
        Restrict the batch to these; default everything under ``submitted/``.
    jobs : int, optional
        Worker processes; default the number of cores. Not used with `scheduler`.
    scheduler : str, optional
        The address of a Dask scheduler (``tls://host:8786``): grade there, one task per
        submission (:mod:`~pendlab_grader.classgrading.cluster`). By default, a pool of
        processes here.
    tls : path, optional
        The course's cluster certificates (default ``.pendlab-cluster-tls`` in `course`).
    insecure_plain_tcp : bool
        Accept a ``tcp://`` scheduler: unencrypted, and nobody is authenticated.
    progress : file or None
        Where the progress lines and the summary go.

    Returns
    -------
    BatchResult

    Raises
    ------
    RuntimeError
        If the course's configuration does not install the sandboxed pipeline.
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs must be a positive number of processes, not {jobs!r}")
    course = Path(course).resolve()
    config = load_config(course)
    require_sandboxed(course, config)
    coursedir = course_directory(course, config)
    jobs = jobs or os.cpu_count() or 1
    pairs = submissions(course, coursedir, assignments, students)
    notes = {pair: recover_renamed(course, coursedir, *pair) for pair in pairs}
    result = BatchResult(jobs=jobs)
    certificates = Path(tls) if tls is not None else course / DEFAULT_DIRECTORY
    started = time.monotonic()

    def say(text: str) -> None:
        if progress is not None:
            print(text, file=progress, flush=True)

    outcomes: dict[tuple[str, str], Outcome] = {}
    try:
        finished = _engine(
            course,
            coursedir.db_url,
            pairs,
            result,
            say,
            jobs=jobs,
            scheduler=scheduler,
            tls=certificates,
            insecure_plain_tcp=insecure_plain_tcp,
        )
        with contextlib.closing(finished):  # closed early, it cancels what was not started
            for outcome in finished:
                if not outcome.reason and notes[outcome.pair]:
                    outcome = replace(outcome, reason=notes[outcome.pair])
                outcomes[outcome.pair] = outcome
                say(progress_line(outcome, len(outcomes), len(pairs)))
                if outcome.status is Status.NO_SANDBOX:
                    result.fatal = outcome.reason
                    say(
                        "STOPPED: the sandbox is unavailable, nothing was graded unconfined\n"
                        + outcome.reason
                    )
                    break
    except ClusterError as error:  # refused, unreachable, or its scheduler went away
        result.fatal = str(error)
        say(f"STOPPED: {error}")
    if result.fatal:
        result.graded = list(outcomes.values())
        result.seconds = time.monotonic() - started
        return result
    result.graded = record(course, config, [outcomes[pair] for pair in pairs]) if pairs else []
    result.seconds = time.monotonic() - started
    say(summary(result))
    return result


def _engine(
    course: Path,
    db_url: str,
    pairs: list[tuple[str, str]],
    result: BatchResult,
    say,
    *,
    jobs: int,
    scheduler: str | None,
    tls: Path,
    insecure_plain_tcp: bool,
) -> Iterator[Outcome]:
    """The outcomes of `pairs` as they are graded, here or on the cluster; the gradebook ready.

    Raises
    ------
    ClusterError
        If the cluster is refused or cannot be reached (and while the outcomes are read, if it
        goes away).
    """
    students = {student for _, student in pairs}
    if scheduler is None:
        open_gradebook(db_url, students)
        say(f"grading {len(pairs)} submissions with {jobs} worker{'s' if jobs > 1 else ''}")
        return grade_locally(course, pairs, jobs)
    client, result.jobs = connect(
        scheduler, course, db_url, tls=tls, insecure_plain_tcp=insecure_plain_tcp
    )
    open_gradebook(db_url, students)
    plain = not scheduler.startswith("tls://")  # accepted by connect only if asked for
    how = ", over plain TCP: unencrypted, unauthenticated" if plain else ""
    say(
        f"grading {len(pairs)} submissions on the Dask cluster at {scheduler} "
        f"({result.jobs} workers{how})"
    )
    return grade_on_cluster(client, course, pairs)
