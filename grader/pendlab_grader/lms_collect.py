"""Collect what learning platforms hand out: Canvas's and Moodle's submission downloads.

``nbgrader zip_collect ASSIGNMENT`` unpacks the archives in ``downloaded/<assignment>/archive/``
and asks its collector plugin, file by file, whose submission each file is. nbgrader's own
collector reads the student id out of the file name with a regular expression, which files a
Canvas download under Canvas's name slug and cannot read Moodle's folders at all.
:class:`LmsFileCollector` (installed by the course's ``nbgrader_config.py``) recognises the
platforms' layouts and maps each through the course's roster (:mod:`pendlab_grader.roster`):

- **Canvas** (*Download Submissions*): ``<slug>[_LATE]_<user id>_<attachment id>_<file>``,
  for instance ``adamsalice_LATE_340934_81726354_02-state-feedback-1.ipynb``. The slug is the
  sortable name with everything but word characters removed; the user id is Canvas's ``ID``,
  by which the roster finds the student. Canvas renames a file handed in again under the same
  name ``…-1.ipynb``, ``…-2.ipynb``; the highest attachment id is the latest upload and wins.
  With anonymous grading the id is ``anon_…`` and names no one.
- **Moodle** (*Download all submissions*): a folder per student,
  ``<Full Name>_<participant id>_assignsubmission_file_/<file>``, or the same prefix on each
  file when the download is not in folders. The participant id is the assignment's own
  number for the student, which no roster holds, so the roster finds the student by the full
  name; two students of that name are a tie, and neither is guessed.
- **Anything else** is read with the course's ``FileNameCollectorPlugin.named_regexp``
  (``<student>_<anything>_<assignment>.ipynb``), the student being an nbgrader id or a login of
  the roster (without a roster, taken as it is).

A file that matches no student of the roster is listed in the log with the reason and not
collected, never filed under a made-up id. Of two files of one student for one notebook, the
later one is collected and the other named as superseded: by Canvas's attachment id, or else
by the copy number a platform or browser adds (``-1``, `` (1)``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from nbgrader.plugins import FileNameCollectorPlugin
from nbgrader.utils import find_all_notebooks
from traitlets import Unicode

from .roster import ROSTER_FILE, Roster, load_roster, name_key

__all__ = ["DownloadName", "Filed", "LmsFileCollector", "Skipped", "file_downloads"]

#: Canvas's name of a downloaded file (lib/content_zipper.rb, ``get_filename`` and
#: ``add_upload_submission``): the slug (none when the assignment is anonymous), ``LATE`` for a
#: late submission, the user id (or ``anon_`` and the anonymous id), the attachment id and the
#: file's display name.
CANVAS_NAME = re.compile(
    r"(?:(?P<slug>[^/]*?)_)?(?:(?P<late>LATE)_)?(?P<user>\d+|anon_[A-Za-z0-9]+)_"
    r"(?P<attachment>\d+)_(?P<file>[^/]+)"
)

#: Moodle's path of a downloaded file (mod/assign/locallib.php, ``download_submissions``): the
#: full name and participant id, the plugin's ``assignsubmission_file_``, then the file inside
#: that folder (the default) or right after the prefix.
MOODLE_PATH = re.compile(
    r"(?:^|/)(?P<name>[^/]+)_(?P<participant>\d+)_assignsubmission_file_(?:/(?:[^/]+/)*)?"
    r"(?P<file>[^/]+)$"
)

#: A copy's number before the extension: Canvas's ``-1`` or a browser's `` (1)``.
_COPY = re.compile(r"(?P<stem>.+?)(?:-(?P<dash>\d+)| \((?P<paren>\d+)\))\.ipynb")


@dataclass(frozen=True)
class DownloadName:
    """What a download's path says: the platform, whom it names and which notebook it is."""

    #: ``canvas``, ``moodle`` or ``named`` (the course's named_regexp).
    layout: str
    #: The notebook as the release names it, or the file's own name if it names no notebook.
    notebook: str
    #: Canvas's user id (digits, or ``anon_…``); empty for the other layouts.
    user_id: str = ""
    #: Canvas's slug, Moodle's full name, or the student part of a ``named`` file.
    name: str = ""
    late: bool = False
    #: Sorts a later upload of the same notebook higher.
    order: tuple[int, ...] = ()


