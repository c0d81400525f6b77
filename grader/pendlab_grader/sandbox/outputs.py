"""What the parent keeps of a cell's outputs and errors as the child reports them.

The child's replies are untrusted: only known kinds of output with string values survive, each
within its size, and an error keeps a name, a message and a traceback of bounded length.

What survives is shown in an instructor's browser, logged in to the Formgrader, so it must only
*show*: text; PNG and JPEG images whose data really is the base64 of one; Markdown as
:func:`safe_markdown` leaves it; HTML as :func:`safe_html` leaves it, without scripts, event
handlers, frames, plug-ins, forms, style sheets or ``javascript:`` URLs. SVG (which can hold
scripts), LaTeX, JavaScript, widgets and every other MIME type are dropped.
"""

from __future__ import annotations

import base64
import binascii
import functools
import html as html_text
from collections.abc import Mapping
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any

from .codec import MAX_OUTPUT

__all__ = [
    "CellResult",
    "clean_error",
    "clean_outputs",
    "error_output",
    "safe_bundle",
    "safe_html",
    "safe_markdown",
]


@dataclass
class CellResult:
    """What executing one answer cell produced, in nbformat output terms."""

    outputs: list[dict] = field(default_factory=list)
    error: dict | None = None


def error_output(ename: str, evalue: str) -> dict:
    """An error with a one-line traceback, as the parent reports a cell it lost."""
    return {"ename": ename, "evalue": evalue, "traceback": [f"{ename}: {evalue}"]}


def clean_error(error: Any) -> dict | None:
    """The child's report of an error within bounds, or None if it reported none."""
    if not isinstance(error, dict):
        return None
    ename = error.get("ename")
    evalue = error.get("evalue")
    traceback = error.get("traceback")
    ename = ename[:200] if isinstance(ename, str) else "Error"
    evalue = evalue[:MAX_OUTPUT] if isinstance(evalue, str) else ""
    if not (isinstance(traceback, list) and all(isinstance(t, str) for t in traceback)):
        traceback = [f"{ename}: {evalue}"]
    return {
        "ename": ename,
        "evalue": evalue,
        "traceback": [t[:MAX_OUTPUT] for t in traceback[:50]],
    }


#: The MIME types of rich outputs the parent keeps, and how many characters of each.
_RICH_TYPES = {
    "text/plain": MAX_OUTPUT,
    "text/html": 1 << 20,
    "text/markdown": 1 << 20,
    "image/png": 4 << 20,
    "image/jpeg": 4 << 20,
}

#: The first bytes of each image type kept: data that is not such an image is dropped.
_IMAGE_SIGNATURES = {"image/png": b"\x89PNG\r\n\x1a\n", "image/jpeg": b"\xff\xd8\xff"}

#: The elements kept: text, lists, tables (pandas' ``to_html`` among them), images, and what
#: nbconvert's Markdown renderer and Pygments write (a task list's boxes are inputs, forced to be
#: disabled check boxes). Any other tag is shown as text.
_TAGS = frozenset(
    {"a", "abbr", "b", "blockquote", "br", "caption", "cite", "code", "col", "colgroup", "dd"}
    | {"del", "details", "div", "dl", "dt", "em", "figcaption", "figure", "hr", "i", "img"}
    | {"input", "ins", "kbd", "li", "mark", "ol", "p", "pre", "q", "s", "samp", "small", "span"}
    | {"strong", "sub", "summary", "sup", "table", "tbody", "td", "tfoot", "th", "thead", "tr"}
    | {"u", "ul", "var", "h1", "h2", "h3", "h4", "h5", "h6"}
)
_ATTRIBUTES = {
    # `style` is scrubbed to the sanitiser's list of harmless properties (no `position`).
    "*": frozenset({"class", "id", "title", "style", "lang", "dir"}),
    "a": frozenset({"href"}),
    "img": frozenset({"src", "alt", "width", "height"}),
    "table": frozenset({"border"}),
    "th": frozenset({"colspan", "rowspan", "scope", "align"}),
    "td": frozenset({"colspan", "rowspan", "align"}),
    "col": frozenset({"span"}),
    "colgroup": frozenset({"span"}),
    "ol": frozenset({"start", "type"}),
    "details": frozenset({"open"}),
    "input": frozenset({"type", "checked", "disabled"}),
}


