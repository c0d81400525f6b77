"""Autograde a whole class, in parallel, so that no submission can stop the batch.

Run from the course directory (where ``nbgrader_config.py`` is)::

    python -m pendlab_grader.batch                       # every assignment, every student
    python -m pendlab_grader.batch 02-state-feedback --jobs 2

Each (assignment, student) pair is one ``nbgrader autograde`` run, through nbgrader's own API
and with the course's configuration — the sandboxed pipeline of
:mod:`pendlab_grader.autograde` — in a pool of worker processes, one per core by default. A
line of progress is printed as each submission is done, and a summary at the end: how many were
graded, which failed and why, and how long it took.

Before grading, a submission whose notebook is missing but which holds exactly one other
notebook (saved under another name) gets a copy under the expected name. After grading, every
submission has a row in the gradebook: one that nbgrader could not grade at all (a file that is
not a notebook, no notebook) is recorded with zero points, so the export lists it.

If the sandbox cannot be set up, the batch stops: nothing runs unconfined.

With ``--scheduler ADDRESS`` the submissions are graded on a Dask cluster instead, one task
each (:mod:`pendlab_grader.cluster`); the progress lines and the summary are the same.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import re
import shutil
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from .cluster import ClusterError

__all__ = ["BatchResult", "Graded", "grade_class", "main"]

_LOCKED = "database is locked"
_RETRIES = 3


@dataclass
class Graded:
    """The outcome of one submission."""

    assignment: str
    student: str
    ok: bool
    seconds: float
    score: float = 0.0
    max_score: float = 0.0
    message: str = ""
    #: Of `seconds`, the time in the sandbox: the answer cells and the checks (the rest is
    #: nbgrader's conversion and bookkeeping, and the wait for a child).
    sandbox_seconds: float = 0.0


@dataclass
class BatchResult:
    """Every submission's outcome and the batch's wall-clock time."""

    graded: list[Graded] = field(default_factory=list)
    seconds: float = 0.0
    jobs: int = 1
    fatal: str = ""

    @property
    def failed(self) -> list[Graded]:
        return [g for g in self.graded if not g.ok]

    def scores(self) -> dict[tuple[str, str], float]:
        """(assignment, student) → score."""
        return {(g.assignment, g.student): g.score for g in self.graded}


def _config(course: Path):
    from traitlets.config.loader import PyFileConfigLoader

    return PyFileConfigLoader("nbgrader_config.py", path=str(course)).load_config()


_API = None


def _start_worker(course: str) -> None:
    global _API
    from nbgrader.apps import NbGraderAPI
    from nbgrader.coursedir import CourseDirectory

    os.chdir(course)
    logging.getLogger("traitlets").addHandler(logging.NullHandler())
    logging.getLogger("traitlets").propagate = False
    config = _config(Path(course))
    from .autograde import SPARES

    SPARES.prelaunch()  # the first submission's interpreter starts while nbgrader sets up
    _API = NbGraderAPI(coursedir=CourseDirectory(config=config), config=config)


def _score(assignment: str, student: str) -> str:
    """The submission's score as the progress line shows it, or "" if it cannot be read now."""
    try:
        with _API.gradebook as gb:
            submission = gb.find_submission(assignment, student)
            text = f"{submission.score:g}/{submission.max_score:g} points"
            if submission.needs_manual_grade:
                text += ", some to be graded by hand"
            return text
    except Exception:  # a gradebook busy with another worker: the summary has the scores
        return ""


#: The pipeline's own account of each notebook (:class:`~pendlab_grader.autograde.SandboxedGrade`).
_IN_THE_SANDBOX = re.compile(r"Graded \S+ in the sandbox in ([0-9.]+) s")


def _grade_one(assignment: str, student: str) -> tuple[bool, float, str, str, float]:
    started = time.monotonic()
    result: dict = {}
    for _ in range(_RETRIES):
        result = _API.autograde(assignment, student, force=True, create=True)
        text = (result.get("error") or "") + (result.get("log") or "")
        if result.get("success") or _LOCKED not in text:
            break
        time.sleep(0.5)
    from .autograde import SPARES

    # A run that stopped before its sandbox took a child leaves the template for the next.
    SPARES.done()
    text = (result.get("error") or "") + "\n" + (result.get("log") or "")
    ok = bool(result.get("success"))
    score = _score(assignment, student) if ok else ""
    inside = sum(float(x) for x in _IN_THE_SANDBOX.findall(result.get("log") or ""))
    return ok, time.monotonic() - started, _reason(text), score, inside


def _reason(text: str) -> str:
    """The most telling line of nbgrader's log of a failed run."""
    for marker in ("SandboxUnavailable", "NotJSONError", "No notebooks", "Error:"):
        for line in reversed(text.splitlines()):
            if marker in line:
                return line.strip()[:300]
    lines = [line.strip() for line in text.splitlines() if "[ERROR]" in line]
    return lines[-1][:300] if lines else ""