def _notebook(file: str, released: set[str]) -> tuple[str, int]:
    """The released notebook `file` is a copy of, and the copy's number (0: the file itself)."""
    if file in released or not released:
        return file, 0
    copy = _COPY.fullmatch(file)
    if copy and f"{copy['stem']}.ipynb" in released:
        return f"{copy['stem']}.ipynb", int(copy["dash"] or copy["paren"])
    return file, 0


def parse_download_name(
    path: str, released: Iterable[str] = (), named_regexp: str = ""
) -> DownloadName | None:
    """Read a downloaded file's path as Canvas, Moodle or the course's pattern names it.

    Parameters
    ----------
    path : str
        The file's path (absolute, or relative to where the archive was unpacked).
    released : iterable of str
        The assignment's notebooks as released (``02-state-feedback.ipynb``): a file named as
        a numbered copy of one of them is that notebook.
    named_regexp : str
        nbgrader's ``FileNameCollectorPlugin.named_regexp``, for the other names; it must
        have the groups ``student_id`` and ``file_id``.

    Returns
    -------
    DownloadName or None
        None when the path matches none of the three.
    """
    released = set(released)
    path = Path(path).as_posix()
    canvas = CANVAS_NAME.fullmatch(os.path.basename(path))
    if canvas:
        notebook, copy = _notebook(canvas["file"], released)
        return DownloadName(
            "canvas",
            notebook,
            user_id=canvas["user"],
            name=canvas["slug"] or "",
            late=bool(canvas["late"]),
            order=(int(canvas["attachment"]), copy),
        )
    moodle = MOODLE_PATH.search(path)
    if moodle:
        notebook, copy = _notebook(moodle["file"], released)
        return DownloadName("moodle", notebook, name=moodle["name"], order=(copy,))
    named = re.match(named_regexp, path) if named_regexp else None
    if named and named.groupdict().get("student_id") and named.groupdict().get("file_id"):
        notebook, copy = _notebook(os.path.basename(named["file_id"]), released)
        return DownloadName("named", notebook, name=named["student_id"], order=(copy,))
    return None


@dataclass(frozen=True)
class Filed:
    """A file to collect: the nbgrader student it is filed under, and as which notebook."""

    student_id: str
    file_id: str
    #: Something the instructor should know (Canvas's late mark, a name that differs).
    note: str = ""


@dataclass(frozen=True)
class Skipped:
    """A file not collected, and why."""

    reason: str


def _student(download: DownloadName, roster: Roster | None) -> tuple[str, str] | str:
    """(nbgrader id, note) of the student `download` names, or the reason there is none."""
    if download.layout == "named" and roster is None:
        return download.name, ""
    if roster is None:
        return (
            f"no roster to find the {download.layout.capitalize()} student in: import the "
            "class list first (make roster ROSTER=<file>)"
        )
    if download.layout == "canvas":
        if download.user_id.startswith("anon_"):
            return (
                f"Canvas hides the student ({download.user_id}): the assignment is graded "
                "anonymously; download the submissions once anonymity is lifted"
            )
        student = roster.by_lms_user_id(download.user_id)
        if student is None:
            return (
                f"Canvas user {download.user_id} ({download.name}) is not in the roster: "
                "export the gradebook again and import it (make roster ROSTER=<file>)"
            )
        note = "Canvas marked it late" if download.late else ""
        if name_key(download.name) not in student.names():
            note = ", ".join(
                filter(None, [note, f"Canvas's name {download.name!r} differs from the roster's"])
            )
        return student.nbgrader_id, note
    if download.layout == "moodle":
        students = roster.by_name(download.name)
        if len(students) > 1:
            ids = ", ".join(s.nbgrader_id for s in students)
            return f"more than one student of the roster is called {download.name!r} ({ids})"
        if not students:
            return f"no student of the roster is called {download.name!r}"
        return students[0].nbgrader_id, ""
    student = roster.by_login(download.name)
    if student is None:
        return f"{download.name!r} is neither an nbgrader id nor a login of the roster"
    return student.nbgrader_id, ""


