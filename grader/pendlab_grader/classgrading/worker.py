"""A grading process: one submission at a time through nbgrader's autograde, as an Outcome.

Both engines grade here — a process of the local pool
(:mod:`~pendlab_grader.classgrading.local`) and a Dask worker
(:mod:`~pendlab_grader.classgrading.cluster`) alike — with the course's own configuration,
so a submission is graded by the sandboxed pipeline of :mod:`pendlab_grader.autograde` exactly
as ``nbgrader autograde`` grades it. :func:`start` makes this process the grader of a course;
:func:`grade` grades one submission and returns its
:class:`~pendlab_grader.classgrading.outcome.Outcome`. It does not raise for anything a
submission does: a submission that cannot be graded is a failed outcome with the reason.

nbgrader turns a step's exception into lines of its log and a generic ``NbGraderException``;
the autograde here keeps the exception itself, so the outcome's status and reason come from
its type (the sandbox unavailable, a file that is not a notebook, a gradebook locked by another
writer), and the score from the gradebook. The sandbox's time is measured around the sandboxed
preprocessor itself.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import threading
import time
from dataclasses import dataclass

from nbformat import ValidationError
from nbformat.reader import NotJSONError
from nbgrader.api import Gradebook
from nbgrader.converters import Autograde
from nbgrader.converters.base import NbGraderException
from nbgrader.coursedir import CourseDirectory
from sqlalchemy.exc import OperationalError, SQLAlchemyError

from ..preprocessors import SPARES
from ..sandbox import SandboxUnavailable
from .course import autograde_pipeline, is_sandboxed, load_config
from .outcome import Outcome, Status

__all__ = ["grade", "start"]

#: A submission whose gradebook writes meet a SQLite file locked by another worker is graded
#: again, this many times in all, after a pause.
_ATTEMPTS = 3
_PAUSE = 0.5


@dataclass
class _Course:
    path: str
    config: object


#: This process grades one course, one submission at a time: the sandbox's spare child and the
#: template it is forked from are the process's own (a Dask worker may run tasks in threads).
_LOCK = threading.Lock()
_COURSE: _Course | None = None


class _Clock:
    """The seconds the submission being graded has spent in the sandbox so far."""

    seconds = 0.0


def start(course: str) -> None:
    """Make this process the grader of `course` (the local pool's initializer).

    The first submission's child interpreter starts while nbgrader sets itself up.
    """
    with _LOCK:
        _start(course)


def grade(course: str, assignment: str, student: str) -> Outcome:
    """Grade `student`'s submission of `assignment` in `course`, with ``--force``.

    A process that has not graded `course` yet is made its grader first (:func:`start`).

    Returns
    -------
    Outcome
        Graded (with the gradebook's score), failed (with the reason), or without sandbox.
    """
    with _LOCK:
        if _COURSE is None or _COURSE.path != course:
            _start(course)
        return _grade(_COURSE, assignment, student)


def _start(course: str) -> None:
    global _COURSE
    # nbgrader and the sandbox's hidden paths resolve a relative root from the working
    # directory, as `nbgrader autograde` run in the course does.
    os.chdir(course)
    # nbgrader logs every step to traitlets' logger: nobody reads it in a grading process, and
    # the outcome carries what a failed submission's log would have said.
    logging.getLogger("traitlets").addHandler(logging.NullHandler())
    logging.getLogger("traitlets").propagate = False
    config = load_config(course)
    config.Autograde.autograde_preprocessors = [
        _timed(pp) if is_sandboxed(pp) else pp for pp in autograde_pipeline(config)
    ]
    SPARES.prelaunch()
    _COURSE = _Course(course, config)


def _grade(course: _Course, assignment: str, student: str) -> Outcome:
    started = time.monotonic()
    _Clock.seconds = 0.0
    for attempt in range(_ATTEMPTS):
        failure = _autograde(course.config, assignment, student)
        if not _gradebook_busy(failure) or attempt == _ATTEMPTS - 1:
            break
        time.sleep(_PAUSE)
    # A run that stopped before its sandbox took a child leaves the template for the next.
    SPARES.done()
    if failure is None:
        status, reason = Status.GRADED, ""
        score = _score(course.config, assignment, student)
    else:
        status = Status.NO_SANDBOX if isinstance(failure, SandboxUnavailable) else Status.FAILED
        reason, score = _reason(failure, assignment), {}
    return Outcome(
        assignment,
        student,
        status,
        reason=reason,
        sandbox_seconds=_Clock.seconds,
        seconds=time.monotonic() - started,
        **score,
    )


def _autograde(config, assignment: str, student: str) -> Exception | None:
    """``nbgrader autograde --force`` of one submission: None, or what stopped it."""
    coursedir = CourseDirectory(config=config)
    coursedir.assignment_id = assignment
    coursedir.student_id = student
    app = _KeepingAutograde(coursedir=coursedir, config=config)
    app.force = True
    app.create_student = True
    try:
        app.start()
    except Exception as error:
        return app.failure or error
    return None


class _KeepingAutograde(Autograde):
    """nbgrader's ``Autograde``, keeping the first exception of a step rather than its log."""

    failure: Exception | None = None

    def _keep(self, step, *args):
        try:
            return step(*args)
        except Exception as error:
            # nbgrader catches it, logs its traceback and raises NbGraderException at the end.
            if self.failure is None:
                self.failure = error
            raise

    def init_destination(self, *args):
        return self._keep(super().init_destination, *args)

    def init_assignment(self, *args):
        return self._keep(super().init_assignment, *args)

    def convert_single_notebook(self, *args):
        return self._keep(super().convert_single_notebook, *args)

    def set_permissions(self, *args):
        return self._keep(super().set_permissions, *args)


def _timed(preprocessor: type) -> type:
    """`preprocessor`, adding the time each notebook spends in it to :class:`_Clock`.

    A subclass, so the course's configuration of `preprocessor` applies to it unchanged.
    """

    def preprocess(self, nb, resources):
        started = time.monotonic()
        try:
            return super(timed, self).preprocess(nb, resources)
        finally:
            _Clock.seconds += time.monotonic() - started

    timed = type(f"Timed{preprocessor.__name__}", (preprocessor,), {"preprocess": preprocess})
    return timed


def _score(config, assignment: str, student: str) -> dict[str, float | bool]:
    """The submission's points, the assignment's, and whether some are to be graded by hand.

    As fields of :class:`~.outcome.Outcome`; none if the gradebook is busy with another worker
    now (the batch reads every score again once all are graded).
    """
    coursedir = CourseDirectory(config=config)
    try:
        with Gradebook(coursedir.db_url, coursedir.course_id) as gb:
            submission = gb.find_submission(assignment, student)
            return {
                "score": float(submission.score),
                "max_score": float(submission.max_score),
                "needs_manual_grade": bool(submission.needs_manual_grade),
            }
    except OperationalError:
        return {}


def _gradebook_busy(error: Exception | None) -> bool:
    """Whether `error` is a SQLite gradebook locked by another writer (worth another try)."""
    if not isinstance(error, OperationalError):
        return False
    cause = error.orig
    code = getattr(cause, "sqlite_errorcode", 0) & 0xFF  # the primary code of an extended one
    return isinstance(cause, sqlite3.OperationalError) and code in (
        sqlite3.SQLITE_BUSY,
        sqlite3.SQLITE_LOCKED,
    )


def _reason(error: Exception, assignment: str) -> str:
    """Why `error` stopped a submission's grading, for the instructor."""
    if isinstance(error, SandboxUnavailable):
        return f"SandboxUnavailable: {error}"
    if isinstance(error, NotJSONError):
        return f"{assignment}.ipynb is not a notebook: it is not JSON (cut short, or another file)"
    if isinstance(error, ValidationError):
        return f"{assignment}.ipynb is not a valid notebook: {error.message}"
    if _gradebook_busy(error):
        return f"the gradebook stayed locked by other writers after {_ATTEMPTS} attempts"
    if isinstance(error, SQLAlchemyError):
        return f"the gradebook could not be written: {getattr(error, 'orig', None) or error}"
    if isinstance(error, NbGraderException):  # nbgrader's own message, written for instructors
        return str(error).strip()
    return f"{type(error).__name__}: {error}"
