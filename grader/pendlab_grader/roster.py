"""The class roster: the one map between a learning platform's identities and nbgrader's ids.

A learning platform knows a student by several names, and nbgrader by one: the student id that
files a submission under ``submitted/<student>/`` and keys the gradebook. The instructor exports
the class list from the platform — Canvas's gradebook (*Grades › Export › Export Entire
Gradebook*) or Moodle's participants (*Participants*, select all, *Download table data as*
CSV) — and imports it once a term, and again when the class changes::

    python -m pendlab_grader.roster import canvas-gradebook.csv     # make roster ROSTER=...

:func:`read_platform_export` reads the platform's file into a :class:`Roster`;
:func:`import_roster` writes it to the course's ``roster.csv`` (:data:`ROSTER_FILE`, student
data, git-ignored) and adds or updates every student in the gradebook: names, email and the
platform's user id (nbgrader's ``lms_user_id``). From then on the collector of downloads
(:mod:`pendlab_grader.lms_collect`) files each download under the student it names, and the
exports (:mod:`pendlab_grader.lms_export`) write each student with the identities the platform
matches its rows by.

A student's nbgrader id is the roster's column ``nbgrader id`` where the instructor adds one
(for instance the JupyterHub account names, when students hand in through nbgrader's
exchange); otherwise the platform's login (Canvas's *SIS Login ID*, Moodle's *Username*), or
another identity chosen with ``--id-from``. It must be a single path component: letters,
digits, ``.``, ``_``, ``@`` and ``-``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import os
import re
import sys
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "IDENTITIES",
    "ROSTER_FILE",
    "Roster",
    "RosterStudent",
    "import_roster",
    "load_roster",
    "name_key",
    "read_platform_export",
]

#: The course's roster, in the course directory.
ROSTER_FILE = "roster.csv"

#: The identities a roster student may have besides the nbgrader id, and what each is on the
#: two platforms.
IDENTITIES = {
    "lms_user_id": "Canvas's ID, Moodle's user id",
    "sis_user_id": "Canvas's SIS User ID, Moodle's ID number",
    "login": "Canvas's SIS Login ID, Moodle's username",
    "email": "the email address",
}

#: Column titles of the platforms' exports (compared without case) → the roster field they fill.
_HEADERS = {
    "nbgrader id": "nbgrader_id",
    "nbgrader_id": "nbgrader_id",
    "id": "lms_user_id",
    "user id": "lms_user_id",
    "sis user id": "sis_user_id",
    "id number": "sis_user_id",
    "sis login id": "login",
    "username": "login",
    "student": "sortable_name",
    "first name": "first_name",
    "firstname": "first_name",
    "last name": "last_name",
    "lastname": "last_name",
    "surname": "last_name",
    "idnumber": "sis_user_id",
    "full name": "full_name",
    "email address": "email",
    "email": "email",
    "section": "section",
}

#: An nbgrader id that is safe as a folder name and in nbgrader's exchange file names.
_VALID_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@-]*")


@dataclass(frozen=True)
class RosterStudent:
    """One student of the roster: the nbgrader id and what the platform knows the student by.

    Every field but `nbgrader_id` may be empty: a Canvas gradebook export has no email, a
    Moodle participants list no Canvas ids.
    """

    nbgrader_id: str
    lms_user_id: str = ""
    sis_user_id: str = ""
    login: str = ""
    #: "Last, First", as Canvas's gradebook shows the student.
    sortable_name: str = ""
    first_name: str = ""
    last_name: str = ""
    email: str = ""
    section: str = ""

    def names(self) -> set[str]:
        """The :func:`name_key` of every way a platform writes this student's name."""
        written = {self.sortable_name, f"{self.first_name} {self.last_name}"}
        written.add(f"{self.last_name} {self.first_name}")
        return {name_key(name) for name in written} - {""}


#: The columns of ``roster.csv``, in this order.
COLUMNS = tuple(field.name for field in dataclasses.fields(RosterStudent))


