"""The batch's side of the gradebook: ready before the first worker writes, complete at the end.

The workers record each graded submission themselves (nbgrader's autograde does); the batch
adds what they cannot: the tables and every student's row first, and at the end a row with
zero points for each submission nbgrader could not grade, so that the export lists it. Every
outcome's score is then read back from the gradebook, where the scores are.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from .course import course_directory, inside
from .outcome import Outcome, Status

__all__ = ["open_gradebook", "record"]


def open_gradebook(db_url: str, students: set[str]) -> None:
    """Make the gradebook's tables and every student's row before any worker writes to it.

    With PostgreSQL the workers record at the same time: two first submissions of one student
    would otherwise both insert that student, and two first connections both create the tables.
    """
    from nbgrader.api import Gradebook

    with Gradebook(db_url) as gb:
        for student in sorted(students):
            gb.update_or_create_student(student)


def record(course: Path, config, outcomes: list[Outcome]) -> list[Outcome]:
    """`outcomes` with the gradebook's scores, once every one has a row in it.

    A submission that was not graded gets a row with zero points for each cell not scored yet
    (a score given by hand stays). A submission of an assignment the gradebook does not know
    fails, with that reason.
    """
    from nbgrader.api import Gradebook, MissingEntry

    coursedir = course_directory(course, config)
    completed = []
    with inside(course), Gradebook(coursedir.db_url, coursedir.course_id) as gb:
        for outcome in outcomes:
            try:
                gb.find_assignment(outcome.assignment)
            except MissingEntry:
                reason = outcome.reason or "unknown assignment: not in the gradebook"
                completed.append(replace(outcome, status=Status.FAILED, reason=reason))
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
            completed.append(
                replace(
                    outcome,
                    score=float(submission.score),
                    max_score=float(submission.max_score),
                    needs_manual_grade=bool(submission.needs_manual_grade),
                )
            )
    return completed
