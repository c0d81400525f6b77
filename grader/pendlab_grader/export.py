"""The course's grade export: nbgrader's CSV, with a missing submission marked as missing.

nbgrader's own ``CsvExportPlugin`` gives a student who handed nothing in a score of 0.0, which an
instructor cannot tell from a real zero. :class:`CourseCsvExport` writes the same columns
(assignment, duedate, timestamp, student_id, last_name, first_name, email, raw_score,
late_submission_penalty, score, max_score) and one more, ``status``: ``graded``, ``manual
grading pending`` (a cell graded by hand has no score yet) or ``missing`` (no submission: the
timestamp and score columns are empty).
:func:`pendlab_grader.autograde.configure` makes it ``nbgrader export``'s default; it is
nbgrader's plugin interface, so ``nbgrader export --exporter <class>`` still chooses another.
Without ``--assignment`` it exports the assignments that have a submission
(:func:`graded_assignments`), not every assignment of the gradebook.

:func:`grade_rows` is the one place that decides a row's score and status; the exports for a
learning platform (:mod:`pendlab_grader.lms_export`) are made from the same rows. A cell is
still to be graded by hand when nbgrader wants a manual grade for it and none has been given
(:func:`to_grade_by_hand`). nbgrader's review mark alone does not make it so: every
re-autograde marks a cell that has a manual grade as needing a manual grade again
(``SaveAutoGrades``), and the manual score stays the cell's score all the same, so the row
keeps it.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Iterator
from typing import Any

from nbgrader.api import Gradebook, MissingEntry
from nbgrader.plugins import ExportPlugin

__all__ = [
    "COLUMNS",
    "GRADED",
    "MISSING",
    "PENDING",
    "CourseCsvExport",
    "grade_rows",
    "graded_assignments",
    "to_grade_by_hand",
]

#: The columns of the export, nbgrader's and ``status``.
COLUMNS = (
    "assignment",
    "duedate",
    "timestamp",
    "student_id",
    "last_name",
    "first_name",
    "email",
    "raw_score",
    "late_submission_penalty",
    "score",
    "max_score",
    "status",
)

#: The ``status`` of a submission whose every graded cell has its score.
GRADED = "graded"
#: The ``status`` of a submission with a cell still to be graded by hand.
PENDING = "manual grading pending"
#: The ``status`` of an assignment the student handed nothing in for.
MISSING = "missing"


def to_grade_by_hand(grade: Any) -> bool:
    """Whether a cell's grade (``nbgrader.api.Grade``) is still to be given by hand.

    nbgrader wants a manual grade (``needs_manual_grade``) and the cell has none: a written
    answer nobody has graded yet. A cell with a manual score keeps it as its score, whatever
    its review mark says; the feedback pages (:mod:`pendlab_grader.feedback_pages`) use the
    same rule.
    """
    return bool(grade.needs_manual_grade) and grade.manual_score is None


def graded_assignments(gradebook: Gradebook) -> list[str]:
    """The gradebook's assignments that have at least one submission, in the gradebook's order.

    These are the assignments an export writes when none is named: those of a term so far,
    not every assignment the course has released to the gradebook.
    """
    return [assignment.name for assignment in gradebook.assignments if assignment.submissions]


def grade_rows(
    gradebook: Gradebook, assignments: Iterable[Any] = (), students: Iterable[Any] = ()
) -> Iterator[dict[str, Any]]:
    """Every (assignment, student) pair of the gradebook, with its score and status.

    Parameters
    ----------
    gradebook : nbgrader.api.Gradebook
        The course's gradebook.
    assignments, students : iterable, optional
        Only these assignment names and student ids (compared as strings); empty means all, as
        nbgrader's ``--assignment`` and ``--student`` options do.

    Yields
    ------
    dict
        One row per pair, assignment by assignment in the gradebook's order (by due date, then
        name) and, within one, student by student (by last name, then first name). Its keys are
        :data:`COLUMNS`: ``score`` is the score after the late penalty, never below 0, with
        every manual score in it; ``status`` is :data:`PENDING` when a cell is
        :func:`to_grade_by_hand`, :data:`MISSING` without a submission, :data:`GRADED`
        otherwise. A missing submission has no ``timestamp``, ``raw_score``,
        ``late_submission_penalty`` or ``score`` key.
    """
    wanted_assignments = {str(a) for a in assignments}
    wanted_students = {str(s) for s in students}
    for assignment in gradebook.assignments:
        if wanted_assignments and assignment.name not in wanted_assignments:
            continue
        for student in gradebook.students:
            if wanted_students and student.id not in wanted_students:
                continue
            row = {
                "assignment": assignment.name,
                "duedate": assignment.duedate,
                "student_id": student.id,
                "last_name": student.last_name,
                "first_name": student.first_name,
                "email": student.email,
                "max_score": assignment.max_score,
            }
            try:
                submission = gradebook.find_submission(assignment.name, student.id)
            except MissingEntry:
                row["status"] = MISSING
            else:
                penalty = submission.late_submission_penalty or 0.0
                pending = any(
                    to_grade_by_hand(grade)
                    for notebook in submission.notebooks
                    for grade in notebook.grades
                )
                row.update(
                    timestamp=submission.timestamp,
                    raw_score=submission.score,
                    late_submission_penalty=penalty,
                    score=max(0.0, submission.score - penalty),
                    status=PENDING if pending else GRADED,
                )
            yield row


def _text(value) -> str:
    return "" if value is None else str(value)


class CourseCsvExport(ExportPlugin):
    """Every student's score of each assignment handed in so far, a missing one left empty."""

    def export(self, gradebook: Gradebook) -> None:
        destination = self.to or "grades.csv"
        assignments = self.assignment or graded_assignments(gradebook)
        self.log.info("Exporting grades to %s", destination)
        with open(destination, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(COLUMNS)
            if not assignments:
                return
            for row in grade_rows(gradebook, assignments, self.student):
                writer.writerow([_text(row.get(column)) for column in COLUMNS])
