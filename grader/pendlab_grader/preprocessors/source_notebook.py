"""The instructor's source notebook of a submission: the authority on its nbgrader cells.

:class:`~pendlab_grader.preprocessors.RepairSubmission` rebuilds a submission's metadata from it,
and :class:`~pendlab_grader.preprocessors.SandboxedGrade` tells test cells from answer cells the
same way (:func:`_is_test`).
"""

from __future__ import annotations

import os
from typing import Any

import nbformat
from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.coursedir import CourseDirectory
from nbgrader.preprocessors import ClearHiddenTests


def _is_test(meta: dict, cell_type: str) -> bool:
    return cell_type == "code" and bool(meta.get("grade")) and not meta.get("solution")


def _normalise(source: str) -> str:
    return "\n".join(line.rstrip() for line in source.strip().splitlines())


def _without_hidden_tests(cell: NotebookNode, hidden: ClearHiddenTests) -> str:
    """A test cell's source as ``generate_assignment`` releases it: without its hidden tests.

    `hidden` is nbgrader's own preprocessor made with the course's configuration, so the regions
    are those between its ``ClearHiddenTests.begin_test_delimeter`` and ``end_test_delimeter``
    (nbgrader's spelling), nbgrader's defaults unless the course sets them.
    """
    released = nbformat.v4.new_code_cell(cell.source, metadata=cell.metadata)
    hidden.preprocess_cell(released, ResourcesDict(), 0)
    return released.source


class _Source:
    """The instructor's source notebook of one submission: the authority on nbgrader cells."""

    def __init__(self, config: Any, resources: ResourcesDict):
        info = resources["nbgrader"]
        self.assignment = info["assignment"]
        self.notebook = info["notebook"]
        coursedir = CourseDirectory(config=config)
        folder = coursedir.format_path(coursedir.source_directory, ".", self.assignment)
        path = os.path.join(folder, self.notebook + ".ipynb")
        self.nb = nbformat.read(path, as_version=4)
        self.cells: dict[str, NotebookNode] = {}
        self.by_cell_id: dict[str, str] = {}
        self.by_source: dict[str, str] = {}
        #: A test cell's source as the release shows it, by grade_id.
        self.released: dict[str, str] = {}
        self.order: list[str] = []
        hidden = ClearHiddenTests(config=config)
        for cell in self.nb.cells:
            meta = cell.metadata.get("nbgrader", {})
            grade_id = meta.get("grade_id")
            if not grade_id:
                continue
            self.cells[grade_id] = cell
            self.order.append(grade_id)
            if cell.get("id"):
                self.by_cell_id[cell["id"]] = grade_id
            if _is_test(meta, cell.cell_type):
                # A release notebook shows the test without its hidden region.
                self.released[grade_id] = _without_hidden_tests(cell, hidden)
                self.by_source[_normalise(self.released[grade_id])] = grade_id
                self.by_source[_normalise(cell.source)] = grade_id

    def is_test(self, grade_id: str) -> bool:
        cell = self.cells[grade_id]
        return _is_test(cell.metadata["nbgrader"], cell.cell_type)

    def metadata(self, grade_id: str) -> dict:
        return dict(self.cells[grade_id].metadata["nbgrader"])
