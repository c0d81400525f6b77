"""The feedback pages: nbgrader's, with the hidden tests out and unmarked cells marked as such.

``nbgrader generate_feedback`` writes an HTML page per notebook from the gradebook. Two of its
steps are changed by :func:`pendlab_grader.autograde.configure`:

- :class:`~pendlab_grader.preprocessors.FeedbackHiddenTests` removes the hidden test regions,
  which nbgrader 0.9 keeps in the test cells' source;
- :class:`~pendlab_grader.preprocessors.FeedbackGrades` takes the place of nbgrader's
  ``GetGrades``: a cell graded by hand that nobody has graded yet is marked ``to_grade_by_hand``,
  and the page says "to be graded by hand, 2 points" where nbgrader's says "Score: 0.0 / 2.0",
  and "Score so far" for the notebook.

The page is :class:`FeedbackExporter`'s: nbgrader's HTML exporter and template, the scores read
through ``templates/feedback.html.j2``, which extends nbgrader's template. Like every HTML
exporter of the course it renders sanitised HTML only (``configure``'s ``HTMLExporter``
settings, :class:`~pendlab_grader.preprocessors.SanitizeCells`).

Feedback made before manual grading is therefore honest, and ``make feedback`` (``nbgrader
generate_feedback --force``) makes it again once the written answers are graded.
"""

from __future__ import annotations

from pathlib import Path

from jinja2 import FileSystemLoader
from nbconvert.exporters import HTMLExporter
from traitlets import Unicode, default

__all__ = ["FeedbackExporter"]

_TEMPLATES = Path(__file__).with_name("templates")


class FeedbackExporter(HTMLExporter):
    """nbgrader's feedback exporter, whose page is ``templates/feedback.html.j2``.

    The course's template folder is searched first and holds only that page, so that its
    ``{% extends 'index.html.j2' %}`` is the page of nbgrader's template ``feedback``.
    """

    template_file = Unicode("feedback.html.j2").tag(config=True)

    @default("extra_loaders")
    def _course_templates(self):
        return [FileSystemLoader(str(_TEMPLATES))]
