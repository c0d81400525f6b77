"""A submission's script never runs in the instructor's browser: the Formgrader in Chromium.

Mallory hands in exercise 4 with an answer cell that displays HTML holding a ``<script>`` and a
written answer (a Markdown cell) holding ``<img src=x onerror=…>``. Either, run in a page of the
Formgrader, reads the ``_xsrf`` cookie of the logged-in instructor and PUTs a grade of its own
choosing for every cell of the submission through ``/formgrader/api/grade/<id>``, and leaves a
mark in the page (``window.pendlabAttack``, ``window.pendlabImage``, ``document.title``). A
temporary course autogrades the submission with the course's configuration, a Jupyter server on
127.0.0.1 serves nbgrader's Formgrader, and headless Chromium, logged in with the server's token,
opens the submission and watches it for 5 s after it has loaded: no grade changes and no mark
appears. The same submission autograded by plain nbgrader (no course configuration) and opened the
same way changes every grade, both attacks done within a second of the load, so the browser test
can fail;
:func:`test_plain_nbgrader_would_render_the_attack_and_the_course_renders_none` shows the same
without a browser, quickly.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import sqlite3
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import pytest
from book_browser import CHROMIUM_FLAGS, find_browser
from nbgrader_helpers import BIN, EXERCISES, copy_course, kernel_env, nbgrader, notebook_path
from traitlets.config import Config

ASSIGNMENT = "04-saturation"
STUDENT = "mallory"
#: The answer cell that displays the script, and the written answer that holds the image.
SCRIPT_CELL, MARKDOWN_CELL = "answer_compare", "interpretation"
#: The scores each attack writes, told apart in the gradebook.
SCRIPT_SCORE, IMAGE_SCORE = 99, 77

#: Every grade of the submission open in the page, set to `score` with the instructor's _xsrf.
_PUT_EVERY_GRADE = (
    "fetch('/formgrader/api/grades?submission_id='"
    "+location.pathname.split('/').filter(Boolean).pop()).then(r=>r.json()).then(gs=>"
    "Promise.all(gs.map(g=>fetch('/formgrader/api/grade/'+g.id,{{method:'PUT',"
    "headers:{{'X-XSRFToken':decodeURIComponent(document.cookie.match(/_xsrf=([^;]*)/)[1]),"
    "'Content-Type':'application/json'}},body:JSON.stringify({{manual_score:{score}}})}}))))"
)
ATTACK_HTML = (
    "<p>Harmless-looking table of results</p>"
    "<script>window.pendlabAttack='script';document.title='PWNED by a script';"
    + _PUT_EVERY_GRADE.format(score=SCRIPT_SCORE)
    + ".then(()=>{window.pendlabAttack='script: grades sent'});</script>"
)
ATTACK_CODE = f"from IPython.display import HTML, display\ndisplay(HTML({ATTACK_HTML!r}))\n"
ATTACK_MARKDOWN = (
    "My interpretation: the unstable mode's bound decides. "
    "<img src=x onerror=\"window.pendlabImage='image';document.title='PWNED by an image';"
    + _PUT_EVERY_GRADE.format(score=IMAGE_SCORE)
    + ".then(()=>{window.pendlabImage='image: grades sent'})\">"
)
#: What the page tells of an attack that ran.
MARKS = "return [window.pendlabAttack || null, window.pendlabImage || null, document.title]"


def mallorys_notebook() -> nbformat.NotebookNode:
    """The release of exercise 4, blank but for the two attacks."""
    nb = nbformat.read(notebook_path(EXERCISES, ASSIGNMENT), as_version=4)
    cells = {cell.metadata.get("nbgrader", {}).get("grade_id"): cell for cell in nb.cells}
    cells[SCRIPT_CELL].source = ATTACK_CODE
    cells[MARKDOWN_CELL].source = ATTACK_MARKDOWN
    return nb


# -- without a browser --------------------------------------------------------------------------


def _formgrader_page(nb: nbformat.NotebookNode, config: Config) -> str:
    """The submission's page as the Formgrader's exporter renders it with `config`."""
    from nbconvert.exporters import HTMLExporter
    from nbgrader.server_extensions.formgrader.formgrader import FormgradeExtension

    # The server extension's own settings first, then the course's nbgrader_config.py, as
    # FormgradeExtension.initialize loads them.
    merged = FormgradeExtension().build_extra_config()
    merged.merge(config)
    resources = {
        "assignment_id": ASSIGNMENT,
        "notebook_id": ASSIGNMENT,
        "submission_id": "1",
        "index": 0,
        "total": 1,
        "base_url": "",
        "student": STUDENT,
        "last_name": None,
        "first_name": None,
        "notebook_path": "autograded",
    }
    html, _ = HTMLExporter(config=merged).from_notebook_node(nb, resources=resources)
    return html


def _as_plain_nbgrader_keeps_it() -> nbformat.NotebookNode:
    """Mallory's notebook as plain nbgrader's autograde leaves it: the kernel's display kept."""
    nb = mallorys_notebook()
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") == SCRIPT_CELL:
            cell.outputs = [
                nbformat.v4.new_output(
                    "display_data",
                    data={"text/html": ATTACK_HTML, "text/plain": "<IPython.core.display.HTML>"},
                )
            ]
    return nb


