"""The feedback's scores: nbgrader's, with the cells still to be graded by hand marked."""

from __future__ import annotations

from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.preprocessors import GetGrades

__all__ = ["FeedbackGrades"]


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
