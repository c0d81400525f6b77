"""Grade exports that a learning platform imports as they are: Canvas's and Moodle's CSV.

``grades.csv`` (:class:`pendlab_grader.export.CourseCsvExport`) has a row per assignment and
student, which suits a spreadsheet. A learning platform's gradebook import wants a row per
student, a column per assignment and columns it can match its own users by, so without these
exporters someone would reshape the file by hand before every upload. Both are nbgrader export
plugins::

    nbgrader export --exporter pendlab_grader.lms_export.CanvasExport --to grades-canvas.csv
    nbgrader export --exporter pendlab_grader.lms_export.MoodleExport --to grades-moodle.csv

(``make export LMS=canvas`` and ``make export LMS=moodle``). Their rows come from
:func:`pendlab_grader.export.grade_rows`, the same as ``grades.csv``'s, so the score is always
nbgrader's score after the late penalty, never below 0, rounded to two decimals (what both
platforms show).

A cell is left empty when there is no grade to send: the student handed nothing in, or a cell of
the submission is still to be graded by hand. Both importers read an empty cell as "no grade",
never as 0 (over a grade already in the platform, it removes that grade). A partly graded
submission is left out rather than sent with the points it has so far, which would look final in
the platform's gradebook; the exporter names those students in a warning, and the next export
after the grading by hand fills their cells.

The files identify a student by nbgrader's student id, which must therefore be the student's
login in the platform (the platform's username). A column's title is the nbgrader assignment
name: give the platform's assignments (grade items) the same names, or choose the assignment of
each column when importing.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar

from nbgrader.api import Gradebook
from nbgrader.plugins import ExportPlugin

from .export import GRADED, PENDING, grade_rows

__all__ = ["CANVAS_COLUMNS", "MOODLE_COLUMNS", "CanvasExport", "MoodleExport"]

#: The columns before the assignments in Canvas's gradebook CSV, in Canvas's order.
CANVAS_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")

#: The columns before the assignments in the Moodle file: the user's username and email.
MOODLE_COLUMNS = ("Username", "Email address")


def _points(value: float) -> str:
    """A score as the platforms show it: two decimals at most, no trailing zeros (``7.5``)."""
    return f"{value:.2f}".rstrip("0").rstrip(".")


def _check_wanted(
    gradebook: Gradebook, assignments: Iterable[Any], students: Iterable[Any]
) -> None:
    """Refuse an ``--assignment`` or ``--student`` the gradebook does not have.

    A misspelt name would otherwise give a file without that column or row, which the platform
    imports without a word.
    """
    unknown = []
    missing = sorted({str(a) for a in assignments} - {a.name for a in gradebook.assignments})
    if missing:
        unknown.append(f"assignment {', '.join(missing)}")
    missing = sorted({str(s) for s in students} - {s.id for s in gradebook.students})
    if missing:
        unknown.append(f"student {', '.join(missing)}")
    if unknown:
        raise ValueError(f"not in the gradebook: {'; '.join(unknown)}")


class _GradeTable(ExportPlugin):
    """A row per student and a column per assignment, after the platform's identity columns."""

    #: The file written when ``--to`` is not given.
    default_to: ClassVar[str]
    #: The columns before the assignment columns.
    identity_columns: ClassVar[Sequence[str]]

    def identity(self, row: dict[str, Any]) -> list[str]:
        """The identity cells of the student of `row`, one per :attr:`identity_columns`."""
        raise NotImplementedError

    def leading_rows(self, max_scores: dict[str, float]) -> list[list[str]]:
        """Rows between the header and the students' (none unless the format has some)."""
        return []

    def export(self, gradebook: Gradebook) -> None:
        """Write the file: the header, :meth:`leading_rows`, then one row per student.

        Parameters
        ----------
        gradebook : nbgrader.api.Gradebook
            The course's gradebook, as ``nbgrader export`` opens it.

        Raises
        ------
        ValueError
            If an assignment or student asked for with ``--assignment`` or ``--student`` is not
            in the gradebook.
        """
        destination = self.to or self.default_to
        _check_wanted(gradebook, self.assignment, self.student)
        self.log.info("Exporting grades to %s", destination)
        max_scores: dict[str, float] = {}
        students: dict[str, dict[str, Any]] = {}
        cells: dict[str, dict[str, str]] = {}
        pending: dict[str, list[str]] = {}
        for row in grade_rows(gradebook, self.assignment, self.student):
            assignment, student = row["assignment"], row["student_id"]
            max_scores.setdefault(assignment, row["max_score"])
            students.setdefault(student, row)
            cell = _points(row["score"]) if row["status"] == GRADED else ""
            cells.setdefault(student, {})[assignment] = cell
            if row["status"] == PENDING:
                pending.setdefault(assignment, []).append(student)
        with open(destination, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow([*self.identity_columns, *max_scores])
            writer.writerows(self.leading_rows(max_scores))
            for student, row in students.items():
                writer.writerow([*self.identity(row), *(cells[student][a] for a in max_scores)])
        if pending:
            self.log.warning(
                "Manual grading pending, left empty in %s until it is done: %s",
                destination,
                "; ".join(f"{a}: {', '.join(ids)}" for a, ids in pending.items()),
            )


class CanvasExport(_GradeTable):
    """Canvas's gradebook CSV, for *Grades › Import* in a Canvas course.

    The header is :data:`CANVAS_COLUMNS` and then one column per assignment, titled with its
    nbgrader name. The second row, ``Points Possible``, holds each assignment's maximum score:
    Canvas uses it when it creates a new assignment for a column it cannot match. Then one row
    per student: ``Student`` is the sortable name, "Last, First" (the student id when nbgrader
    has no name), ``SIS Login ID`` the nbgrader student id; ``ID``, ``SIS User ID`` and
    ``Section`` are empty, as Canvas matches a row by any one of its ID, SIS User ID and SIS
    Login ID. A cell is the score after the late penalty, or empty for no grade.
    """

    default_to = "grades-canvas.csv"
    identity_columns = CANVAS_COLUMNS

    def identity(self, row: dict[str, Any]) -> list[str]:
        """``Student``, empty ``ID`` and ``SIS User ID``, ``SIS Login ID``, empty ``Section``."""
        names = [name for name in (row["last_name"], row["first_name"]) if name]
        return [", ".join(names) or row["student_id"], "", "", row["student_id"], ""]

    def leading_rows(self, max_scores: dict[str, float]) -> list[list[str]]:
        """The ``Points Possible`` row: each assignment's maximum score."""
        blank = [""] * (len(self.identity_columns) - 1)
        return [["Points Possible", *blank, *(_points(m) for m in max_scores.values())]]


class MoodleExport(_GradeTable):
    """A CSV for Moodle's *Grades › Import › CSV file*.

    The header is :data:`MOODLE_COLUMNS` and then one column per assignment, titled with its
    nbgrader name; one row per student, ``Username`` the nbgrader student id and ``Email
    address`` nbgrader's email (empty when it has none). At import, map ``Username`` to the
    username (or ``Email address`` to the email address) and each assignment column to its grade
    item. A cell is the score after the late penalty, or empty for no grade.
    """

    default_to = "grades-moodle.csv"
    identity_columns = MOODLE_COLUMNS

    def identity(self, row: dict[str, Any]) -> list[str]:
        """``Username`` (the nbgrader student id) and ``Email address``."""
        return [row["student_id"], row["email"] or ""]