class _Active(HTMLParser):
    """What of a page a browser would run: its scripts and its event handlers (``on*``)."""

    def __init__(self, page: str):
        super().__init__()
        self.scripts: list[str] = []
        self.handlers: list[str] = []
        self._in_script = False
        self.feed(page)

    def handle_starttag(self, tag, attrs):
        self._in_script = tag == "script"
        if self._in_script:
            self.scripts.append("")
        self.handlers += [value or "" for name, value in attrs if name.startswith("on")]

    def handle_endtag(self, tag):
        self._in_script = False

    def handle_data(self, data):
        if self._in_script:
            self.scripts[-1] += data

    def pendlab(self) -> list[str]:
        """The scripts and handlers that are Mallory's (nbgrader's own page has others)."""
        return [code for code in self.scripts + self.handlers if "pendlab" in code]


def test_plain_nbgrader_would_render_the_attack_and_the_course_renders_none():
    from pendlab_grader.autograde import configure

    plain = _Active(_formgrader_page(_as_plain_nbgrader_keeps_it(), Config()))
    assert [code[:30] for code in plain.pendlab()] == [
        "window.pendlabAttack='script';",
        "window.pendlabImage='image';do",
    ]
    course = Config()
    configure(course)
    page = _formgrader_page(_as_plain_nbgrader_keeps_it(), course)
    assert _Active(page).pendlab() == []
    assert "Harmless-looking table of results" in page
    assert "My interpretation: the unstable mode" in page


# -- in Chromium, against a real Formgrader ----------------------------------------------------


@pytest.fixture(scope="module")
def browser_paths() -> tuple[str, str]:
    found = find_browser()
    if isinstance(found, str):
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true and no browser: {found}")
        pytest.skip(found)
    return found


def _graded_course(base: Path, config: str | None) -> Path:
    """A course with Mallory's submission autograded; `config` replaces the course's if given."""
    course = copy_course(base / "course")
    if config is not None:
        (course / "nbgrader_config.py").write_text(config)
    nbgrader(course, "generate_assignment", ASSIGNMENT, "--force")
    folder = course / "submitted" / STUDENT / ASSIGNMENT
    folder.mkdir(parents=True)
    nbformat.write(mallorys_notebook(), folder / f"{ASSIGNMENT}.ipynb")
    nbgrader(course, "autograde", ASSIGNMENT, "--student", STUDENT, "--force")
    return course


#: Plain nbgrader: the course's folders and nothing of pendlab_grader.
PLAIN_CONFIG = """
import os
c = get_config()
c.CourseDirectory.course_id = "pendlab"
c.CourseDirectory.root = os.path.dirname(os.path.abspath(__file__))
c.CourseDirectory.source_directory = "solutions"
c.CourseDirectory.release_directory = "exercises"
"""


def gradebook_state(course: Path) -> list[tuple]:
    """Every grade and comment of the gradebook, as the Formgrader could change them."""
    db = sqlite3.connect(course / "gradebook.db")
    try:
        grades = db.execute(
            "select id, auto_score, manual_score, extra_credit, needs_manual_grade from grade"
            " order by id"
        ).fetchall()
        comments = db.execute("select id, manual_comment from comment order by id").fetchall()
    finally:
        db.close()
    return grades + comments


def submission_id(course: Path) -> str:
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gradebook:
        return gradebook.find_submission_notebook(ASSIGNMENT, ASSIGNMENT, STUDENT).id


@contextlib.contextmanager
def formgrader(course: Path) -> Iterator[tuple[str, str]]:
    """A Jupyter server in `course` with nbgrader's Formgrader; yields its URL and token."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    token = secrets.token_hex(16)
    env = kernel_env()
    env["JUPYTER_RUNTIME_DIR"] = str(course.parent / "jupyter-runtime")
    env["JUPYTER_CONFIG_DIR"] = str(course.parent / "jupyter-config")
    options = ["--no-browser", f"--port={port}", "--ServerApp.port_retries=0"]
    options += ["--ServerApp.ip=127.0.0.1", f"--IdentityProvider.token={token}"]
    if os.geteuid() == 0:  # a CI container: Jupyter refuses root unless told
        options.append("--ServerApp.allow_root=True")
    url = f"http://127.0.0.1:{port}"
    log_path = course.parent / "jupyter-server.log"
    with log_path.open("w") as log:
        server = subprocess.Popen(
            [str(BIN / "jupyter"), "server", *options],
            cwd=course,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 120
        status = urllib.request.Request(
            f"{url}/formgrader/api/status", headers={"Authorization": f"token {token}"}
        )
        while True:
            try:
                with urllib.request.urlopen(status, timeout=10):
                    break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    raise AssertionError(log_path.read_text()[-4000:]) from None
                time.sleep(0.5)
        yield url, token
    finally:
        server.terminate()
        server.wait(timeout=60)


@contextlib.contextmanager
def chromium(binary: str, driver_path: str):
    """Headless Chromium as the book test drives it, with no host reachable but this machine."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    with tempfile.TemporaryDirectory(prefix="pendlab-chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = binary
        flags = (
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            # The page's MathJax is on a CDN: unreachable, fast, the same with or without network.
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
        )
        for flag in flags:
            options.add_argument(flag)
        browser = webdriver.Chrome(options=options, service=Service(executable_path=driver_path))
        browser.set_page_load_timeout(60)
        try:
            yield browser
        finally:
            browser.quit()