def _submissions(course: Path, coursedir, assignments: list[str] | None, students):
    """(assignment, student) pairs found in the submitted directory."""
    submitted = course / coursedir.submitted_directory
    pairs = []
    if not submitted.is_dir():
        return pairs
    for student_dir in sorted(p for p in submitted.iterdir() if p.is_dir()):
        if students and student_dir.name not in students:
            continue
        for assignment_dir in sorted(p for p in student_dir.iterdir() if p.is_dir()):
            if assignments and assignment_dir.name not in assignments:
                continue
            pairs.append((assignment_dir.name, student_dir.name))
    return pairs


def _recover_renamed(course: Path, coursedir, assignment: str, student: str) -> str:
    """Copy a lone notebook saved under another name to the name the assignment expects."""
    source = course / coursedir.source_directory / assignment
    folder = course / coursedir.submitted_directory / student / assignment
    expected = {p.name for p in source.glob("*.ipynb")}
    present = {p.name for p in folder.glob("*.ipynb")}
    missing, extra = expected - present, present - expected
    if len(missing) == 1 and len(extra) == 1:
        (name,), (found,) = missing, extra
        shutil.copy2(folder / found, folder / name)
        return f"notebook {found!r} graded as {name!r}"
    return ""


def _record(course: Path, config, outcomes: list[Graded]) -> None:
    """Read every submission's score; give a row with zero points to those nbgrader failed."""
    from nbgrader.api import Gradebook, MissingEntry
    from nbgrader.coursedir import CourseDirectory

    cwd = os.getcwd()
    os.chdir(course)
    try:
        coursedir = CourseDirectory(config=config)
        with Gradebook(coursedir.db_url, coursedir.course_id) as gb:
            for outcome in outcomes:
                try:
                    gb.find_assignment(outcome.assignment)
                except MissingEntry:
                    outcome.ok = False
                    outcome.message = outcome.message or "unknown assignment"
                    continue
                gb.update_or_create_student(outcome.student)
                try:
                    submission = gb.find_submission(outcome.assignment, outcome.student)
                except MissingEntry:
                    submission = gb.add_submission(outcome.assignment, outcome.student)
                if not outcome.ok:
                    for notebook in submission.notebooks:
                        for grade in notebook.grades:
                            if grade.auto_score is None and grade.manual_score is None:
                                grade.auto_score = 0.0
                                grade.needs_manual_grade = False
                    gb.db.commit()
                outcome.score = float(submission.score)
                outcome.max_score = float(submission.max_score)
    finally:
        os.chdir(cwd)


def _open_gradebook(db_url: str, students: set[str]) -> None:
    """Make the gradebook's tables and every student's row before any worker writes to it.

    With PostgreSQL the workers record at the same time: two first submissions of one student
    would otherwise both insert that student, and two first connections both create the tables.
    """
    from nbgrader.api import Gradebook

    with Gradebook(db_url) as gb:
        for student in sorted(students):
            gb.update_or_create_student(student)


