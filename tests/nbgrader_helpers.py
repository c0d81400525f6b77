"""Helpers for the tests of the exercise notebooks: reading cells, running kernels and nbgrader."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"
EXERCISES = ROOT / "exercises"
#: nbgrader starts alembic and the kernel from PATH, so this environment's bin must come first.
BIN = Path(sys.executable).parent


def notebook_path(directory: Path, assignment: str) -> Path:
    """The notebook of an assignment in a source or release directory."""
    return directory / assignment / f"{assignment}.ipynb"


def nbgrader_cells(nb, **flags):
    """The cells of `nb` whose nbgrader metadata has all of `flags` (e.g. grade=True)."""
    cells = []
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        if meta and all(meta.get(key, False) == value for key, value in flags.items()):
            cells.append(cell)
    return cells


def autograded_tests(nb) -> dict[str, float]:
    """grade_id → points of the autograded test cells (code cells with grade and no solution)."""
    return {
        cell.metadata.nbgrader["grade_id"]: float(cell.metadata.nbgrader["points"])
        for cell in nbgrader_cells(nb, grade=True, solution=False)
        if cell.cell_type == "code"
    }


def kernel_env() -> dict[str, str]:
    """The environment for kernels and nbgrader: this interpreter's bin first on PATH."""
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"
    env.setdefault("MPLBACKEND", "Agg")
    return env


def execute(nb, cwd: Path, *, timeout: int = 120, allow_errors: bool = False):
    """Run a notebook in a fresh kernel; return it with outputs and the wall-clock time."""
    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        allow_errors=allow_errors,
        resources={"metadata": {"path": str(cwd)}},
    )
    start = time.perf_counter()
    client.execute(env=kernel_env())
    return nb, time.perf_counter() - start


def cell_errors(nb) -> list[tuple[object, str, str]]:
    """(cell, ename, evalue) for every cell of an executed notebook that raised."""
    errors = []
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            if output.get("output_type") == "error":
                errors.append((cell, output["ename"], output["evalue"]))
    return errors


def copy_course(destination: Path) -> Path:
    """A copy of the course (config, sources, releases) in `destination`, for nbgrader to use."""
    destination.mkdir(parents=True, exist_ok=True)
    shutil.copy2(ROOT / "nbgrader_config.py", destination / "nbgrader_config.py")
    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, destination / name)
    return destination


def nbgrader(course: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``nbgrader *args`` in the course directory with this environment's bin on PATH."""
    result = subprocess.run(
        [str(BIN / "nbgrader"), *args],
        cwd=course,
        env=kernel_env(),
        capture_output=True,
        text=True,
        timeout=900,
    )
    if check and result.returncode != 0:
        raise AssertionError(
            f"nbgrader {' '.join(args)} failed ({result.returncode}):\n{result.stdout}\n"
            f"{result.stderr[-4000:]}"
        )
    return result


def read(path: Path):
    """Read a notebook as nbformat version 4."""
    return nbformat.read(path, as_version=4)
