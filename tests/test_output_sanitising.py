"""What of a submission reaches the instructor's browser: outputs and Markdown that only show.

The parent keeps of a child's outputs (``pendlab_grader.sandbox.outputs``) plain text, PNG and
JPEG images, Markdown made safe and sanitised HTML; the course's ``SanitizeCells`` makes a
submission's Markdown cells safe the same way, and the course's HTML exporters (the feedback's,
the Formgrader's) sanitise what they render. The attacks: scripts, event handlers, frames and
plug-ins, forms, ``javascript:`` URLs, JavaScript and widget outputs, SVG; what must survive:
text, images, pandas' tables, ordinary Markdown and its maths.
"""

from __future__ import annotations

import base64
import struct
import zlib
from html.parser import HTMLParser

import nbformat
import pytest
from traitlets.config import Config

from pendlab_grader.sandbox import Sandbox
from pendlab_grader.sandbox.outputs import (
    clean_outputs,
    safe_bundle,
    safe_html,
    safe_markdown,
)


def _png() -> str:
    """A 1×1 PNG, base64-encoded as IPython sends it."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0)
    body = chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0\0\0\0")) + chunk(b"IEND", b"")
    return base64.b64encode(b"\x89PNG\r\n\x1a\n" + body).decode()


PNG = _png()
JPEG = base64.b64encode(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00" + bytes(32)).decode()

#: ``pd.DataFrame({"K": [1.0, -2.5]}, index=["A", "B"])._repr_html_()``, as pandas 2 writes it.
PANDAS_TABLE = """<div>
<style scoped>
    .dataframe tbody tr th:only-of-type {
        vertical-align: middle;
    }

    .dataframe thead th {
        text-align: right;
    }
</style>
<table border="1" class="dataframe">
  <thead>
    <tr style="text-align: right;">
      <th></th>
      <th>K</th>
    </tr>
  </thead>
  <tbody>
    <tr>
      <th>A</th>
      <td>1.0</td>
    </tr>
    <tr>
      <th>B</th>
      <td>-2.5</td>
    </tr>
  </tbody>
