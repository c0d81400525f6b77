"""The local engine: a pool of grading processes on this machine, one submission each at a time.

Each process of the pool is started for the course (:func:`~.worker.start`) and grades what it
is handed with :func:`~.worker.grade`; the outcomes come back as each submission is done.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from . import worker
from .outcome import Outcome, Status

__all__ = ["grade_locally"]


def grade_locally(course: Path, pairs: list[tuple[str, str]], jobs: int) -> Iterator[Outcome]:
    """Grade `pairs` in a pool of `jobs` processes here; yield each outcome as it is done.

    A pool process that dies (killed, out of memory) costs the submissions it and its pool had
    not finished, each reported lost. Closing the generator cancels the submissions not yet
    started.
    """
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive number of processes, not {jobs!r}")
    # Spawned, not forked: a grading process must not inherit the batch's threads and state.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=worker.start, initargs=(str(course),)
    ) as pool:
        pending = {pool.submit(worker.grade, str(course), *pair): pair for pair in pairs}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    pair = pending.pop(future)
                    try:
                        outcome = future.result()
                    except Exception as error:
                        # worker.grade raises for no submission: its process died, or the pool.
                        reason = f"grading process failed: {error}"
                        outcome = Outcome(*pair, Status.LOST, reason=reason)
                    yield outcome
        finally:
            for future in pending:
                future.cancel()
