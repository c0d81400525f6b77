"""What a browser is shown of a submission: only what shows, no script of the student's.

An answer cell could display ``<script>…</script>`` and a Markdown cell could hold raw HTML
such as ``<img src=x onerror=…>``; nbgrader's Formgrader renders the autograded notebook in the
instructor's logged-in browser, where such a script could read the ``_xsrf`` cookie and change
grades. :class:`SanitizeCells` joins the sanitize step of ``nbgrader autograde`` (after
:class:`~pendlab_grader.preprocessors.RepairSubmission`, before nbgrader's ``OverwriteCells``
puts back the instructor's locked cells), so the autograded notebook holds only what shows; the
course's HTML exporters, the Formgrader's and the feedback's, run it too, as the last word on
what they render. The rules are :mod:`pendlab_grader.sandbox.outputs`'s, the same the sandbox's
outputs are kept by.
"""

from __future__ import annotations

from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.preprocessors import GetGrades, NbGraderPreprocessor
from traitlets import List

from ..sandbox.outputs import safe_bundle, safe_html, safe_markdown

__all__ = ["SanitizeCells"]


def _rendered_as_html(cell: NotebookNode) -> bool:
    # nbconvert's HTML templates show a raw cell verbatim when its format is HTML or unset.
    mimetype = str(cell.metadata.get("raw_mimetype", ""))
    return mimetype == "" or "html" in mimetype.lower()


class SanitizeCells(NbGraderPreprocessor):
    """Make every cell only show: Markdown and raw HTML sanitised, outputs that only show.

    A Markdown cell goes through :func:`~pendlab_grader.sandbox.outputs.safe_markdown` (ordinary
    Markdown and its maths are left as they are), a raw cell that HTML shows through
    :func:`~pendlab_grader.sandbox.outputs.safe_html`, and each display or result of a code cell
    keeps :func:`~pendlab_grader.sandbox.outputs.safe_bundle` of its data, or goes when nothing
    is left. Streams and errors are text, which the templates escape.
    """

    # As for FeedbackHiddenTests: the HTML exporters configure every preprocessor's
    # display_data_priority, which nbgrader's base class does not declare configurable.
    display_data_priority = List(GetGrades.display_data_priority.default()).tag(config=True)

    def preprocess_cell(
        self, cell: NotebookNode, resources: ResourcesDict, index: int
    ) -> tuple[NotebookNode, ResourcesDict]:
        if cell.cell_type == "markdown":
            safe = safe_markdown(cell.source, cell.get("attachments"))
            if safe != cell.source:
                self.log.warning(
                    "Cell %d: its Markdown holds raw HTML or an unsafe link; kept sanitised", index
                )
                cell.source = safe
        elif cell.cell_type == "raw" and _rendered_as_html(cell):
            cell.source = safe_html(cell.source)
        elif cell.cell_type == "code":
            kept = []
            for output in cell.get("outputs", []):
                if output.get("output_type") in ("display_data", "execute_result"):
                    output["data"] = NotebookNode(safe_bundle(output.get("data")))
                    if not output["data"]:
                        continue
                kept.append(output)
            cell.outputs = kept
        return cell, resources
