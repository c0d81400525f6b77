"""Where the course is published and how pendlab is installed from there.

The student's whole route (the preface's commands, then every notebook) runs in
``test_student_route.py``; here, the install lines and the notebooks' set-up cell.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import types

import pytest
from nbgrader_helpers import EXERCISES, ROOT, SOLUTIONS, notebook_path

from pendlab import publishing
from pendlab_grader import ASSIGNMENTS, checks_for
from pendlab_grader.release import release, sync_notebook

URL = publishing.wheel_url(ROOT)


def test_the_wheel_is_served_under_the_books_address():
    address = publishing.book_address(ROOT)
    assert address.startswith("https://")
    assert address.endswith("/")
    wheel = f"pendlab-{publishing.version(ROOT)}-py3-none-any.whl"
    assert f"{address}_static/wheels/{wheel}" == URL
    assert publishing.requirement(ROOT) == f"pendlab[student] @ {URL}"
    assert publishing.requirement(ROOT, student=False) == f"pendlab @ {URL}"


@pytest.mark.parametrize(
    ("baseurl", "message"),
    [
        (None, "sets no html: baseurl:"),
        ("", "sets no html: baseurl:"),
        ("pendlab.github.io/pendlab", "must be an http"),
        ("ftp://example.org/book/", "must be an http"),
    ],
)
def test_a_missing_or_unusable_address_is_refused(tmp_path, baseurl, message):
    html = {} if baseurl is None else {"baseurl": baseurl}
    (tmp_path / "_config.yml").write_text(json.dumps({"html": html}))
    with pytest.raises(ValueError, match=message):
        publishing.wheel_url(tmp_path)


def test_a_folder_without_the_books_configuration_is_refused(tmp_path):
    with pytest.raises(ValueError, match="expected the course's top folder"):
        publishing.book_address(tmp_path)


def test_the_three_commands_for_each_system():
    assert publishing.student_commands(ROOT, "unix") == [
        "python3 -m venv pendlab-env",
        f'pendlab-env/bin/python -m pip install "pendlab[student] @ {URL}"',
        "pendlab-env/bin/jupyter lab",
    ]
    windows = publishing.student_commands(ROOT, "windows")
    assert windows[0] == "py -m venv pendlab-env"
    assert windows[2] == "pendlab-env\\Scripts\\jupyter lab"
    with pytest.raises(ValueError, match="'windows' or 'unix'"):
        publishing.student_commands(ROOT, "macos")


def run_setup_cell(monkeypatch, *, installed: bool, colab: bool) -> list[list[str]]:
    """Run the set-up cell's source as a kernel would; return the commands it ran."""
    ran: list[list[str]] = []
    find_spec = importlib.util.find_spec

    def hidden(name, package=None):
        return find_spec(name, package) if installed or name != "pendlab" else None

    monkeypatch.setattr(importlib.util, "find_spec", hidden)
    monkeypatch.setattr(subprocess, "run", lambda args, **kw: ran.append((args, kw)))
    if colab:
        monkeypatch.setitem(sys.modules, "google.colab", types.ModuleType("google.colab"))
    else:
        monkeypatch.delitem(sys.modules, "google.colab", raising=False)
    exec(publishing.setup_cell_source(ROOT), {"__name__": "__main__"})
    return ran


def test_the_set_up_cell_does_nothing_where_pendlab_is_installed(monkeypatch):
    # A student's environment, Binder and the grader: the cell neither installs nor fails.
    assert run_setup_cell(monkeypatch, installed=True, colab=False) == []
    assert run_setup_cell(monkeypatch, installed=True, colab=True) == []


def test_the_set_up_cell_installs_pendlab_quietly_on_colab(monkeypatch):
    ((args, options),) = run_setup_cell(monkeypatch, installed=False, colab=True)
    assert args == [sys.executable, "-m", "pip", "install", "--quiet", f"pendlab @ {URL}"]
    assert options == {"check": True}


def test_the_set_up_cell_says_what_to_install_elsewhere(monkeypatch):
    with pytest.raises(ModuleNotFoundError) as raised:
        run_setup_cell(monkeypatch, installed=False, colab=False)
    message = str(raised.value)
    assert f'pip install "pendlab[student] @ {URL}"' in message
    assert message.count(". ") == 0, "one sentence"


@pytest.mark.parametrize("directory", [SOLUTIONS, EXERCISES])
@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_every_notebooks_first_code_cell_is_the_set_up_cell(directory, assignment):
    cells = json.loads(notebook_path(directory, assignment).read_text(encoding="utf-8"))["cells"]
    first = next(cell for cell in cells if cell["cell_type"] == "code")
    assert first["metadata"]["nbgrader"]["grade_id"] == publishing.SETUP_CELL_ID
    assert first["metadata"]["nbgrader"]["locked"] is True
    assert "".join(first["source"]) == publishing.setup_cell_source(ROOT)


def _without_setup_cell(text: str) -> str:
    notebook = json.loads(text)
    notebook["cells"] = [c for c in notebook["cells"] if c.get("id") != publishing.SETUP_CELL_ID]
    return json.dumps(notebook, indent=1, ensure_ascii=False) + "\n"


def test_the_release_step_adds_a_missing_set_up_cell_as_it_is_committed():
    assignment = "02-state-feedback"
    committed = notebook_path(SOLUTIONS, assignment).read_text(encoding="utf-8")
    setup = publishing.setup_cell_source(ROOT)
    new, changes = sync_notebook(
        _without_setup_cell(committed), assignment, checks_for(assignment), setup=setup
    )
    assert new == committed
    assert changes == ["notebook: set-up cell 'install-pendlab' added before the first code cell"]


def test_moving_the_book_rewrites_the_set_up_cells(tmp_path):
    shutil.copytree(SOLUTIONS, tmp_path / "solutions")
    for name in ("_config.yml", "pyproject.toml"):
        shutil.copy2(ROOT / name, tmp_path / name)
    config = tmp_path / "_config.yml"
    config.write_text(
        config.read_text().replace(publishing.book_address(ROOT), "https://course.example.org/")
    )
    changes = release(tmp_path)
    assert len(changes) == len(ASSIGNMENTS)
    source = notebook_path(tmp_path / "solutions", "05-observer").read_text(encoding="utf-8")
    assert "https://course.example.org/_static/wheels/pendlab-" in source
    assert release(tmp_path) == []