#: What :func:`_data_urls_only_for_images` drops while :func:`_drops` listens (the sanitiser's
#: own report lists only what its policy drops, not what a filter does).
_FILTERED: ContextVar[list | None] = ContextVar("_FILTERED", default=None)


def _data_urls_only_for_images(tag: str, attribute: str, value: str) -> str | None:
    # An image may be inline data (an attachment, a plot); a link to data: is a page of the
    # student's making, so it goes.
    url = value.strip().lower()
    if url.startswith("data:") and not (
        tag == "img" and attribute == "src" and url.startswith("data:image/")
    ):
        dropped = _FILTERED.get()
        if dropped is not None:
            dropped.append((tag, attribute))
        return None
    return value


@functools.cache
def _policy():
    # Imported here: the child imports this package too, and never sanitises anything.
    from turbohtml.clean import OnDisallowed, Policy

    return Policy(
        tags=_TAGS,
        attributes=_ATTRIBUTES,
        url_schemes=frozenset({"http", "https", "mailto", "data"}),
        attribute_filter=_data_urls_only_for_images,
        set_attributes={"input": {"type": "checkbox", "disabled": ""}},
        on_disallowed_tag=OnDisallowed.ESCAPE,
        # pandas writes a <style> before its tables: dropped whole, not shown as text.
        remove_with_content=frozenset({"script", "style"}),
        # Every id the student writes gets a prefix, so none takes the Formgrader's own ids
        # (its score boxes are found by the cell's grade_id).
        isolate_named_props=True,
    )


def safe_html(html: Any) -> str:
    """`html` sanitised: what the Formgrader and the feedback may render of a submission.

    Kept are the formatting, list, table and image elements, with their harmless attributes
    and ``style`` properties; scripts and style sheets are removed with their content, any other
    element is shown as text, event handlers (``on*``) and URLs other than ``http``, ``https``,
    ``mailto``, relative ones and images' ``data:image/…`` are dropped, and every ``id`` is
    prefixed ``user-content-``. The sanitiser is the one nbconvert's ``clean_html`` uses,
    ``turbohtml``, with a policy that keeps what notebooks show. It is also the course's
    ``clean_html`` filter of nbconvert's HTML exporters (``configure`` in
    ``pendlab_grader.autograde``), so it accepts what a template hands that filter.

    Parameters
    ----------
    html : str or bytes
        An HTML fragment (bytes are read as UTF-8).

    Returns
    -------
    str
        The fragment, sanitised.

    Raises
    ------
    TypeError
        If `html` is neither text nor bytes.
    """
    from turbohtml.clean import sanitize

    if isinstance(html, bytes):
        html = html.decode("utf-8", errors="replace")
    if not isinstance(html, str):
        raise TypeError(f"safe_html sanitises an HTML string, not {type(html).__name__}")
    return sanitize(str(html), _policy())


def _drops(html: str) -> bool:
    """Whether sanitising `html` removes any element or attribute of it."""
    from turbohtml.clean import sanitize_report

    filtered: list = []
    token = _FILTERED.set(filtered)
    try:
        removed = sanitize_report(html, _policy())[1]
    finally:
        _FILTERED.reset(token)
    return bool(removed or filtered)


@functools.cache
def _watching_renderer() -> type:
    from nbconvert.filters.markdown_mistune import IPythonRenderer

    class Watching(IPythonRenderer):
        """nbconvert's Markdown renderer, noting whether the Markdown holds raw HTML."""

        raw_html = False

        def block_html(self, html: str) -> str:
            self.raw_html = True
            return super().block_html(html)

        def inline_html(self, html: str) -> str:
            self.raw_html = True
            return super().inline_html(html)

    return Watching


def _render_markdown(source: str, attachments: Mapping | None) -> tuple[str, bool]:
    """`source` as nbconvert's HTML exporters render it, and whether it holds raw HTML."""
    from nbconvert.filters.markdown_mistune import MarkdownWithMath

    renderer = _watching_renderer()(escape=False, attachments=dict(attachments or {}))
    return MarkdownWithMath(renderer=renderer).render(source), renderer.raw_html


#: A cell made safe is one HTML block on one line, which Markdown passes on as it is.
_BLOCK_START = '<div class="pendlab-sanitised">'
_BLOCK_END = "</div>"


