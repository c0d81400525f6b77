"""Grade exports that a learning platform imports as they are: Canvas's and Moodle's CSV.

``grades.csv`` (:class:`pendlab_grader.export.CourseCsvExport`) has a row per assignment and
student, which suits a spreadsheet. A learning platform's gradebook import wants a row per
student with the identities it matches its own users by. Both exporters are nbgrader export
plugins, and both write **one file per assignment**::

    nbgrader export --exporter pendlab_grader.lms_export.CanvasExport   # grades-canvas-<id>.csv
    nbgrader export --exporter pendlab_grader.lms_export.MoodleExport   # grades-moodle-<id>.csv

(``make export LMS=canvas`` and ``make export LMS=moodle``), for the assignments that have
submissions, or those named with ``--assignment``. ``--to grades.csv`` gives
``grades-<id>.csv``.

**Identities come from the roster** (:mod:`pendlab_grader.roster`), the class list the
instructor exported from the platform: Canvas's file fills ``ID`` and ``SIS User ID`` (and
``SIS Login ID``, ``Section``) with the platform's own values, so that every row matches its
student, and Moodle's file has the identifier column :attr:`MoodleExport.identifier` chooses
(email, username, ID number or user id). A student the roster lacks, or who lacks what the
platform needs to match the row, stops the export with the names rather than sending a row
the platform would give to no one, or to someone else.

**A grade never vanishes.** The score is nbgrader's after the late penalty, never below 0,
manual scores included, rounded to two decimals (what both platforms show). A student with no
grade to send — nothing handed in, or a cell still to be graded by hand — has *no row* in that
assignment's file, because neither importer has a cell value that means "leave it": Canvas's
``GradebookImporter`` reads an empty cell or ``-`` as "no change" only where the student has no
grade yet, and over a grade it clears it (app/models/gradebook_importer.rb,
``no_change_to_value?``); Moodle's CSV import stores an empty cell or ``-`` in an existing grade
item as "no grade", which replaces the grade (grade/import/csv/classes/load_data.php,
``update_grade_item``), and an empty cell in a new grade item as 0. A student without a row is
left alone by both. Where the course's policy gives 0 for a missing submission,
``missing_as_zero`` sends it (``make export ... MISSING=zero``).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, ClassVar

from nbgrader.api import Gradebook
from nbgrader.plugins import ExportPlugin
from traitlets import Bool, Enum, Unicode

from .export import GRADED, MISSING, PENDING, grade_rows, graded_assignments
from .roster import ROSTER_FILE, RosterStudent, load_roster

__all__ = [
    "CANVAS_COLUMNS",
    "MOODLE_IDENTIFIERS",
    "CanvasExport",
    "LmsExport",
    "MoodleExport",
]

#: The columns before the assignment in Canvas's gradebook CSV, in Canvas's order.
CANVAS_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")

#: Moodle's user fields a grade import can identify a user by → (the column's title, the
#: roster field that holds it).
MOODLE_IDENTIFIERS = {
    "email": ("Email address", "email"),
    "username": ("Username", "login"),
    "idnumber": ("ID number", "sis_user_id"),
    "id": ("User ID", "lms_user_id"),
}


def _points(value: float) -> str:
    """A score as the platforms show it: two decimals at most, no trailing zeros (``7.5``)."""
    return f"{value:.2f}".rstrip("0").rstrip(".")


def _check_wanted(
    gradebook: Gradebook, assignments: Iterable[Any], students: Iterable[Any]
) -> None:
    """Refuse an ``--assignment`` or ``--student`` the gradebook does not have.

    A misspelt name would otherwise give no file or no row, which goes unnoticed.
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