def file_downloads(
    paths: Iterable[str],
    roster: Roster | None,
    released: Iterable[str] = (),
    named_regexp: str = "",
) -> dict[str, Filed | Skipped]:
    """Decide for every downloaded file whose submission it is, the latest of each winning.

    Parameters
    ----------
    paths : iterable of str
        Every file unpacked from the downloads of one assignment.
    roster : Roster or None
        The course's roster; without one only ``named`` files can be filed (as they are).
    released, named_regexp
        As for :func:`parse_download_name`.

    Returns
    -------
    dict
        Each path → :class:`Filed` (collect it) or :class:`Skipped` (do not, and why).
    """
    released = set(released)
    decided: dict[str, Filed | Skipped] = {}
    latest: dict[tuple[str, str], tuple[tuple, str]] = {}
    for path in sorted(paths):
        download = parse_download_name(path, released, named_regexp)
        if download is None:
            decided[path] = Skipped("the name is none of Canvas's, Moodle's or the course's")
            continue
        found = _student(download, roster)
        if isinstance(found, str):
            decided[path] = Skipped(found)
            continue
        student_id, note = found
        decided[path] = Filed(student_id, download.notebook, note)
        key = (student_id, download.notebook)
        rank = (download.order, path)
        if key not in latest or rank > latest[key][0]:
            latest[key] = (rank, path)
    for path, decision in decided.items():
        if isinstance(decision, Filed):
            winner = latest[(decision.student_id, decision.file_id)][1]
            if winner != path:
                decided[path] = Skipped(f"superseded by the later {os.path.basename(winner)}")
    return decided


class LmsFileCollector(FileNameCollectorPlugin):
    """nbgrader's collector for ``zip_collect``, reading Canvas's and Moodle's downloads.

    The first file asked about makes the decision for every file of the unpacked downloads
    (:func:`file_downloads`), so that only the latest of a student's files is collected; each
    file is then logged with its student, or with the reason it is not collected.
    """

    roster = Unicode(
        ROSTER_FILE,
        help="The course's roster (pendlab_grader.roster), relative to the course directory.",
    ).tag(config=True)

    _decisions: dict[str, Filed | Skipped] | None = None

    def _course(self) -> tuple[str, str, set[str]]:
        """The course directory, the folder the downloads are unpacked in, the notebooks."""
        app = self.parent
        coursedir = getattr(app, "coursedir", None)
        if coursedir is None or not hasattr(app, "extracted_directory"):
            raise TypeError("LmsFileCollector is nbgrader zip_collect's collector plugin")
        extracted = os.path.join(
            coursedir.root,
            app.collect_directory_structure.format(
                downloaded=app.downloaded_directory,
                assignment_id=coursedir.assignment_id,
                collect_step=app.extracted_directory,
            ),
        )
        release = coursedir.format_path(coursedir.release_directory, ".", coursedir.assignment_id)
        return coursedir.root, extracted, set(find_all_notebooks(release))

    def _decide(self) -> dict[str, Filed | Skipped]:
        root, extracted, released = self._course()
        roster_path = os.path.join(root, self.roster)
        roster = load_roster(roster_path) if os.path.exists(roster_path) else None
        files = [
            os.path.join(folder, name)
            for folder, _, names in os.walk(extracted)
            for name in names
            if os.path.splitext(name)[1] in self.valid_ext
        ]
        return file_downloads(files, roster, released, self.named_regexp)

    def collect(self, submitted_file: str) -> dict | None:
        """The student and notebook of `submitted_file`, or None not to collect it."""
        if os.path.splitext(submitted_file)[1] not in self.valid_ext:
            return None
        if self._decisions is None:
            self._decisions = self._decide()
        decision = self._decisions.get(submitted_file)
        if decision is None:  # a file that appeared after the first was asked about
            self._decisions = self._decide()
            decision = self._decisions.get(submitted_file, Skipped("not in the unpacked downloads"))
        if isinstance(decision, Skipped):
            self.log.warning("Not collected: %s: %s", submitted_file, decision.reason)
            return None
        note = f" ({decision.note})" if decision.note else ""
        self.log.info("Filed under %s%s: %s", decision.student_id, note, submitted_file)
        return {"student_id": decision.student_id, "file_id": decision.file_id}