def _as_block(html: str) -> str:
    # Markdown ends an HTML block at a blank line; with its line breaks written as character
    # references (the same characters to HTML) the block never ends before the cell does.
    html = html.replace("\r\n", "\n").replace("\r", "\n").strip("\n")
    return _BLOCK_START + html.replace("\n", "&#10;") + _BLOCK_END


def safe_markdown(source: Any, attachments: Mapping | None = None) -> str:
    """Markdown that renders to nothing but what shows, as ordinary Markdown is left.

    Markdown without raw HTML whose links and images have safe URLs is returned unchanged, its
    maths included. Otherwise the result is the cell's rendering (nbconvert's, as the
    Formgrader and the feedback render Markdown) sanitised by :func:`safe_html`, as one HTML
    block that Markdown passes on verbatim; maths stays ``$…$`` text there, for MathJax. A cell
    that cannot be rendered at all (a missing attachment, say) becomes its source as preformatted
    text. The result is a fixed point: ``safe_markdown`` leaves it unchanged.

    Parameters
    ----------
    source : str
        A Markdown cell's source or a ``text/markdown`` output.
    attachments : mapping, optional
        The cell's attachments, name → MIME bundle, which its images may show.

    Returns
    -------
    str
        Markdown that is safe to render.

    Raises
    ------
    TypeError
        If `source` is not a string.
    """
    if not isinstance(source, str):
        raise TypeError(f"safe_markdown sanitises a Markdown string, not {type(source).__name__}")
    if source.startswith(_BLOCK_START) and source.endswith(_BLOCK_END) and "\n" not in source:
        html = source[len(_BLOCK_START) : -len(_BLOCK_END)]
    else:
        try:
            html, raw_html = _render_markdown(source, attachments)
        except Exception:
            # The Formgrader could not render it either (nbconvert raises for a missing
            # attachment): shown as text, a submission cannot break the grader's page.
            return _as_block("<pre>" + html_text.escape(source, quote=False) + "</pre>")
        if not raw_html and not _drops(html):
            return source
    safe = _as_block(safe_html(html))
    # Rendered again, the block must come out exactly as written, or it is shown as text.
    if _render_markdown(safe, attachments)[0].strip("\n") != safe:
        return _as_block("<pre>" + html_text.escape(source, quote=False) + "</pre>")
    return safe


def _is_image(value: str, mime: str) -> bool:
    try:
        data = base64.b64decode("".join(value.split()), validate=True)
    except (binascii.Error, ValueError):
        return False
    return data.startswith(_IMAGE_SIGNATURES[mime])


def safe_bundle(data: Any) -> dict[str, str]:
    """The entries of an output's MIME bundle that only show, sanitised, each within its size.

    Parameters
    ----------
    data : mapping
        MIME type → value, as a display or a result carries it.

    Returns
    -------
    dict
        ``text/plain`` as it is; ``image/png`` and ``image/jpeg`` if their value decodes to such
        an image; ``text/markdown`` through :func:`safe_markdown` and ``text/html`` through
        :func:`safe_html`. Nothing else, and no value that is not a string.
    """
    bundle: dict[str, str] = {}
    for mime, value in data.items() if isinstance(data, Mapping) else ():
        if not isinstance(value, str) or len(value) > _RICH_TYPES.get(mime, -1):
            continue
        if mime == "text/html":
            value = safe_html(value)
        elif mime == "text/markdown":
            value = safe_markdown(value)
        elif mime in _IMAGE_SIGNATURES and not _is_image(value, mime):
            continue
        bundle[mime] = value
    return bundle


def clean_outputs(outputs: Any) -> list[dict]:
    """A cell's outputs from the child as nbformat-like dicts: streams, results and displays.

    Only the MIME types of :func:`safe_bundle` survive, with string values, each within its
    size; HTML and Markdown sanitised.
    """
    clean: list[dict] = []
    for output in outputs if isinstance(outputs, list) else []:
        if not isinstance(output, dict):
            continue
        kind = output.get("kind")
        if kind in ("stdout", "stderr"):
            text = output.get("text")
            if isinstance(text, str) and text:
                clean.append({"output_type": "stream", "name": kind, "text": text[:MAX_OUTPUT]})
        elif kind in ("result", "display"):
            bundle = safe_bundle(output.get("data"))
            if bundle:
                output_type = "execute_result" if kind == "result" else "display_data"
                clean.append({"output_type": output_type, "data": bundle})
    return clean