def name_key(name: str) -> str:
    """A name as the platforms' download names keep it: lower case, letters and digits only.

    Canvas names a download after the student's sortable name, lower-cased with everything but
    word characters removed (``Adams, Alice`` → ``adamsalice``); Moodle after the full name,
    with characters a file name cannot hold removed. Both keys compare equal when they spell
    the same letters in the same order.
    """
    folded = unicodedata.normalize("NFKC", name).casefold()
    return "".join(char for char in folded if char.isalnum())


@dataclass(frozen=True)
class Roster:
    """The students of a course, in the platform's order, each with a distinct nbgrader id."""

    students: tuple[RosterStudent, ...]

    def __post_init__(self):
        for field in ("nbgrader_id", "lms_user_id", "sis_user_id", "login"):
            values = [getattr(s, field) for s in self.students if getattr(s, field)]
            repeated = sorted({v for v in values if values.count(v) > 1})
            if repeated:
                raise ValueError(f"the roster has more than one student with {field} {repeated}")

    def by_nbgrader_id(self, student_id: str) -> RosterStudent | None:
        """The student with this nbgrader id, or None."""
        return next((s for s in self.students if s.nbgrader_id == student_id), None)

    def by_lms_user_id(self, user_id: str) -> RosterStudent | None:
        """The student whose platform user id (Canvas's ``ID``) is `user_id`, or None."""
        return next((s for s in self.students if s.lms_user_id == user_id), None)

    def by_login(self, login: str) -> RosterStudent | None:
        """The student with this nbgrader id or, failing that, this platform login, or None."""
        found = self.by_nbgrader_id(login)
        return found or next((s for s in self.students if s.login == login), None)

    def by_name(self, name: str) -> list[RosterStudent]:
        """Every student whose name has the :func:`name_key` of `name` (more than one: a tie)."""
        key = name_key(name)
        return [s for s in self.students if key and key in s.names()]


def _delimiter(header_line: str) -> str:
    # Canvas exports with semicolons where the decimal separator is a comma, and its importer
    # takes whichever separator the lines hold more of; so does this reader.
    return ";" if header_line.count(";") > header_line.count(",") else ","


def _fields(header: Sequence[str]) -> dict[str, int]:
    """Roster field → column index, for the columns of `header` this reader knows."""
    columns: dict[str, int] = {}
    for index, title in enumerate(header):
        field = _HEADERS.get(" ".join(title.split()).casefold())
        if field and field not in columns:
            columns[field] = index
    return columns


def _is_student_row(row: Sequence[str], columns: dict[str, int]) -> bool:
    """False for Canvas's rows that describe the columns rather than a student."""
    first = row[0].strip() if row else ""
    if not any(cell.strip() for cell in row):
        return False
    if "Points Possible" in first:
        return False
    # Canvas's "muted" or "manual posting" row under the header, as its importer skips it.
    if all(re.fullmatch(r"\s*(Muted|Manual Posting.*)?\s*", c, re.IGNORECASE) for c in row):
        return False
    # Canvas's Student View user, which every course has, no one grades and has no login.
    login = row[columns["login"]].strip() if "login" in columns else ""
    return not (first == "Student, Test" and not login)


