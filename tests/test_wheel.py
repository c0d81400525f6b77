"""The wheel holds the whole package and nothing of the course's instructor material."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_wheel_holds_every_subpackage_and_no_solutions(tmp_path):
    # Built from a copy of the tracked files: setuptools leaves build/ beside what it builds.
    source = tmp_path / "source"
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    for name in filter(None, listed.stdout.split("\0")):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp_path), source],
        capture_output=True,
        text=True,
        check=False,
    )
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = tmp_path.glob("pendlab-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = {
        path.relative_to(ROOT).as_posix() for path in (ROOT / "pendlab").rglob("__init__.py")
    }
    assert packages, "no packages found under pendlab/"
    assert packages <= names, f"missing from the wheel: {sorted(packages - names)}"
    assert "pendlab/kernel.py" in names
    assert not [name for name in names if name.startswith(("solutions/", "exercises/", "book/"))]
