"""The course's grade export: nbgrader's CSV, with a missing submission marked as missing.

nbgrader's own ``CsvExportPlugin`` gives a student who handed nothing in a score of 0.0, which an
instructor cannot tell from a real zero. :class:`CourseCsvExport` writes the same columns
(assignment, duedate, timestamp, student_id, last_name, first_name, email, raw_score,
late_submission_penalty, score, max_score) and one more, ``status``: ``graded``, ``manual
grading pending`` (a cell graded by hand has no score yet) or ``missing`` (no submission: the
timestamp and score columns are empty).
:func:`pendlab.grading.autograde.configure` makes it ``nbgrader export``'s default; it is
nbgrader's plugin interface, so ``nbgrader export --exporter <class>`` still chooses another.
"""

from __future__ import annotations

import csv

from nbgrader.api import Gradebook, MissingEntry
from nbgrader.plugins import ExportPlugin

__all__ = ["COLUMNS", "CourseCsvExport"]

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


def _text(value) -> str:
    return "" if value is None else str(value)


class CourseCsvExport(ExportPlugin):
    """Every student's score of every assignment, a missing submission left empty."""

    def export(self, gradebook: Gradebook) -> None:
        destination = self.to or "grades.csv"
        students = {str(s) for s in self.student}
        assignments = {str(a) for a in self.assignment}
        self.log.info("Exporting grades to %s", destination)
        with open(destination, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(COLUMNS)
            for assignment in gradebook.assignments:
                if assignments and assignment.name not in assignments:
                    continue
                for student in gradebook.students:
                    if students and student.id not in students:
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
                        row["status"] = "missing"
                    else:
                        penalty = submission.late_submission_penalty or 0.0
                        row.update(
                            timestamp=submission.timestamp,
                            raw_score=submission.score,
                            late_submission_penalty=penalty,
                            score=max(0.0, submission.score - penalty),
                            status=(
                                "manual grading pending"
                                if submission.needs_manual_grade
                                else "graded"
                            ),
                        )
                    writer.writerow([_text(row.get(column)) for column in COLUMNS])
