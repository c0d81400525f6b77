"""The child imports exactly the pendlab the grader imported, however pendlab is installed, and
of the grader only its sandbox, however the grader is installed.

Three layouts, each a fresh environment whose third-party packages are this one's (a ``.pth``
line; neither pendlab nor the grader is among them) and each graded with
``python -m nbgrader autograde`` from a course directory, the solutions submitted:

- editable installs of both from another directory (setuptools' import finders, not on
  ``sys.path``);
- regular installs of both in ``site-packages``, as wheels leave them: the grader's package
  lies in the environment the child is given, and must be hidden there;
- a course directory holding its own copy of pendlab, next to an editable install of a *broken*
  copy elsewhere: the grader imports the course's (``-m`` puts the course first on the path),
  and so must the child — the broken one would fail every check.

A child that could import any of the grader but its sandbox would make the sandbox refuse to
start (:mod:`pendlab_grader.sandbox.confine`), so full marks also say it could not.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import nbformat
import pytest
from nbgrader_helpers import ROOT, copy_course
from test_secret_draws import solution_notebook

pytestmark = pytest.mark.slow

ASSIGNMENT = "02-state-feedback"
SITE = Path(sysconfig.get_paths()["purelib"])

FINDER = """
import sys
from importlib.machinery import PathFinder

MAPPING = {mapping!r}


class _Finder:
    @classmethod
    def find_spec(cls, fullname, path=None, target=None):
        if fullname in MAPPING:
            parent = MAPPING[fullname].rsplit("/", 1)[0]
            return PathFinder.find_spec(fullname, [parent])
        return None


def install():
    sys.meta_path.append(_Finder)
"""


def environment(where: Path) -> Path:
    """A fresh environment with this one's third-party packages and no pendlab."""
    base = os.path.realpath(getattr(sys, "_base_executable", sys.executable))
    subprocess.run([base, "-m", "venv", "--without-pip", str(where)], check=True)
    python = where / "bin" / "python"
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    (Path(purelib) / "_course_packages.pth").write_text(f"{SITE}\n")
    for package in SOURCES:
        found = subprocess.run([python, "-c", f"import {package}"], capture_output=True, cwd=where)
        assert found.returncode != 0, (
            f"the fresh environment must not see this checkout's {package}"
        )
    return Path(purelib)


#: Where each distribution's package lives in the checkout, and its name on an index.
SOURCES = {"pendlab": ROOT / "pendlab", "pendlab_grader": ROOT / "grader" / "pendlab_grader"}
DISTRIBUTIONS = {"pendlab": "pendlab", "pendlab_grader": "pendlab-grader"}


def editable(purelib: Path, packages: dict[str, Path], name: str = "test") -> None:
    """What ``pip install -e`` with setuptools leaves: a finder mapping each package name to
    its directory in `packages`."""
    mapping = {package: str(path) for package, path in packages.items()}
    (purelib / f"__editable___{name}_finder.py").write_text(FINDER.format(mapping=mapping))
    (purelib / f"__editable__.{name}.pth").write_text(
        f"import __editable___{name}_finder; __editable___{name}_finder.install()\n"
    )


def wheel_install(purelib: Path, package: str) -> None:
    """What installing a wheel leaves in site-packages: the package and its dist-info."""
    shutil.copytree(
        SOURCES[package], purelib / package, ignore=shutil.ignore_patterns("__pycache__")
    )
    info = purelib / f"{package}-0.1.0.dist-info"
    info.mkdir()
    metadata = f"Metadata-Version: 2.1\nName: {DISTRIBUTIONS[package]}\nVersion: 0.1.0\n"
    (info / "METADATA").write_text(metadata)
    (info / "INSTALLER").write_text("pip\n")
    (info / "RECORD").write_text("")


def copy_package(destination: Path, package: str = "pendlab", *, broken: bool = False) -> Path:
    copy = destination / package
    shutil.copytree(SOURCES[package], copy, ignore=shutil.ignore_patterns("__pycache__"))
    if broken:
        (copy / "__init__.py").write_text(
            "raise SystemExit('this is not the pendlab the grader imported')\n"
        )
    return copy


def full_marks(course: Path, venv: Path) -> None:
    env = {
        "PATH": f"{venv / 'bin'}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}/usr/bin:/bin",
        "HOME": str(course),
        "LANG": "C.UTF-8",
        "PENDLAB_GRADING_SECRET": "a-secret-for-the-install-layout-tests",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
    }
    python = str(venv / "bin" / "python")
    for args in (
        ["generate_assignment", ASSIGNMENT, "--force"],
        ["autograde", ASSIGNMENT, "--student", "student", "--force"],
    ):
        if args[0] == "autograde":
            folder = course / "submitted" / "student" / ASSIGNMENT
            folder.mkdir(parents=True, exist_ok=True)
            nbformat.write(solution_notebook(ASSIGNMENT), folder / f"{ASSIGNMENT}.ipynb")
        done = subprocess.run(
            [python, "-m", "nbgrader", *args],
            cwd=course,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-5000:]
        assert "SandboxUnavailable" not in done.stderr, done.stderr[-5000:]
    graded = nbformat.read(
        course / "autograded" / "student" / ASSIGNMENT / f"{ASSIGNMENT}.ipynb", 4
    )
    verdicts = [
        cell.outputs[0].get("text", "") if cell.outputs else ""
        for cell in graded.cells
        if cell.cell_type == "code"
        and cell.metadata.get("nbgrader", {}).get("grade")
        and not cell.metadata["nbgrader"].get("solution")
    ]
    assert verdicts
    assert all(text.startswith("✓") for text in verdicts), verdicts


def test_an_editable_install_from_another_directory(tmp_path):
    purelib = environment(tmp_path / "env")
    clone = tmp_path / "other-clone"
    editable(purelib, {"pendlab": copy_package(clone)})
    editable(
        purelib, {"pendlab_grader": copy_package(clone / "grader", "pendlab_grader")}, "grader"
    )
    full_marks(copy_course(tmp_path / "course"), tmp_path / "env")


def test_a_regular_install_in_site_packages(tmp_path):
    purelib = environment(tmp_path / "env")
    wheel_install(purelib, "pendlab")
    wheel_install(purelib, "pendlab_grader")
    full_marks(copy_course(tmp_path / "course"), tmp_path / "env")


def test_a_course_directory_with_its_own_copy(tmp_path):
    purelib = environment(tmp_path / "env")
    editable(purelib, {"pendlab": copy_package(tmp_path / "other-clone", broken=True)})
    wheel_install(purelib, "pendlab_grader")
    course = copy_course(tmp_path / "course")
    copy_package(course)
    full_marks(course, tmp_path / "env")
