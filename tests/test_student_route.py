"""The student's route, for real: the preface's three commands, then every notebook in that alone.

The wheel is built as ``make book`` builds it (:func:`pendlab.publishing.build_wheel`) and served
over HTTP under the path the book gives it, ``_static/wheels/``; the preface's commands for macOS
and Linux then run as written, with the local address in place of the published one: a fresh
virtual environment, one ``pip install "pendlab[student] @ <wheel>"``, ``jupyter lab``. In that
environment, which has pendlab from the wheel and nothing of the course's repository, every
solution notebook runs with all its self-checks passing and every released notebook fails only
where the student has to write something.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
import zipfile
from pathlib import Path

import jupytext
import nbformat
import pytest
from book_browser import serve
from nbgrader_helpers import (
    EXERCISES,
    ROOT,
    SOLUTIONS,
    cell_errors,
    nbgrader_cells,
    notebook_path,
    read,
)

from pendlab import publishing
from pendlab_grader import ASSIGNMENTS

pytestmark = pytest.mark.slow

#: What only the course's authors and instructors use: none of it is in a student's environment.
#: The grader above all: its checks and answers never reach a student.
INSTRUCTOR_TOOLS = (
    "pendlab_grader",
    "nbgrader",
    "sphinx",
    "jupyter_book",
    "pytest",
    "selenium",
    "ruff",
)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """A folder laid out as the built book's output, holding only the wheel."""
    site = tmp_path_factory.mktemp("site")
    publishing.build_wheel(ROOT, site / publishing.WHEEL_FOLDER)
    return site


@pytest.fixture(scope="module")
def wheel(site) -> Path:
    return site / publishing.WHEEL_FOLDER / publishing.wheel_name(ROOT)


def student_environment() -> dict[str, str]:
    """The environment of a student's terminal: nothing of the course's own .venv."""
    ours = str(Path(sys.executable).parent)
    env = {
        key: value
        for key, value in os.environ.items()
        if not key.startswith(("PYTHON", "VIRTUAL_ENV", "PIP_REQUIRE", "JUPYTER"))
    }
    path = [p for p in env.get("PATH", "").split(os.pathsep) if p and p != ours]
    env["PATH"] = os.pathsep.join(path)
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def student(tmp_path_factory, site) -> Path:
    """The student's folder after the preface's first two commands; the environment is in it."""
    folder = tmp_path_factory.mktemp("student")
    with serve(site) as base:
        url = f"{base}{publishing.WHEEL_FOLDER}/{publishing.wheel_name(ROOT)}"
        make, install, _ = publishing.student_commands(ROOT, "unix", url=url)
        for command in (make, install):
            done = subprocess.run(
                shlex.split(command),
                cwd=folder,
                env=student_environment(),
                capture_output=True,
                text=True,
                timeout=900,
                check=False,
            )
            assert done.returncode == 0, f"{command} failed:\n{done.stdout}\n{done.stderr[-3000:]}"
    return folder