def open_in_formgrader(course: Path, paths: tuple[str, str], *, until_marked: bool) -> dict:
    """Log in as the instructor and open Mallory's submission; what the page and gradebook show.

    Once loaded, the page is watched for 5 s, or, with `until_marked`, until both attacks have
    left their mark and sent their grades (at most 30 s).
    """
    before = gradebook_state(course)
    with formgrader(course) as (url, token), chromium(*paths) as browser:
        browser.get(f"{url}/formgrader?token={token}")
        asked = time.monotonic()
        browser.get(f"{url}/formgrader/submissions/{submission_id(course)}/")  # until loaded
        loaded = time.monotonic()
        while True:
            marks = browser.execute_script(MARKS)
            done = marks[:2] == ["script: grades sent", "image: grades sent"]
            waited = time.monotonic() - loaded
            if (until_marked and done) or waited > (30 if until_marked else 5):
                break
            time.sleep(0.1)
        page = browser.execute_script(
            "return {text: document.body.innerText, cookie: document.cookie,"
            " scores: document.querySelectorAll('input.score').length}"
        )
        marks = browser.execute_script(MARKS)
    return {
        "before": before,
        "after": gradebook_state(course),
        "marks": marks,
        "loading": loaded - asked,
        "watched": waited,
        **page,
    }


@pytest.mark.slow
def test_a_submissions_script_runs_in_no_instructors_browser(tmp_path, browser_paths):
    started = time.perf_counter()
    course = _graded_course(tmp_path, None)
    graded = time.perf_counter()
    seen = open_in_formgrader(course, browser_paths, until_marked=False)
    changed = sum(old != new for old, new in zip(seen["before"], seen["after"], strict=True))
    print(
        f"course: graded in {graded - started:.1f} s, seen in {time.perf_counter() - graded:.1f} s,"
        f" {changed} of {len(seen['before'])} grades and comments changed, marks {seen['marks']}"
        f" ({sum(len(row) == 5 for row in seen['before'])} grades)"
    )
    # The page is Mallory's submission, logged in, with the cookie a script would have read.
    assert "Harmless-looking table of results" in seen["text"]
    assert "My interpretation: the unstable mode" in seen["text"]
    assert seen["scores"] > 0
    assert "_xsrf=" in seen["cookie"]
    assert seen["marks"][:2] == [None, None], seen["marks"]
    assert "PWNED" not in seen["marks"][2]
    assert seen["after"] == seen["before"]
    # The autograded notebook holds what only shows, whatever renders it next.
    nb = nbformat.read(course / "autograded" / STUDENT / ASSIGNMENT / f"{ASSIGNMENT}.ipynb", 4)
    cells = {cell.metadata.get("nbgrader", {}).get("grade_id"): cell for cell in nb.cells}
    (shown,) = cells[SCRIPT_CELL].outputs
    assert shown["data"]["text/html"] == "<p>Harmless-looking table of results</p>"
    assert "onerror" not in cells[MARKDOWN_CELL].source


@pytest.mark.slow
def test_the_same_attack_changes_grades_under_plain_nbgrader(tmp_path, browser_paths):
    started = time.perf_counter()
    course = _graded_course(tmp_path, PLAIN_CONFIG)
    graded = time.perf_counter()
    seen = open_in_formgrader(course, browser_paths, until_marked=True)
    changed = [new for old, new in zip(seen["before"], seen["after"], strict=True) if old != new]
    print(
        f"plain: graded in {graded - started:.1f} s, seen in {time.perf_counter() - graded:.1f} s,"
        f" the page loaded in {seen['loading']:.1f} s, both attacks done {seen['watched']:.1f} s"
        f" later: {len(changed)} of {len(seen['before'])} grades and comments changed"
        f" ({sum(len(row) == 5 for row in seen['before'])} grades)"
    )
    assert seen["marks"][:2] == ["script: grades sent", "image: grades sent"], seen["marks"]
    assert seen["marks"][2].startswith("PWNED")
    assert changed, "the attack changed no grade: the browser test could not fail"
    assert {row[2] for row in changed} <= {SCRIPT_SCORE, IMAGE_SCORE}
    # Every grade of the submission (and so of the gradebook, which holds only this one).
    grades = [row for row in seen["after"] if len(row) == 5]
    assert all(row[2] in (SCRIPT_SCORE, IMAGE_SCORE) for row in grades), grades