def read_platform_export(path: str | os.PathLike, id_from: str | None = None) -> Roster:
    """Read a class list exported from Canvas or Moodle into a :class:`Roster`.

    Parameters
    ----------
    path : path
        A CSV file: Canvas's gradebook export (``Student``, ``ID``, ``SIS User ID``,
        ``SIS Login ID``, ``Section``, then the assignments, which are ignored), Moodle's
        participants or grades download (``First name``, ``Last name``, ``ID number``,
        ``Username``, ``Email address``, as the site shows them), or any CSV with some of these
        columns and, if wanted, ``nbgrader id``.
    id_from : str, optional
        Which identity becomes the nbgrader id where the file has no ``nbgrader id``: one of
        :data:`IDENTITIES`. By default the login.

    Returns
    -------
    Roster

    Raises
    ------
    ValueError
        If the file has no name and no identity column, if a student has no id to be filed
        under, an id that is not a single safe path component, or an id another student has.
    """
    if id_from is not None and id_from not in IDENTITIES:
        raise ValueError(f"id_from must be one of {sorted(IDENTITIES)}, not {id_from!r}")
    with open(path, newline="", encoding="utf-8-sig") as handle:
        text = handle.read()
    header_line = text.split("\n", 1)[0]
    rows = list(csv.reader(io.StringIO(text, newline=""), delimiter=_delimiter(header_line)))
    if not rows:
        raise ValueError(f"{path} is empty: expected a class list exported from Canvas or Moodle")
    columns = _fields(rows[0])
    identities = {"nbgrader_id", *IDENTITIES} & set(columns)
    if not identities:
        raise ValueError(
            f"{path} has none of the columns nbgrader id, ID, SIS User ID, SIS Login ID, "
            f"Username, ID number, Email address (its header: {rows[0]})"
        )
    source = id_from or "login"
    students, unfiled = [], []
    for number, row in enumerate(rows[1:], start=2):
        row = [*row, *[""] * (len(rows[0]) - len(row))]
        if not _is_student_row(row, columns):
            continue
        cell = {field: row[index].strip() for field, index in columns.items()}
        first, last = cell.get("first_name", ""), cell.get("last_name", "")
        sortable = cell.get("sortable_name", "")
        if not (first or last) and ", " in sortable:
            last, first = sortable.split(", ", 1)
        elif not (first or last) and cell.get("full_name"):
            # A full name alone: Moodle writes "First Last" by default.
            first, _, last = cell["full_name"].rpartition(" ")
        student_id = cell.get("nbgrader_id") or cell.get(source, "")
        if not student_id:
            unfiled.append(f"line {number} ({sortable or f'{first} {last}'.strip()})")
            continue
        if not _VALID_ID.fullmatch(student_id):
            raise ValueError(
                f"line {number} of {path}: {student_id!r} cannot be an nbgrader id (one path "
                "component of letters, digits, '.', '_', '@' and '-'); add an 'nbgrader id' "
                "column or choose another identity with --id-from"
            )
        students.append(
            RosterStudent(
                nbgrader_id=student_id,
                lms_user_id=cell.get("lms_user_id", ""),
                sis_user_id=cell.get("sis_user_id", ""),
                login=cell.get("login", ""),
                sortable_name=sortable or ", ".join(n for n in (last, first) if n),
                first_name=first,
                last_name=last,
                email=cell.get("email", ""),
                section=cell.get("section", ""),
            )
        )
    if unfiled:
        raise ValueError(
            f"{path}: no {source} to file these students under: {', '.join(unfiled)}; add an "
            f"'nbgrader id' column or choose another identity with --id-from "
            f"({', '.join(sorted(IDENTITIES))})"
        )
    return Roster(tuple(students))


def write_roster(roster: Roster, path: str | os.PathLike) -> None:
    """Write `roster` as the course's roster file, one row per student (:data:`COLUMNS`)."""
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        for student in roster.students:
            writer.writerow([getattr(student, column) for column in COLUMNS])


def load_roster(path: str | os.PathLike) -> Roster:
    """Read the course's roster file, as :func:`import_roster` wrote it.

    Raises
    ------
    FileNotFoundError
        If there is no roster yet, with the command that makes one.
    ValueError
        If the file is not a roster file.
    """
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"no roster at {path}: export the class list from the learning platform and "
            "import it first (make roster ROSTER=<file>, or python -m pendlab_grader.roster "
            "import <file>)"
        )
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    if rows and set(rows[0]) != set(COLUMNS):
        raise ValueError(f"{path} is not a roster file: expected the columns {list(COLUMNS)}")
    return Roster(tuple(RosterStudent(**row) for row in rows))