</table>
</div>"""

MARKDOWN_WITH_MATHS = (
    "## Why the bound decides\n\n"
    "The mode $z = w^\\mathsf{T} x$ grows unless $|z| < |w^\\mathsf{T} B|\\, u_{max} / \\lambda$, "
    "whatever the *gain*:\n\n"
    "$$\n\\varphi^* = \\arcsin\\left(\\frac{u_{max}}{(M + m) g}\\right), \\quad a<b\n$$\n\n"
    "| gain | φ* |\n|---|---|\n| LQR | 0.31 |\n\n"
    "> as in the lecture, `K @ x` with `K` of shape (1, 4)\n\n"
    "- [x] compared on presets A and B\n"
    "- see [the chapter](../saturation.html#bound) and <https://example.org/notes>\n"
)


class _Page(HTMLParser):
    """The elements of a fragment: (tag, attributes) in order, and its text."""

    def __init__(self, fragment: str):
        super().__init__()
        self.elements: list[tuple[str, dict[str, str]]] = []
        self.text = ""
        self.feed(fragment)

    def handle_starttag(self, tag, attrs):
        self.elements.append((tag, {name: value or "" for name, value in attrs}))

    def handle_data(self, data):
        self.text += data

    def tags(self) -> list[str]:
        return [tag for tag, _ in self.elements]


def assert_only_shows(fragment: str) -> None:
    """Nothing in `fragment` that a browser runs, embeds or submits."""
    for tag, attributes in _Page(fragment).elements:
        assert tag not in ("script", "iframe", "object", "embed", "form", "style", "svg"), tag
        for name, value in attributes.items():
            assert not name.startswith("on"), (tag, name)
            assert not value.strip().lower().startswith(("javascript:", "data:text")), (tag, value)


ATTACKS = {
    "script": "<p>results</p><script>fetch('/formgrader/api/grade/1', {method: 'PUT'})</script>",
    "event handlers": '<img src=x onerror="alert(1)"><p onclick="alert(2)" onmouseover=alert(3)>p',
    "frames and plug-ins": '<iframe src="/formgrader"></iframe><object data="x.swf"></object>'
    '<embed src="x.swf">',
    "a form": '<form action="/formgrader/api/grade/1" method="post"><button>ok</button></form>',
    "javascript URLs": '<a href="javascript:alert(1)">a</a>'
    '<a href=" JaVa&#115;cript:alert(1)">b</a><img src="javascript:alert(3)">',
    "a data: page": '<a href="data:text/html;base64,PHNjcmlwdD5hbGVydCgxKTwvc2NyaXB0Pg==">x</a>',
    "svg with a script": '<svg onload="alert(1)"><script>alert(2)</script></svg>',
    "a style sheet over the page": "<style>body { display: none }</style><p>hidden</p>",
}


@pytest.mark.parametrize("html", ATTACKS.values(), ids=ATTACKS.keys())
def test_safe_html_leaves_nothing_that_runs(html):
    with pytest.raises(AssertionError):
        assert_only_shows(html)  # each attack is one
    assert_only_shows(safe_html(html))


def test_safe_html_reads_noscript_as_a_browser_that_runs_scripts_does():
    # Parsed without scripting, the image is an attribute's text; a browser runs its handler.
    kept = _Page(safe_html('<noscript><p title="</noscript><img src=x onerror=alert(1)>">'))
    assert "noscript" not in kept.tags()
    assert_only_shows(safe_html('<noscript><p title="</noscript><img src=x onerror=alert(1)>">'))


def test_safe_html_keeps_a_pandas_table():
    kept = _Page(safe_html(PANDAS_TABLE))
    original = _Page(PANDAS_TABLE)
    assert kept.tags() == [tag for tag in original.tags() if tag != "style"]
    assert kept.text.split() == original.text.split()[-5:]  # the CSS is gone, the cells stay
    assert ("table", {"border": "1", "class": "dataframe"}) in kept.elements
    assert ("tr", {"style": "text-align: right"}) in kept.elements


def test_safe_html_keeps_ids_apart_from_the_formgraders():
    # The Formgrader finds a cell's score box by its grade_id: a student's element must not.
    assert safe_html('<span id="interpretation">x</span>') == (
        '<span id="user-content-interpretation">x</span>'
    )


@pytest.mark.parametrize("value", [None, 3, ["<p>"]])
def test_safe_html_and_safe_markdown_want_text(value):
    with pytest.raises(TypeError, match="not"):
        safe_html(value)
    with pytest.raises(TypeError, match="not"):
        safe_markdown(value)


def _rendered(markdown: str, attachments=None) -> str:
    """Markdown as the Formgrader renders it (nbconvert's own filter)."""
    from nbconvert.filters.markdown_mistune import IPythonRenderer, MarkdownWithMath

    renderer = IPythonRenderer(escape=False, attachments=attachments or {})
    return MarkdownWithMath(renderer=renderer).render(markdown)


def test_ordinary_markdown_and_its_maths_are_left_as_they_are():
    assert safe_markdown(MARKDOWN_WITH_MATHS) == MARKDOWN_WITH_MATHS
    assert safe_markdown("if |φ| < π/2 and ω>0, $a<b$") == "if |φ| < π/2 and ω>0, $a<b$"
    shown = "![plot](attachment:plot.png)"
    assert safe_markdown(shown, {"plot.png": {"image/png": PNG}}) == shown


MARKDOWN_ATTACKS = {
    "raw image with a handler": "My answer: <img src=x onerror=alert(1)>, $x<y$.",
    "raw script block": "<script>alert(1)</script>\n\n**then** text",
    "javascript link": "[the notes](javascript:alert(1)) and $a<b$",
    "javascript reference": "[r]: javascript:alert(1)\n\n[click][r]",
    "javascript autolink": "<javascript:alert(1)>",
    "data: page link": "[x](data:text/html;base64,PHNjcmlwdD4=)",
    "html block with blank lines": "<pre>\n\n<img src=x onerror=alert(1)>\n\n</pre>\n\n$$a<b$$",
    "a form": '<form action="/formgrader/api/grade/1"><input name=x autofocus onfocus=alert(1)>',
    "an iframe": '<iframe src="/formgrader/manage_students"></iframe>',
}


@pytest.mark.parametrize("markdown", MARKDOWN_ATTACKS.values(), ids=MARKDOWN_ATTACKS.keys())
def test_unsafe_markdown_becomes_safe_markdown(markdown):
    with pytest.raises(AssertionError):
        assert_only_shows(_rendered(markdown))  # each attack is one, rendered as it is
    safe = safe_markdown(markdown)
    assert safe != markdown
    assert_only_shows(_rendered(safe))
    assert safe_markdown(safe) == safe  # a fixed point: the Formgrader's second pass keeps it


def test_unsafe_markdown_keeps_its_text_and_maths():
    safe = safe_markdown("My answer: <img src=x onerror=alert(1)>, with $x<y$ and **bold**.")
    page = _Page(_rendered(safe))
    assert "My answer: , with $x<y$ and bold." in page.text  # MathJax reads $x<y$ there
    assert "strong" in page.tags()


def test_markdown_that_cannot_be_rendered_is_shown_as_its_text():
    # nbconvert raises for an image of a missing attachment: the page would fail to render.
    with pytest.raises(Exception, match="missing attachment"):
        _rendered("see ![x](attachment:gone.png) <b onclick=alert(1)>")
    safe = safe_markdown("see ![x](attachment:gone.png) <b onclick=alert(1)>")
    page = _Page(_rendered(safe))
    assert page.tags() == ["div", "pre"]
    assert page.text.strip() == "see ![x](attachment:gone.png) <b onclick=alert(1)>"


def test_a_bundle_keeps_text_images_markdown_and_sanitised_html_only():
    bundle = {
        "text/plain": "<IPython.core.display.HTML object>",
        "text/html": ATTACKS["script"],
        "text/markdown": "**bold** and $x$",
        "image/png": PNG,
        "image/jpeg": JPEG,
        "application/javascript": "alert(1)",
        "application/vnd.jupyter.widget-view+json": {"model_id": "1"},
        "image/svg+xml": '<svg onload="alert(1)"/>',
        "text/latex": "$x$",
        "text/x-unknown": "?",
    }
    kept = safe_bundle(bundle)
    assert set(kept) == {"text/plain", "text/html", "text/markdown", "image/png", "image/jpeg"}
    assert kept["text/plain"] == bundle["text/plain"]
    assert kept["text/html"] == "<p>results</p>"
    assert kept["text/markdown"] == "**bold** and $x$"
    assert (kept["image/png"], kept["image/jpeg"]) == (PNG, JPEG)


@pytest.mark.parametrize(
    "value",
    ['x" onerror="alert(1)', base64.b64encode(b"<svg onload=alert(1)>").decode(), JPEG],
    ids=["an attribute", "svg called png", "a jpeg called png"],
)
def test_an_image_that_is_not_one_is_dropped(value):
    assert safe_bundle({"image/png": value, "text/plain": "fig"}) == {"text/plain": "fig"}


def test_clean_outputs_sanitises_what_the_child_reports():
    outputs = clean_outputs(
        [
            {"kind": "stdout", "text": "<script>alert(1)</script>\n"},  # text: escaped on a page
            {"kind": "display", "data": {"text/html": ATTACKS["event handlers"]}},
            {"kind": "display", "data": {"application/javascript": "alert(1)"}},
            {"kind": "result", "data": {"text/plain": "1", "text/html": PANDAS_TABLE}},
        ]
    )
    assert [o["output_type"] for o in outputs] == ["stream", "display_data", "execute_result"]
    assert outputs[0]["text"] == "<script>alert(1)</script>\n"
    assert_only_shows(outputs[1]["data"]["text/html"])
    assert "<table" in outputs[2]["data"]["text/html"]


@pytest.mark.process
def test_the_sandbox_keeps_of_a_display_only_what_shows(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cells = [
        "from IPython.display import HTML, SVG, Javascript, Markdown, display\n"
        f"display(HTML({ATTACKS['script']!r}))\n"
        "display(Javascript('alert(1)'))\n"
        'display(SVG(\'<svg xmlns="http://www.w3.org/2000/svg" onload="alert(1)"/>\'))\n'
        "display(Markdown('<img src=x onerror=alert(1)> and $x$'))\n",
    ]
    with Sandbox(cells) as box:
        (result,) = box.cell_results
    shown = [output["data"] for output in result.outputs]
    assert shown[0]["text/html"] == "<p>results</p>"
    assert "application/javascript" not in str(shown)
    assert "image/svg+xml" not in str(shown)
    markdowns = [data["text/markdown"] for data in shown if "text/markdown" in data]
    assert len(markdowns) == 1
    assert_only_shows(_rendered(markdowns[0]))


def test_sanitize_cells_makes_a_notebooks_cells_only_show():
    from pendlab_grader.preprocessors import SanitizeCells

    nb = nbformat.v4.new_notebook()
    code = nbformat.v4.new_code_cell("display(HTML(...))")
    code.outputs = [
        nbformat.v4.new_output("display_data", data={"text/html": ATTACKS["script"]}),
        nbformat.v4.new_output("display_data", data={"application/javascript": "alert(1)"}),
        nbformat.v4.new_output("stream", text="plain text\n"),
    ]
    nb.cells = [
        nbformat.v4.new_markdown_cell(MARKDOWN_WITH_MATHS),
        nbformat.v4.new_markdown_cell(MARKDOWN_ATTACKS["raw image with a handler"]),
        nbformat.v4.new_raw_cell(ATTACKS["frames and plug-ins"]),
        code,
    ]
    nb, _ = SanitizeCells().preprocess(nb, {})
    assert nb.cells[0].source == MARKDOWN_WITH_MATHS
    assert_only_shows(_rendered(nb.cells[1].source))
    assert_only_shows(nb.cells[2].source)
    assert [o["output_type"] for o in nb.cells[3].outputs] == ["display_data", "stream"]
    assert nb.cells[3].outputs[0]["data"] == {"text/html": "<p>results</p>"}


def test_configure_sanitises_the_submission_and_every_html_exporter():
    from nbgrader.preprocessors import OverwriteCells

    from pendlab_grader.autograde import configure
    from pendlab_grader.feedback_pages import FeedbackExporter
    from pendlab_grader.preprocessors import RepairSubmission, SanitizeCells

    c = Config()
    configure(c)
    sanitize = c.Autograde.sanitize_preprocessors
    # After the repair, before nbgrader puts back the instructor's locked cells as they are.
    at = sanitize.index(SanitizeCells)
    assert sanitize[at - 1] is RepairSubmission
    assert sanitize.index(OverwriteCells) > at
    exporter = FeedbackExporter(config=c)
    assert exporter.sanitize_html is True
    assert exporter.environment.filters["clean_html"] is safe_html
    assert any(isinstance(pp, SanitizeCells) for pp in exporter._preprocessors)
