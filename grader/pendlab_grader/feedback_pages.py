"""The feedback pages: nbgrader's, with the hidden tests out and unmarked cells marked as such.

``nbgrader generate_feedback`` writes an HTML page per notebook from the gradebook. Two of its
steps are changed by :func:`pendlab_grader.autograde.configure`:

- :class:`FeedbackHiddenTests` removes the hidden test regions, which nbgrader 0.9 keeps in the
  test cells' source;
- :class:`FeedbackGrades` takes the place of nbgrader's ``GetGrades``: a cell graded by hand that
  nobody has graded yet is marked ``to_grade_by_hand``, and the page says "to be graded by hand,
  2 points" where nbgrader's says "Score: 0.0 / 2.0", and "Score so far" for the notebook. The
  page is :class:`FeedbackExporter`'s: nbgrader's HTML exporter and template, the scores read
  through ``templates/feedback.html.j2``, which extends nbgrader's template.

Feedback made before manual grading is therefore honest, and ``make feedback`` (``nbgrader
generate_feedback --force``) makes it again once the written answers are graded.
"""

from __future__ import annotations

from pathlib import Path

from jinja2 import FileSystemLoader
from nbconvert.exporters import HTMLExporter
from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.preprocessors import ClearHiddenTests, GetGrades
from traitlets import Bool, List, Unicode, default

__all__ = ["FeedbackExporter", "FeedbackGrades", "FeedbackHiddenTests"]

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


class FeedbackHiddenTests(ClearHiddenTests):
    """Remove the hidden test regions from the notebooks that feedback is made of.

    Unlike at release time, a stray delimiter in a student's own cell is not an error here.
    """

    enforce_metadata = Bool(False).tag(config=True)
    # nbconvert configures every preprocessor's display_data_priority (NbConvertBase's); nbgrader's
    # base class declares it unconfigurable, so traitlets would warn that the option is not
    # recognised. Configurable, as nbgrader's own GetGrades declares it, it is taken quietly.
    display_data_priority = List(GetGrades.display_data_priority.default()).tag(config=True)


class FeedbackGrades(GetGrades):
    """nbgrader's ``GetGrades``, which also marks the cells still to be graded by hand.

    A cell is to be graded by hand while its grade in the gradebook needs a manual grade and has
    none (nbgrader's ``Grade.needs_manual_grade``). The notebook's resources get
    ``points_by_hand``, the points of those cells, so that the page can say how much of the
    maximum is not graded yet.
    """

    def preprocess(
        self, nb: NotebookNode, resources: ResourcesDict
    ) -> tuple[NotebookNode, ResourcesDict]:
        self._points_by_hand = 0.0
        nb, resources = super().preprocess(nb, resources)
        resources["nbgrader"]["points_by_hand"] = self._points_by_hand
        return nb, resources

    def _get_score(self, cell: NotebookNode, resources: ResourcesDict) -> None:
        super()._get_score(cell, resources)
        grade = self.gradebook.find_grade(
            cell.metadata["nbgrader"]["grade_id"],
            self.notebook_id,
            self.assignment_id,
            self.student_id,
        )
        pending = bool(grade.needs_manual_grade) and grade.manual_score is None
        cell.metadata.nbgrader["to_grade_by_hand"] = pending
        if pending:
            self._points_by_hand += float(grade.max_score)
