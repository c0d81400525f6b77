"""Helpers of the book test: the table of contents, a local web server, headless Chromium.

The built book is served over HTTP on 127.0.0.1 (a browser treats ``file://`` pages differently,
and the book will be served, not opened from disk), and each page is inspected in Chromium through
Selenium after MathJax has finished typesetting it.
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import shutil
import tempfile
import threading
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "book"
HTML = ROOT / "_build" / "html"

#: The command of ``make book``: book/ is the source folder, warnings are errors.
BUILD_ARGS = (
    "build",
    "book",
    "--config",
    "_config.yml",
    "--path-output",
    ".",
    "--warningiserror",
    "--nitpick",
    "--keep-going",
)

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,1024",
)

HOW_TO_INSTALL = (
    "the book's browser test needs Debian's chromium and chromium-driver "
    "(apt-get install chromium chromium-driver) and selenium (pip install -e '.[test]')"
)


def toc_pages(toc: Path = BOOK / "_toc.yml") -> list[str]:
    """Return the documents of the table of contents, root first, without suffixes."""
    data = yaml.safe_load(toc.read_text(encoding="utf-8"))
    pages = [data["root"]]

    def walk(entries):
        for entry in entries or ():
            if "file" in entry:
                pages.append(entry["file"])
            walk(entry.get("sections"))
            walk(entry.get("chapters"))

    for part in data.get("parts", ()):
        walk(part.get("chapters"))
    walk(data.get("chapters"))
    return [str(Path(page).with_suffix("")) for page in pages]


def source_pages() -> list[str]:
    """Every MyST page under book/ (static files aside), relative and without the suffix."""
    return sorted(
        str(path.relative_to(BOOK).with_suffix(""))
        for path in BOOK.rglob("*.md")
        if "_static" not in path.relative_to(BOOK).parts
    )


class _IdCollector(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("id", "name") and value:
                self.ids.add(value)


@functools.cache
def anchors(html_file: Path) -> frozenset[str]:
    """The ids (and ``name`` attributes) a built page defines, the targets of ``#fragment``."""
    collector = _IdCollector()
    collector.feed(html_file.read_text(encoding="utf-8"))
    return frozenset(collector.ids)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):
        pass


@contextlib.contextmanager
def serve(directory: Path) -> Iterator[str]:
    """Serve `directory` on 127.0.0.1 in a thread; yield its base URL."""
    handler = functools.partial(_QuietHandler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def find_browser() -> tuple[str, str] | str:
    """Return (chromium, chromedriver) paths, or a message saying what is missing."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed: " + HOW_TO_INSTALL
    chromium = os.environ.get("CHROMIUM") or shutil.which("chromium")
    driver = os.environ.get("CHROMEDRIVER") or shutil.which("chromedriver")
    if not chromium or not driver:
        return "chromium or chromedriver not found: " + HOW_TO_INSTALL
    return chromium, driver


@contextlib.contextmanager
def chromium(binary: str, driver_path: str):
    """A headless Chromium under Selenium, with a fresh profile that is removed afterwards."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    with tempfile.TemporaryDirectory(prefix="pendlab-chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = binary
        for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
            options.add_argument(flag)
        browser = webdriver.Chrome(options=options, service=Service(executable_path=driver_path))
        browser.set_page_load_timeout(60)
        browser.set_script_timeout(60)
        try:
            yield browser
        finally:
            browser.quit()


#: Waits for MathJax 3 to finish typesetting; answers "none" on a page without MathJax.
WAIT_FOR_MATHJAX = """
const done = arguments[arguments.length - 1];
if (!window.MathJax || !window.MathJax.startup || !window.MathJax.startup.promise) {
    done(document.querySelector('script[src*="mathjax"]') ? "not started" : "none");
} else {
    window.MathJax.startup.promise.then(() => done("typeset"), (e) => done("failed: " + e));
}
"""

#: Everything the test asserts about one page, collected in the page itself.
INSPECT_PAGE = """
const math = Array.from(document.querySelectorAll("div.math, span.math"));
const images = Array.from(document.images).map((img) => ({
    src: img.currentSrc || img.src, loaded: img.complete && img.naturalWidth > 0}));
const animations = Array.from(document.querySelectorAll("div.animation")).map((div) => {
    const img = div.querySelector("img");
    const slider = div.querySelector("input[type=range]");
    return {loaded: !!img && img.complete && img.naturalWidth > 0,
            frames: slider ? Number(slider.max) + 1 : 0};
});
const errors = Array.from(document.querySelectorAll(
    ".cell_output .output.error, .cell_output .output.traceback, .cell_output .output.stderr, "
    + ".system-message, .problematic")).map((el) => el.innerText.slice(0, 300));
// TeX that MathJax left as text: a visible text node outside typeset math and code showing a
// delimiter or environment, as an output's own "$$...$$" that the book's MathJax never reads.
const texLeaks = [];
const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const text = node.textContent;
    if (!text.includes("$$") && !text.includes("\\begin{")) continue;
    const parent = node.parentElement;
    if (!parent || parent.closest("mjx-container, script, style, pre, code, textarea, noscript")) {
        continue;
    }
    if (parent.checkVisibility && !parent.checkVisibility()) continue;
    texLeaks.push(text.trim().slice(0, 200));
}
return {
    texLeaks: texLeaks,
    math: math.length,
    rendered: math.filter((el) => el.querySelector("mjx-container")).length,
    mathErrors: Array.from(document.querySelectorAll("mjx-merror")).map((e) => e.textContent),
    mjx: document.querySelectorAll("mjx-container").length,
    images: images,
    animations: animations,
    errors: errors,
    text: document.body.innerText,
    links: Array.from(document.querySelectorAll("a[href]")).map((a) => a.href),
};
"""
