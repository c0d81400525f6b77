"""The course a batch grades: its nbgrader configuration, its pipeline and its submissions.

Read in the batch's process before anything is graded, and again in every grading process
(:mod:`~pendlab_grader.classgrading.worker`), from the same ``nbgrader_config.py``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "autograde_pipeline",
    "course_directory",
    "inside",
    "is_sandboxed",
    "load_config",
    "recover_renamed",
    "require_sandboxed",
    "submissions",
]


def load_config(course: str | os.PathLike):
    """The course's configuration, as ``nbgrader`` run in `course` would read it."""
    from traitlets.config.loader import PyFileConfigLoader

    return PyFileConfigLoader("nbgrader_config.py", path=str(course)).load_config()


def autograde_pipeline(config) -> list:
    """The course's autograde preprocessors, a class where the configuration names one.

    A name that cannot be imported stays a name: nbgrader reports it when it grades.
    """
    from traitlets.utils.importstring import import_item

    pipeline = []
    for entry in config.get("Autograde", {}).get("autograde_preprocessors", []):
        if isinstance(entry, str):
            with contextlib.suppress(ImportError):
                entry = import_item(entry)
        pipeline.append(entry)
    return pipeline


def is_sandboxed(preprocessor) -> bool:
    """Whether `preprocessor` (an entry of :func:`autograde_pipeline`) runs answer cells in the
    sandbox: :class:`~pendlab_grader.preprocessors.SandboxedGrade` or a class made from it."""
    from ..preprocessors import SandboxedGrade

    return isinstance(preprocessor, type) and issubclass(preprocessor, SandboxedGrade)


def require_sandboxed(course: Path, config) -> None:
    """Refuse a course whose nbgrader would run student code in its own kernel.

    Raises
    ------
    RuntimeError
        If `config` does not install :class:`~pendlab_grader.preprocessors.SandboxedGrade`.
    """
    if not any(is_sandboxed(pp) for pp in autograde_pipeline(config)):
        raise RuntimeError(
            f"{course / 'nbgrader_config.py'} does not install the sandboxed pipeline "
            "(pendlab_grader.autograde.configure(c)); refusing to grade with student code "
            "in nbgrader's kernel"
        )


@contextlib.contextmanager
def inside(course: str | os.PathLike) -> Iterator[None]:
    """Run the block in `course`: nbgrader resolves a relative root and gradebook from there."""
    cwd = os.getcwd()
    os.chdir(course)
    try:
        yield
    finally:
        os.chdir(cwd)


def course_directory(course: Path, config):
    """nbgrader's ``CourseDirectory`` of `course`, with this environment's tools on PATH."""
    from nbgrader.coursedir import CourseDirectory

    # nbgrader runs `alembic` from PATH to open the gradebook: this environment's comes first.
    bin_dir = os.path.dirname(sys.executable)
    if bin_dir not in os.environ.get("PATH", "").split(os.pathsep):
        os.environ["PATH"] = bin_dir + os.pathsep + os.environ.get("PATH", "")
    with inside(course):
        coursedir = CourseDirectory(config=config)
        # The defaults are computed when first read: read them here, where a relative root
        # means the course.
        _ = coursedir.root, coursedir.db_url
    return coursedir


def submissions(
    course: Path, coursedir, assignments: list[str] | None, students: list[str] | None
) -> list[tuple[str, str]]:
    """(assignment, student) pairs found in the submitted directory, sorted by student."""
    submitted = course / coursedir.submitted_directory
    pairs: list[tuple[str, str]] = []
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


def recover_renamed(course: Path, coursedir, assignment: str, student: str) -> str:
    """Copy a lone notebook saved under another name to the name the assignment expects.

    Returns
    -------
    str
        What was done, for the instructor ("" if nothing was).
    """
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
