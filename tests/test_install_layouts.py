"""The child imports exactly the pendlab the grader imported, however pendlab is installed.

Three layouts, each a fresh environment whose third-party packages are this one's (a ``.pth``
line; pendlab itself is not among them) and each graded with ``python -m nbgrader autograde``
from a course directory, the solutions submitted:

- an editable install from another directory (setuptools' import finder, not on ``sys.path``);
- a regular install in ``site-packages``, as a wheel leaves it;
- a course directory holding its own copy of pendlab, next to an editable install of a *broken*
  copy elsewhere: the grader imports the course's (``-m`` puts the course first on the path),
  and so must the child — the broken one would fail every check.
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

MAPPING = {{"pendlab": {path!r}}}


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
    found = subprocess.run([python, "-c", "import pendlab"], capture_output=True, cwd=where)
    assert found.returncode != 0, "the fresh environment must not see this checkout's pendlab"
    return Path(purelib)


def editable(purelib: Path, package: Path) -> None:
    """What ``pip install -e`` with setuptools leaves: a finder mapping pendlab to `package`."""
    (purelib / "__editable___pendlab_test_finder.py").write_text(FINDER.format(path=str(package)))
    (purelib / "__editable__.pendlab-test.pth").write_text(
        "import __editable___pendlab_test_finder; __editable___pendlab_test_finder.install()\n"
    )


def wheel_install(purelib: Path) -> None:
    """What installing pendlab's wheel leaves in site-packages: the package and its dist-info."""
    shutil.copytree(
        ROOT / "pendlab", purelib / "pendlab", ignore=shutil.ignore_patterns("__pycache__")
    )
    info = purelib / "pendlab-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pendlab\nVersion: 0.1.0\n")
    (info / "INSTALLER").write_text("pip\n")
    (info / "RECORD").write_text("")


def copy_package(destination: Path, *, broken: bool = False) -> Path:
    package = destination / "pendlab"
    shutil.copytree(ROOT / "pendlab", package, ignore=shutil.ignore_patterns("__pycache__"))
    if broken:
        (package / "grading" / "sandbox" / "child.py").write_text(
            "raise SystemExit('this is not the pendlab the grader imported')\n"
        )
    return package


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
    editable(purelib, copy_package(tmp_path / "other-clone"))
    full_marks(copy_course(tmp_path / "course"), tmp_path / "env")


def test_a_regular_install_in_site_packages(tmp_path):
    purelib = environment(tmp_path / "env")
    wheel_install(purelib)
    full_marks(copy_course(tmp_path / "course"), tmp_path / "env")


def test_a_course_directory_with_its_own_copy(tmp_path):
    purelib = environment(tmp_path / "env")
    editable(purelib, copy_package(tmp_path / "other-clone", broken=True))
    course = copy_course(tmp_path / "course")
    copy_package(course)
    full_marks(course, tmp_path / "env")