class LmsExport(ExportPlugin):
    """A file per assignment, a row per roster student with a grade to send.

    Subclasses give the platform's identity columns (:meth:`identity_columns`,
    :meth:`identity`), what a row needs to be matched (:meth:`unmatchable`) and any rows
    between the header and the students' (:meth:`leading_rows`).
    """

    roster = Unicode(
        ROSTER_FILE,
        help="The course's roster (pendlab_grader.roster), relative to the course directory.",
    ).tag(config=True)

    missing_as_zero = Bool(
        False,
        help="Send 0 for a student who handed nothing in (where the course's policy says so), "
        "instead of leaving the student out of the file.",
    ).tag(config=True)

    #: The file named when ``--to`` is not given, before the assignment is added to it.
    default_to: ClassVar[str]

    def identity_columns(self) -> list[str]:
        """The columns before the assignment's."""
        raise NotImplementedError

    def identity(self, student: RosterStudent) -> list[str]:
        """The identity cells of `student`, one per :meth:`identity_columns`."""
        raise NotImplementedError

    def unmatchable(self, student: RosterStudent) -> str:
        """Why the platform could not match `student`'s row, or "" when it can."""
        raise NotImplementedError

    def leading_rows(self, assignment: str, max_score: float) -> list[list[str]]:
        """Rows between the header and the students' (none unless the format has some)."""
        return []

    def destination(self, assignment: str) -> str:
        """The file of `assignment`: ``--to`` (or :attr:`default_to`) with ``-<assignment>``."""
        path = Path(self.to or self.default_to)
        return str(path.with_name(f"{path.stem}-{assignment}{path.suffix or '.csv'}"))

    def _roster_path(self) -> str:
        coursedir = getattr(self.parent, "coursedir", None)
        return os.path.join(coursedir.root if coursedir else ".", self.roster)

    def export(self, gradebook: Gradebook) -> None:
        """Write a file for each assignment to export (see :meth:`destination`).

        Parameters
        ----------
        gradebook : nbgrader.api.Gradebook
            The course's gradebook, as ``nbgrader export`` opens it.

        Raises
        ------
        FileNotFoundError
            If the course has no roster.
        ValueError
            If an assignment or student asked for is not in the gradebook, or the roster lacks
            what the platform needs to match a student's row. A student of the gradebook who
            is not in the roster is left out, and named in a warning.
        """
        _check_wanted(gradebook, self.assignment, self.student)
        roster = load_roster(self._roster_path())
        assignments = [str(a) for a in self.assignment] or graded_assignments(gradebook)
        if not assignments:
            self.log.warning("Nothing to export: no assignment has a submission yet")
            return
        by_assignment: dict[str, dict[str, dict[str, Any]]] = {a: {} for a in assignments}
        for row in grade_rows(gradebook, assignments, self.student):
            by_assignment[row["assignment"]][row["student_id"]] = row
        # Every file is planned before any is written: a student the platform could not match
        # stops the export with no file half made.
        plans = {a: self._lines(a, rows, roster.students) for a, rows in by_assignment.items()}
        for assignment, (lines, pending, strangers) in plans.items():
            destination = self.destination(assignment)
            missing = [
                s for s, row in by_assignment[assignment].items() if row["status"] == MISSING
            ]
            max_score = gradebook.find_assignment(assignment).max_score
            self.log.info("Exporting %d grades of %s to %s", len(lines), assignment, destination)
            with open(destination, "w", newline="", encoding="utf-8") as handle:
                writer = csv.writer(handle)
                writer.writerow([*self.identity_columns(), assignment])
                writer.writerows(self.leading_rows(assignment, max_score))
                writer.writerows(lines)
            if missing and not self.missing_as_zero:
                self.log.info("No submission, left out of %s: %s", destination, ", ".join(missing))
            if pending:
                self.log.warning(
                    "Manual grading pending, left out of %s until it is done: %s",
                    destination,
                    ", ".join(pending),
                )
            if strangers:
                self.log.warning(
                    "Not in the roster, left out of %s (import the class list again with make "
                    "roster; a student filed under a wrong id is removed with nbgrader db "
                    "student remove): %s",
                    destination,
                    ", ".join(strangers),
                )

    def _lines(
        self, assignment: str, rows: dict[str, dict[str, Any]], roster: Sequence[RosterStudent]
    ) -> tuple[list[list[str]], list[str], list[str]]:
        """The students' lines, in the roster's order; those left out while graded by hand;
        and the gradebook's students with a grade who are not in the roster.

        Raises
        ------
        ValueError
            If the platform could not match a line to its student.
        """
        in_roster = {student.nbgrader_id for student in roster}
        strangers = sorted(
            sid for sid, row in rows.items() if sid not in in_roster and row["status"] != MISSING
        )
        lines, pending, unmatchable = [], [], []
        for student in roster:
            row = rows.get(student.nbgrader_id)
            if row is None:  # not asked for (--student), or not in the gradebook
                continue
            if row["status"] == GRADED:
                cell = _points(row["score"])
            elif row["status"] == MISSING and self.missing_as_zero:
                cell = "0"
            else:
                if row["status"] == PENDING:
                    pending.append(student.nbgrader_id)
                continue
            reason = self.unmatchable(student)
            if reason:
                unmatchable.append(f"{student.nbgrader_id} ({reason})")
            lines.append([*self.identity(student), cell])
        if unmatchable:
            raise ValueError(
                f"{assignment}: the platform could not match these students' rows: "
                f"{'; '.join(unmatchable)}"
            )
        return lines, pending, strangers