def grade_class(
    course: str | os.PathLike = ".",
    assignments: list[str] | None = None,
    *,
    students: list[str] | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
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
        The address of a Dask scheduler (``tcp://host:8786``): grade there, one task per
        submission (:mod:`pendlab_grader.cluster`). By default, a pool of processes here.
    progress : file or None
        Where the progress lines and the summary go.

    Returns
    -------
    BatchResult
    """
    from nbgrader.coursedir import CourseDirectory

    course = Path(course).resolve()
    # nbgrader runs `alembic` from PATH to open the gradebook: this environment's comes first.
    bin_dir = os.path.dirname(sys.executable)
    if bin_dir not in os.environ.get("PATH", "").split(os.pathsep):
        os.environ["PATH"] = bin_dir + os.pathsep + os.environ.get("PATH", "")
    config = _config(course)
    installed = config.get("Autograde", {}).get("autograde_preprocessors", [])
    if not any(getattr(pp, "__name__", pp) == "SandboxedGrade" for pp in installed):
        raise RuntimeError(
            f"{course / 'nbgrader_config.py'} does not install the sandboxed pipeline "
            "(pendlab_grader.autograde.configure(c)); refusing to grade with student code "
            "in nbgrader's kernel"
        )
    cwd = os.getcwd()
    os.chdir(course)
    try:
        coursedir = CourseDirectory(config=config)
        db_url = coursedir.db_url
    finally:
        os.chdir(cwd)
    jobs = jobs or os.cpu_count() or 1
    pairs = _submissions(course, coursedir, assignments, students)
    notes = {pair: _recover_renamed(course, coursedir, *pair) for pair in pairs}
    result = BatchResult(jobs=jobs)
    started = time.monotonic()

    def say(text: str) -> None:
        if progress is not None:
            print(text, file=progress, flush=True)

    outcomes: dict[tuple[str, str], Graded] = {}
    if scheduler is None:
        _open_gradebook(db_url, {student for _, student in pairs})
        say(f"grading {len(pairs)} submissions with {jobs} worker{'s' if jobs > 1 else ''}")
        finished = _grade_locally(course, pairs, jobs)
    else:
        from .cluster import connect, grade_on_cluster

        try:
            client, result.jobs = connect(scheduler, course, db_url)
        except ClusterError as error:
            return _stopped(result, error, started, say, outcomes)
        _open_gradebook(db_url, {student for _, student in pairs})
        say(
            f"grading {len(pairs)} submissions on the Dask cluster at {scheduler} "
            f"({result.jobs} workers)"
        )
        finished = grade_on_cluster(client, course, pairs)
    try:
        for pair, done in finished:
            if isinstance(done, BaseException):  # a worker died: this submission alone is lost
                ok, seconds, message, score = False, 0.0, f"grading process failed: {done}", ""
                inside = 0.0
            else:
                ok, seconds, message, score, inside = done
            outcome = Graded(
                *pair,
                ok=ok,
                seconds=seconds,
                message=message or notes[pair],
                sandbox_seconds=inside,
            )
            outcomes[pair] = outcome
            status = (f"ok, {score}" if score else "ok") if ok else f"FAILED {message}"
            say(
                f"[{len(outcomes):>3}/{len(pairs)}] {pair[0]} {pair[1]}: {status} ({seconds:.1f} s)"
            )
            if "SandboxUnavailable" in message:
                result.fatal = message
                break
    except ClusterError as error:  # the cluster's scheduler went away
        return _stopped(result, error, started, say, outcomes)
    finally:
        finished.close()
    if result.fatal:
        result.seconds = time.monotonic() - started
        say(f"STOPPED: the sandbox is unavailable, nothing was graded unconfined\n{result.fatal}")
        result.graded = list(outcomes.values())
        return result
    result.graded = [outcomes[pair] for pair in pairs]
    if result.graded:
        _record(course, config, result.graded)
    result.seconds = time.monotonic() - started
    say(summary(result))
    return result


def _stopped(result: BatchResult, error: Exception, started: float, say, outcomes) -> BatchResult:
    """The batch stopped by its cluster: what was graded, and why the rest was not."""
    result.fatal = str(error)
    result.seconds = time.monotonic() - started
    say(f"STOPPED: {error}")
    result.graded = list(outcomes.values())
    return result


def _grade_locally(course: Path, pairs: list[tuple[str, str]], jobs: int):
    """Grade `pairs` in a pool of `jobs` processes here; yield (pair, outcome) as each is done.

    Closing the generator cancels the submissions not yet started.
    """
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_start_worker, initargs=(str(course),)
    ) as pool:
        pending = {pool.submit(_grade_one, *pair): pair for pair in pairs}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    pair = pending.pop(future)
                    try:
                        outcome = future.result()
                    except Exception as error:
                        outcome = error
                    yield pair, outcome
        finally:
            for future in pending:
                future.cancel()


def summary(result: BatchResult) -> str:
    """The batch in a few lines: graded, failed, time, and the mean score of each assignment."""
    lines = [
        f"graded {len(result.graded) - len(result.failed)} of {len(result.graded)} submissions, "
        f"failed {len(result.failed)}, in {result.seconds:.1f} s with {result.jobs} "
        f"worker{'s' if result.jobs > 1 else ''}"
    ]
    by_assignment: dict[str, list[Graded]] = {}
    for graded in result.graded:
        by_assignment.setdefault(graded.assignment, []).append(graded)
    for assignment, rows in sorted(by_assignment.items()):
        mean = sum(r.score for r in rows) / len(rows)
        top = max(r.max_score for r in rows)
        lines.append(f"  {assignment}: {len(rows)} submissions, mean {mean:.2f} / {top:g}")
    for graded in result.failed:
        lines.append(f"  failed {graded.assignment} {graded.student}: {graded.message}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m pendlab_grader.batch [ASSIGNMENT ...] [--jobs N]``."""
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.batch", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("assignments", nargs="*", help="assignment ids (default: all)")
    parser.add_argument("--student", action="append", dest="students", help="only this student")
    parser.add_argument("--jobs", "-j", type=int, default=None, help="worker processes")
    parser.add_argument("--course", default=".", help="the course directory")
    parser.add_argument(
        "--scheduler", help="grade on the Dask cluster of this scheduler (tcp://host:8786)"
    )
    args = parser.parse_args(argv)
    result = grade_class(
        args.course,
        args.assignments or None,
        students=args.students,
        jobs=args.jobs,
        scheduler=args.scheduler,
    )
    return 2 if result.fatal else 0


if __name__ == "__main__":
    sys.exit(main())
