"""The book builds strictly and every page works in a real browser (headless Chromium).

The build is `make book`'s command, into the repository's own ``_build`` so that the execution
cache is shared with `make book`. Then every page of the table of contents is loaded from a local
web server and inspected after MathJax has typeset it: the mathematics is rendered, every image
and animation has loaded, no cell shows an error, and every internal link points at a file and an
anchor that exist.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

import pytest
import yaml
from book_browser import (
    BOOK,
    BUILD_ARGS,
    HTML,
    INSPECT_PAGE,
    ROOT,
    WAIT_FOR_MATHJAX,
    anchors,
    chromium,
    find_browser,
    serve,
    source_pages,
    toc_pages,
)

from pendlab import publishing


def test_every_page_is_in_the_table_of_contents():
    pages = toc_pages()
    assert len(pages) == len(set(pages)), "a page appears twice in book/_toc.yml"
    assert sorted(pages) == source_pages()


@pytest.fixture(scope="module")
def built_book() -> Path:
    jupyter_book = Path(sys.executable).parent / "jupyter-book"
    # make book's command, plus --all: Sphinx keeps the warnings of pages it does not re-read, so
    # an incremental build after a failed one would pass. The execution cache is still used.
    result = subprocess.run(
        [str(jupyter_book), *BUILD_ARGS, "--all"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
        timeout=900,
    )
    log = result.stdout + result.stderr
    assert result.returncode == 0, f"the strict book build failed:\n{log[-6000:]}"
    return HTML


@pytest.fixture(scope="module")
def browser():
    found = find_browser()
    if isinstance(found, str):
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true and no browser: {found}")
        pytest.skip(found)
    with chromium(*found) as driver:
        yield driver


@pytest.fixture(scope="module")
def pages_in_browser(built_book, browser):
    """Each page of the toc, loaded in Chromium and inspected: {page: report}."""
    reports = {}
    with serve(built_book) as base:
        for page in toc_pages():
            assert (built_book / f"{page}.html").is_file(), f"{page}.html was not built"
            browser.get(f"{base}{page}.html")
            mathjax = browser.execute_async_script(WAIT_FOR_MATHJAX)
            report = browser.execute_script(INSPECT_PAGE)
            report["mathjax"] = mathjax
            report["base"] = base
            reports[page] = report
    return reports


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_renders_its_mathematics(pages_in_browser, page):
    report = pages_in_browser[page]
    if report["math"] == 0:
        assert report["mjx"] == 0
        return
    assert report["mathjax"] == "typeset", f"MathJax did not run: {report['mathjax']}"
    assert report["rendered"] == report["math"], (
        f"{report['math'] - report['rendered']} of {report['math']} formulas were not typeset"
    )
    assert not report["mathErrors"], f"TeX errors: {report['mathErrors']}"


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_shows_no_untypeset_tex(pages_in_browser, page):
    leaks = pages_in_browser[page]["texLeaks"]
    assert not leaks, f"visible TeX that MathJax did not typeset: {leaks}"


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_images_and_animations_load(pages_in_browser, page):
    report = pages_in_browser[page]
    broken = [image["src"][:120] for image in report["images"] if not image["loaded"]]
    assert not broken, f"images that did not load: {broken}"
    for animation in report["animations"]:
        assert animation["loaded"], "an animation's first frame did not load"
        assert animation["frames"] > 1, "an animation has no frames"


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_shows_no_error(pages_in_browser, page):
    report = pages_in_browser[page]
    assert not report["errors"], f"error output on the page: {report['errors']}"
    assert "Traceback (most recent call last)" not in report["text"]


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_internal_links_resolve(pages_in_browser, page):
    report = pages_in_browser[page]
    base = report["base"]
    dangling = []
    for link in report["links"]:
        if not link.startswith(base):
            continue
        parts = urlsplit(link)
        target = HTML / unquote(parts.path.lstrip("/"))
        if target.is_dir():
            target = target / "index.html"
        if not target.is_file() or (
            parts.fragment
            and target.suffix == ".html"
            and unquote(parts.fragment) not in anchors(target)
        ):
            dangling.append(link)
    assert not dangling, f"internal links to nothing: {dangling}"


@pytest.mark.slow
def test_book_has_animations_that_play_without_a_kernel(pages_in_browser):
    animated = [page for page, report in pages_in_browser.items() if report["animations"]]
    assert animated, "no page of the book embeds an animation"


@pytest.mark.slow
def test_make_pdf_typesets_the_book_numbered_as_the_html_book(built_book):
    missing = [tool for tool in ("xelatex", "latexmk") if shutil.which(tool) is None]
    if missing:
        reason = (
            f"make pdf needs {' and '.join(missing)}: apt-get install texlive-xetex latexmk "
            "texlive-latex-extra texlive-fonts-recommended fonts-freefont-otf fonts-dejavu-core "
            "lmodern"
        )
        if os.environ.get("CI") == "true":  # .ci/run installs them: CI must typeset the book
            pytest.fail(reason)
        pytest.skip(reason)
    jupyter_book = Path(sys.executable).parent / "jupyter-book"
    result = subprocess.run(
        [str(jupyter_book), *BUILD_ARGS, "--builder", "pdflatex"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
        timeout=900,
    )
    assert result.returncode == 0, (result.stdout + result.stderr)[-6000:]
    latex = ROOT / "_build" / "latex"
    assert (latex / "pendlab.pdf").read_bytes()[:5] == b"%PDF-"
    log = (latex / "pendlab.log").read_text(encoding="utf-8", errors="replace")
    assert "Missing character" not in log, "a glyph of the text is missing from the PDF's fonts"
    assert "There were undefined references" not in log, "the PDF has unresolved references"
    # The chapters are numbered as in the HTML book's navigation; the PDF starts with the
    # sections of the landing page, which the navigation does not list.
    toc = (latex / "pendlab.toc").read_text(encoding="utf-8", errors="replace")
    chapters = r"\\contentsline \{chapter\}\{(?:\\numberline \{(\w+)\})?.*\{chapter\*?\.\d+\}%"
    in_pdf = [number or None for number in re.findall(chapters, toc)]
    in_html = html_chapter_numbers(built_book)
    assert len(in_pdf) > len(in_html), (in_pdf, in_html)
    assert in_pdf[-len(in_html) :] == in_html, (in_pdf, in_html)
    assert not any(in_pdf[: -len(in_html)]), "the landing page's sections are not numbered"


def html_chapter_numbers(built_book: Path) -> list[str | None]:
    """The number of each chapter in the HTML book's navigation, None where it has none."""
    nav = (built_book / "intro.html").read_text(encoding="utf-8")
    titles = re.findall(
        r'<li class="toctree-l1[^"]*"><a class="reference internal" href="[^"]*">([^<]*)</a>', nav
    )
    assert titles, "no chapter in the HTML book's navigation"
    return [(re.match(r"(\w+)\. ", title) or [None, None])[1] for title in titles]


