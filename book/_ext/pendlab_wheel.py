"""Sphinx extension of the book: pendlab's wheel, served with the HTML book.

The install lines of the book and the notebooks point at ``<html.baseurl>/_static/wheels/``
(:mod:`pendlab.publishing`); once the HTML is written, the wheel is built from the course's
own source into that folder of the output, so that what the book publishes is what it shows.
"""

from __future__ import annotations

from pathlib import Path

from sphinx.util import logging

from pendlab import publishing

ROOT = Path(__file__).resolve().parents[2]
logger = logging.getLogger(__name__)


def _serve_wheel(app, exception):
    if exception is not None or app.builder.format != "html":
        return
    wheel = publishing.build_wheel(ROOT, Path(app.outdir) / publishing.WHEEL_FOLDER)
    logger.info("pendlab's wheel: %s", wheel.relative_to(app.outdir))


def setup(app):
    app.connect("build-finished", _serve_wheel)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
