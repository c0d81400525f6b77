"""The sanitize step's repair: a submission's nbgrader metadata, rebuilt from the source."""

from __future__ import annotations

import nbformat
from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.preprocessors import NbGraderPreprocessor

from .sandboxed_grade import SPARES, SandboxedGrade
from .source_notebook import _normalise, _Source

__all__ = ["RepairSubmission"]


class RepairSubmission(NbGraderPreprocessor):
    """Rebuild a submission's nbgrader metadata from the source notebook (sanitize step).

    It joins the sanitize step right after nbgrader's ``DeduplicateIds``. Every cell's nbgrader
    metadata comes from the instructor's source notebook, never from the submission: test cells
    whose metadata another front end dropped are restored, test cells the student deleted are put
    back, and metadata that does not belong (a copied or duplicated answer cell, a made-up
    grade_id) is dropped, so that no submission stops the batch.

    A test cell handed in as it was released gets its hidden tests back here. The gradebook
    holds the test cell as ``generate_assignment`` recorded it, before it cleared the hidden
    tests; nbgrader's ``OverwriteCells``, later in the step, would put them back too, but would
    take every such cell for one the student changed ("Attribute 'checksum' … has changed!").
    So that warning is left for a test cell that is not what the students were given.
    """

    def preprocess(
        self, nb: NotebookNode, resources: ResourcesDict
    ) -> tuple[NotebookNode, ResourcesDict]:
        # The autograde step comes next: its child interpreter can start now, in parallel.
        grader = SandboxedGrade(config=self.config)
        SPARES.prelaunch(grader.resource_limits(), grader.confine)
        source = _Source(self.config, resources)
        seen: dict[str, int] = {}
        for index, cell in enumerate(nb.cells):
            meta = cell.get("metadata", {}).get("nbgrader")
            claimed = meta.get("grade_id") if isinstance(meta, dict) else None
            grade_id = None
            if claimed in source.cells and claimed not in seen:
                grade_id = claimed
            elif cell.get("id") in source.by_cell_id:
                grade_id = source.by_cell_id[cell["id"]]
            elif cell.cell_type == "code" and _normalise(cell.source) in source.by_source:
                grade_id = source.by_source[_normalise(cell.source)]
            if grade_id is not None and grade_id in seen:
                grade_id = None
            if grade_id is None:
                if "nbgrader" in cell.get("metadata", {}):
                    if claimed:
                        self.log.warning(
                            "Dropping nbgrader metadata of a cell claiming %r", claimed
                        )
                    del cell.metadata["nbgrader"]
                continue
            if claimed != grade_id:
                self.log.warning("Restoring the nbgrader metadata of cell %r", grade_id)
            cell.metadata["nbgrader"] = NotebookNode(source.metadata(grade_id))
            if cell.cell_type == "code" and source.released.get(grade_id) == cell.source:
                cell.source = source.cells[grade_id].source
            seen[grade_id] = index
        self._restore_missing(nb, source, seen)
        return nb, resources

    def _restore_missing(self, nb: NotebookNode, source: _Source, seen: dict[str, int]) -> None:
        """Put back deleted test cells (and empty manually graded cells) after their neighbours."""
        for position, grade_id in enumerate(source.order):
            if grade_id in seen:
                continue
            original = source.cells[grade_id]
            meta = source.metadata(grade_id)
            if source.is_test(grade_id):
                cell = nbformat.v4.new_code_cell(original.source)
            elif meta.get("grade") or meta.get("task"):
                # Never the instructor's version of an answer: an empty one to grade by hand.
                maker = nbformat.v4.new_code_cell
                if original.cell_type == "markdown":
                    maker = nbformat.v4.new_markdown_cell
                cell = maker("")
            else:
                continue
            cell.metadata["nbgrader"] = NotebookNode(meta)
            self.log.warning("Cell %r is missing from the submission; putting it back", grade_id)
            before = [seen[g] for g in source.order[:position] if g in seen]
            at = max(before) + 1 if before else 0
            nb.cells.insert(at, cell)
            for other, index in seen.items():
                if index >= at:
                    seen[other] = index + 1
            seen[grade_id] = at