def in_student_env(student: Path, *args: str, cwd: Path | None = None, timeout: int = 600):
    return subprocess.run(
        [str(student / "pendlab-env" / "bin" / args[0]), *args[1:]],
        cwd=cwd or student,
        env=student_environment(),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_the_wheel_holds_every_subpackage_and_nothing_instructor_only(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = {
        path.relative_to(ROOT).as_posix() for path in (ROOT / "pendlab").rglob("__init__.py")
    }
    assert packages, "no packages found under pendlab/"
    assert packages <= names, f"missing from the wheel: {sorted(packages - names)}"
    assert "pendlab/kernel.py" in names
    course_only = ("solutions/", "exercises/", "book/", "tests/", "scripts/", "bench/")
    assert not [name for name in names if name.startswith(course_only)]
    for private in ("nbgrader_config.py", ".pendlab-grading-secret", "gradebook.db"):
        assert not [name for name in names if name.endswith(private)], private
    assert not [name for name in names if "__pycache__" in name or name.endswith(".pyc")]
    with zipfile.ZipFile(wheel) as archive:
        for name in names:
            text = archive.read(name).decode("utf-8", errors="replace")
            assert "### BEGIN SOLUTION" not in text, f"{name} holds a solution"
            assert "### BEGIN HIDDEN TESTS" not in text, f"{name} holds hidden tests"


def test_the_student_environment_has_pendlab_from_the_wheel_and_no_instructor_tools(student):
    where = in_student_env(student, "python", "-c", "import pendlab; print(pendlab.__file__)")
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(student / "pendlab-env")
    for tool in INSTRUCTOR_TOOLS:
        found = in_student_env(student, "python", "-c", f"import {tool}")
        assert found.returncode != 0, f"{tool} is in a student's environment"


def test_the_third_command_starts_jupyter_lab(student):
    *_, start = publishing.student_commands(ROOT, "unix")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    # Jupyter refuses to start as root unless told it may; a student is not root.
    extra = ["--allow-root"] if os.geteuid() == 0 else []
    log = student / "jupyter-lab.log"
    with log.open("w") as output:
        server = subprocess.Popen(
            [*shlex.split(start), "--no-browser", f"--port={port}", "--ServerApp.token=", *extra],
            cwd=student,
            env=student_environment(),
            stdout=output,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/lab", timeout=5) as page:
                    assert page.status == 200
                    assert "JupyterLab" in page.read().decode("utf-8", errors="replace")
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    said = log.read_text(errors="replace")[-3000:]
                    raise AssertionError(f"jupyter lab did not start:\n{said}") from None
                time.sleep(0.5)
    finally:
        server.terminate()
        server.wait(timeout=30)


#: Run in the student's environment: execute each notebook of a list as Jupyter does, with that
#: environment's nbclient and kernel. One process for all of them: every start of a Jupyter tool
#: there imports jsonschema's format checkers again, seconds each.
RUNNER = """
import json, sys
import nbformat
from nbclient import NotebookClient

for path, allow_errors in json.loads(sys.argv[1]):
    nb = nbformat.read(path, as_version=4)
    folder = path.rsplit("/", 1)[0]
    client = NotebookClient(nb, timeout=300, kernel_name="python3", allow_errors=allow_errors,
                            resources={"metadata": {"path": folder}})
    try:
        client.execute()
    except Exception as error:  # the notebook's test reads what ran and says what failed
        print(f"{path}: {type(error).__name__}: {error}", file=sys.stderr)
    nbformat.write(nb, path)
"""


#: The chapters that compute with the grader, which a student's environment does not have, and
#: the sentence each says it with.
NEEDS_THE_GRADER = {
    "swinging_up": "in a student's environment its cells that compute with the design stop at that "
    "import",
}


def _chapters(course: Path) -> dict[str, Path]:
    """The book's pages with code, as notebooks in a copy of the course's layout: by name."""
    shutil.copytree(ROOT / "book", course / "book")
    shutil.copytree(ROOT / "exercises", course / "exercises")
    for name in ("_config.yml", "pyproject.toml"):  # the book's address and pendlab's version
        shutil.copy2(ROOT / name, course / name)
    chapters = {}
    for page in sorted((course / "book").rglob("*.md")):
        if "\njupytext:" not in page.read_text(encoding="utf-8")[:200]:
            continue  # a page of plain Markdown: the book does not execute it
        notebook = jupytext.read(page)
        if any(cell.cell_type == "code" for cell in notebook.cells):
            name = page.relative_to(course / "book").with_suffix("").as_posix()
            chapters[name] = page.with_suffix(".ipynb")
            nbformat.write(notebook, chapters[name])
    return chapters


@pytest.fixture(scope="module")
def executed(student, tmp_path_factory) -> dict[tuple[str, str], object]:
    """Every solution and blank release, and every chapter, run in the student's environment: by
    kind and id."""
    work = tmp_path_factory.mktemp("notebooks")
    runs, where = [], {}
    for name, path in _chapters(work / "course").items():
        runs.append((str(path), True))
        where["chapter", name] = path
    for kind, directory, allow_errors in (
        ("solution", SOLUTIONS, False),
        ("blank", EXERCISES, True),
    ):
        for assignment in ASSIGNMENTS:
            source = notebook_path(directory, assignment)
            folder = work / kind / assignment
            shutil.copytree(source.parent, folder)
            runs.append((str(folder / source.name), allow_errors))
            where[kind, assignment] = folder / source.name
    done = in_student_env(student, "python", "-c", RUNNER, json.dumps(runs), cwd=work, timeout=3600)
    assert done.returncode == 0, done.stderr[-4000:]
    return {key: read(path) for key, path in where.items()}


def test_every_chapter_runs_in_a_students_environment(executed):
    chapters = {name: nb for (kind, name), nb in executed.items() if kind == "chapter"}
    assert {"system", "saturation", "swinging_up", "exercises/04-saturation"} <= set(chapters)
    for name, nb in chapters.items():
        errors = cell_errors(nb)
        if name not in NEEDS_THE_GRADER:
            assert not errors, (name, [(ename, evalue) for _, ename, evalue in errors])
            continue
        # It stops where it first needs the grader, and says so.
        _, ename, evalue = errors[0]
        assert (ename, evalue) == ("ModuleNotFoundError", "No module named 'pendlab_grader'")
        text = " ".join(" ".join(c.source.split()) for c in nb.cells if c.cell_type == "markdown")
        assert NEEDS_THE_GRADER[name] in text, name


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_a_solution_runs_with_every_self_check_passing(executed, assignment):
    nb = executed["solution", assignment]
    assert not cell_errors(nb), [(ename, evalue) for _, ename, evalue in cell_errors(nb)]
    for cell in nbgrader_cells(nb, grade=True, solution=False):
        printed = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
        # The source cell runs the visible and the hidden check: each prints a tick.
        assert printed.count("✓") == 2, cell.source


def _role(cell) -> str:
    meta = cell.metadata.get("nbgrader", {})
    if meta.get("solution"):
        return "answer"
    if meta.get("grade"):
        return "test"
    return "set-up"


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_a_blank_release_fails_only_in_answers_and_self_checks(executed, assignment):
    nb = executed["blank", assignment]
    tests_failed = 0
    for cell, ename, evalue in cell_errors(nb):
        role = _role(cell)
        assert role != "set-up", f"a set-up cell failed: {ename}: {evalue}\n{cell.source}"
        if role == "answer":
            assert ename == "NotImplementedError", (ename, evalue)
        else:
            tests_failed += 1
            assert ename == "CheckFailed", (ename, evalue)
            assert "not written yet" in evalue or "does not define" in evalue, evalue
    assert tests_failed == len(nbgrader_cells(nb, grade=True, solution=False))