def gradebook_url(course: str | os.PathLike) -> str:
    """The gradebook's address that nbgrader uses in `course` (its ``CourseDirectory.db_url``)."""
    from nbgrader.coursedir import CourseDirectory
    from traitlets.config.loader import PyFileConfigLoader

    course = os.path.abspath(course)
    config = PyFileConfigLoader("nbgrader_config.py", path=course).load_config()
    cwd = os.getcwd()
    os.chdir(course)  # nbgrader's root defaults to the working directory
    try:
        return CourseDirectory(config=config).db_url
    finally:
        os.chdir(cwd)


@dataclass
class ImportResult:
    """What :func:`import_roster` changed."""

    students: int
    added: list[str]
    updated: list[str]
    #: Gradebook students the roster does not have: filed under another id, or dropped.
    not_in_roster: list[str]


def import_roster(
    source: str | os.PathLike,
    course: str | os.PathLike = ".",
    *,
    id_from: str | None = None,
    db_url: str | None = None,
) -> ImportResult:
    """Make `source`, a platform's class list, the course's roster, and add it to the gradebook.

    Parameters
    ----------
    source : path
        The platform's export (see :func:`read_platform_export`).
    course : path
        The course directory; the roster is written to its :data:`ROSTER_FILE`.
    id_from : str, optional
        The identity that becomes the nbgrader id (see :func:`read_platform_export`).
    db_url : str, optional
        The gradebook; by default the one the course's ``nbgrader_config.py`` names.

    Returns
    -------
    ImportResult
        The students added to the gradebook and those updated (names, email, ``lms_user_id``),
        and the gradebook's students that are not in the roster, which are left as they are.
    """
    from nbgrader.api import Gradebook

    roster = read_platform_export(source, id_from)
    db_url = db_url or gradebook_url(course)
    write_roster(roster, Path(course) / ROSTER_FILE)
    added, updated = [], []
    with Gradebook(db_url) as gradebook:
        known = {student.id for student in gradebook.students}
        for student in roster.students:
            gradebook.update_or_create_student(
                student.nbgrader_id,
                first_name=student.first_name or None,
                last_name=student.last_name or None,
                email=student.email or None,
                lms_user_id=student.lms_user_id or None,
            )
            (updated if student.nbgrader_id in known else added).append(student.nbgrader_id)
        ids = {student.nbgrader_id for student in roster.students}
        not_in_roster = sorted(known - ids)
    return ImportResult(len(roster.students), added, updated, not_in_roster)


def _report(result: ImportResult, source: str, roster_path: Path) -> Iterable[str]:
    yield f"roster: {result.students} students from {source}, written to {roster_path}"
    yield f"gradebook: {len(result.added)} added, {len(result.updated)} updated"
    if result.not_in_roster:
        yield (
            "in the gradebook but not in the roster (filed under another id, or no longer in "
            f"the class; left as they are): {', '.join(result.not_in_roster)}"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pendlab_grader.roster import FILE``, run from the course directory."""
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.roster", description=__doc__.split("\n\n")[0]
    )
    commands = parser.add_subparsers(dest="command", required=True)
    importing = commands.add_parser(
        "import", help="make a class list exported from Canvas or Moodle the course's roster"
    )
    importing.add_argument("file", help="the platform's CSV export")
    importing.add_argument("--course", default=".", help="the course directory (default: .)")
    importing.add_argument(
        "--id-from",
        choices=sorted(IDENTITIES),
        help="the identity that becomes the nbgrader id when the file has no 'nbgrader id' "
        "column (default: login)",
    )
    args = parser.parse_args(argv)
    try:
        result = import_roster(args.file, args.course, id_from=args.id_from)
    except (OSError, ValueError) as error:
        print(f"roster: {error}", file=sys.stderr)
        return 2
    for line in _report(result, args.file, Path(args.course) / ROSTER_FILE):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
