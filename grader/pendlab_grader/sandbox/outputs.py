"""What the parent keeps of a cell's outputs and errors as the child reports them.

The child's replies are untrusted: only known kinds of output with string values survive, each
within its size, and an error keeps a name, a message and a traceback of bounded length.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .codec import MAX_OUTPUT

__all__ = ["CellResult", "clean_error", "clean_outputs", "error_output"]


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
    "text/latex": 1 << 20,
    "image/png": 4 << 20,
    "image/jpeg": 4 << 20,
    "image/svg+xml": 4 << 20,
}


def clean_outputs(outputs: Any) -> list[dict]:
    """A cell's outputs from the child as nbformat-like dicts: streams, results and displays.

    Only known MIME types with string values survive, each within its size.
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
            data = output.get("data")
            if not isinstance(data, dict):
                continue
            bundle = {
                mime: value
                for mime, value in data.items()
                if isinstance(value, str) and len(value) <= _RICH_TYPES.get(mime, -1)
            }
            if bundle:
                output_type = "execute_result" if kind == "result" else "display_data"
                clean.append({"output_type": output_type, "data": bundle})
    return clean
