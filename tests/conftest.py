"""Fixtures the end-to-end tests share: the course graded once per test session."""

from __future__ import annotations

import fcntl
import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def graded_course(tmp_path_factory, worker_id) -> Path:
    """The course as the round trip grades it (:func:`graded_course.build`), made once.

    Under pytest-xdist the workers share one: the first to ask builds it while the others wait
    on a lock, so a session grades the class once however its test files are spread. Tests may
    add to it (a manual grade, feedback made again) but change no one else's result.
    """
    import graded_course

    if worker_id == "master":
        return graded_course.build(tmp_path_factory.mktemp("graded"))
    shared = tmp_path_factory.getbasetemp().parent / "graded-course"
    with open(shared.with_name("graded-course.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (shared / "built").exists():
            shutil.rmtree(shared, ignore_errors=True)  # what a build that failed left
            shared.mkdir()
            graded_course.build(shared)
            (shared / "built").touch()
    return shared / "course"