def test_the_book_folder_has_the_offline_mathjax():
    assert (BOOK / "_static" / "mathjax" / "tex-chtml-full.js").is_file()


EXERCISE_PAGES = [page for page in toc_pages() if page.startswith("exercises/0")]


def course_repository() -> str:
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    return config["repository"]["url"].rstrip("/")


@pytest.mark.slow
@pytest.mark.parametrize("page", EXERCISE_PAGES)
def test_exercise_page_launch_links_carry_their_query_once_escaped(pages_in_browser, page):
    notebook = f"{page.split('/')[-1]}.ipynb"
    links = [
        link
        for link in pages_in_browser[page]["links"]
        if link.endswith(notebook) or notebook in unquote(urlsplit(link).query)
    ]
    hub = [link for link in links if "/hub/user-redirect/git-pull" in link]
    binder = [link for link in links if "/v2/gh/" in link]
    assert hub, f"no JupyterHub link to {notebook}: {links}"
    assert binder, f"no Binder link to {notebook}: {links}"
    for link in hub:
        query = parse_qs(urlsplit(link).query, strict_parsing=True)
        assert sorted(query) == ["branch", "repo", "urlpath"], f"{link}: keys {sorted(query)}"
        assert query["repo"] == [course_repository()]
        assert query["urlpath"][0].endswith(f"exercises/{page.split('/')[-1]}/{notebook}")
    for link in binder:
        query = parse_qs(urlsplit(link).query, strict_parsing=True)
        assert sorted(query) == ["urlpath"], f"{link}: keys {sorted(query)}"


@pytest.mark.slow
@pytest.mark.parametrize("page", EXERCISE_PAGES)
def test_exercise_page_installs_pendlab_from_the_wheel_the_book_serves(pages_in_browser, page):
    line = f'pip install "{publishing.requirement(ROOT)}"'
    assert line in pages_in_browser[page]["text"], f"{page} does not show {line}"


@pytest.mark.slow
def test_preface_gives_the_three_commands_for_each_system(pages_in_browser):
    text = pages_in_browser["preface"]["text"]
    for system in ("windows", "unix"):
        for command in publishing.student_commands(ROOT, system):
            assert command in text, f"the preface does not show {command}"


@pytest.mark.slow
def test_the_built_book_serves_the_wheel_its_install_lines_name(built_book):
    # The install lines name <html.baseurl>/_static/wheels/<wheel>: the same path in the output.
    address = publishing.book_address(ROOT)
    relative = publishing.wheel_url(ROOT).removeprefix(address)
    wheel = built_book / relative
    assert wheel.is_file(), f"{relative} is not in the built book"
    names = zipfile.ZipFile(wheel).namelist()
    assert "pendlab/__init__.py" in names
    assert "pendlab/selfcheck/__init__.py" in names
    # The grader is its own distribution, never served (tests/test_served_wheel.py looks deeper).
    assert not [name for name in names if name.startswith("pendlab_grader/")]


@pytest.mark.slow
@pytest.mark.parametrize("page", toc_pages())
def test_page_hub_links_have_nbgitpullers_query_keys(pages_in_browser, page):
    # The header's launch button and the exercise pages' links alike: a doubly escaped "&"
    # would reach nbgitpuller as the key "amp;urlpath".
    for link in pages_in_browser[page]["links"]:
        if "/git-pull?" in link:
            query = parse_qs(urlsplit(link).query, strict_parsing=True)
            assert sorted(query) == ["branch", "repo", "urlpath"], f"{link}: keys {sorted(query)}"


@pytest.mark.slow
def test_no_colab_link_points_at_a_page_source(pages_in_browser):
    # Colab opens .ipynb files only; the chapters' sources are MyST Markdown.
    bad = [
        link
        for report in pages_in_browser.values()
        for link in report["links"]
        if "colab.research.google.com" in link and not urlsplit(link).path.endswith(".ipynb")
    ]
    assert not bad, f"Colab links to something Colab cannot open: {sorted(set(bad))[:5]}"