class CanvasExport(LmsExport):
    """Canvas's gradebook CSV, for *Grades › Import* in a Canvas course.

    The header is :data:`CANVAS_COLUMNS` and the assignment, titled with its nbgrader name.
    The second row, ``Points Possible``, holds the assignment's maximum score: Canvas uses it
    when it creates a new assignment for a column it cannot match. Then one row per student
    with a grade: ``Student`` the sortable name, ``ID``, ``SIS User ID``, ``SIS Login ID`` and
    ``Section`` as the roster has them from Canvas. Canvas matches a row by ``ID``, then ``SIS
    User ID``, then ``SIS Login ID`` (exactly, case and all), so a row needs one of them.
    """

    default_to = "grades-canvas.csv"

    def identity_columns(self) -> list[str]:
        """:data:`CANVAS_COLUMNS`."""
        return list(CANVAS_COLUMNS)

    def identity(self, student: RosterStudent) -> list[str]:
        """``Student``, ``ID``, ``SIS User ID``, ``SIS Login ID``, ``Section``."""
        name = student.sortable_name or student.nbgrader_id
        return [name, student.lms_user_id, student.sis_user_id, student.login, student.section]

    def unmatchable(self, student: RosterStudent) -> str:
        """A reason when the roster has none of Canvas's ID, SIS User ID and SIS Login ID."""
        if student.lms_user_id or student.sis_user_id or student.login:
            return ""
        return "no Canvas ID, SIS User ID or SIS Login ID in the roster"

    def leading_rows(self, assignment: str, max_score: float) -> list[list[str]]:
        """The ``Points Possible`` row: the assignment's maximum score."""
        blank = [""] * (len(CANVAS_COLUMNS) - 1)
        return [["Points Possible", *blank, _points(max_score)]]


class MoodleExport(LmsExport):
    """A CSV for Moodle's *Grades › Import › CSV file*.

    Two columns: the student's identifier (:attr:`identifier`; the column is titled as in
    :data:`MOODLE_IDENTIFIERS`) and the assignment, titled with its nbgrader name; one row per
    student with a grade. At import, map the identifier column to the same user field under
    *Identify user by* and the assignment column to its grade item. Moodle keeps the previous
    row's user when a row's identifier is empty, so every row has one: a student the roster has
    no identifier for stops the export.
    """

    default_to = "grades-moodle.csv"

    identifier = Enum(
        list(MOODLE_IDENTIFIERS),
        default_value="email",
        help="The Moodle user field the file identifies students by: email, username, "
        "idnumber (ID number) or id (the user id).",
    ).tag(config=True)

    def identity_columns(self) -> list[str]:
        """The identifier's column title."""
        return [MOODLE_IDENTIFIERS[self.identifier][0]]

    def identity(self, student: RosterStudent) -> list[str]:
        """The student's identifier."""
        return [getattr(student, MOODLE_IDENTIFIERS[self.identifier][1])]

    def unmatchable(self, student: RosterStudent) -> str:
        """A reason when the roster has no identifier for `student`."""
        if self.identity(student)[0]:
            return ""
        return f"no {self.identifier} in the roster; choose another MoodleExport.identifier"
