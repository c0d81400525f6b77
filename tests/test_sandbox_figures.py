"""The figures a submission makes reach the autograded notebook, as Jupyter's inline backend
shows them: each cell's figures as PNG at its end, ``plt.show()`` or not, closed then.

The child runs matplotlib headless, so without this the hand grader, the Formgrader and the
feedback would hold none of the plots the tasks ask for.
"""

from __future__ import annotations

import base64
import re
import shutil

import nbformat
import pytest
from corpus.submissions import honest
from nbgrader_helpers import ROOT, SOLUTIONS, nbgrader, notebook_path, read

from pendlab_grader import ASSIGNMENTS
from pendlab_grader.sandbox import ResourceLimits, Sandbox, Timeouts

LIMITS = ResourceLimits(memory_bytes=2 * 1024**3)
FAST = Timeouts(cell_timeout=20.0, call_timeout=10.0)

#: What makes a cell a plotting one: pyplot, an axes' plot, or a plotting helper of pendlab's.
PLOTS = re.compile(r"\bplt\.|\.plot\(|\bplot_\w+\(")
#: An image of a page, embedded (nbconvert writes its ``alt`` first).
IMAGES = re.compile(r'<img [^>]*src="data:image/png;base64,')


def pngs(outputs) -> list[bytes]:
    """The images among a cell's outputs, decoded."""
    return [
        base64.b64decode(output["data"]["image/png"])
        for output in outputs
        if "image/png" in output.get("data", {})
    ]


@pytest.mark.process
def test_each_cell_shows_the_figures_it_made_once_and_closes_them():
    cells = [
        "import matplotlib.pyplot as plt\nplt.plot([0, 1], [1, 0])\nplt.show()",
        "fig, ax = plt.subplots()",
        "x = 1",
        "%matplotlib inline\nplt.plot([2, 3])\nplt.show()\nplt.figure().add_subplot().plot([1, 2])",
        "len(plt.get_fignums())",
        "plt.plot([1])\n1 / 0",
        "def plotting():\n    plt.plot([1, 2])\n    return len(plt.get_fignums())\n"
        "def open_figures():\n    return len(plt.get_fignums())\n",
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        results = box.cell_results
        shown = [len(pngs(result.outputs)) for result in results]
        # Each figure once, in the cell that made it: shown or left open, never carried over.
        assert shown == [1, 1, 0, 2, 0, 1, 0], [r.outputs for r in results]
        assert all(
            image.startswith(b"\x89PNG\r\n\x1a\n") for r in results for image in pngs(r.outputs)
        )
        assert results[2].outputs == []
        assert results[4].outputs[-1]["data"]["text/plain"] == "0"
        assert results[5].error["ename"] == "ZeroDivisionError"
        ns = box.namespace()
        # A call's figures are discarded with its displays, and closed.
        assert ns["plotting"]() == 1
        assert ns["open_figures"]() == 0


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """A course in which every solution is handed in, autograded and given its feedback."""
    course = tmp_path_factory.mktemp("figures") / "course"
    course.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", course)
    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, course / name)
    nbgrader(course, "generate_assignment", "--force", "[0-9][0-9]-*")
    for assignment in ASSIGNMENTS:
        path = course / "submitted" / "solved" / assignment / f"{assignment}.ipynb"
        path.parent.mkdir(parents=True)
        nbformat.write(honest(course, assignment), path)
    nbgrader(course, "autograde", "--force", "--student", "solved", "[0-9][0-9]-*")
    nbgrader(course, "generate_feedback", "--force", "--student", "solved", "[0-9][0-9]-*")
    return course


def plotting_cells(nb) -> dict[str, object]:
    """The answer and explore cells of `nb` that plot, by grade id (answers) or source."""
    plotting = {}
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        is_test = meta.get("grade") and not meta.get("solution")
        if cell.cell_type == "code" and not is_test and PLOTS.search(cell.source):
            # The release keeps an answer's grade id, not an explore cell's.
            plotting[meta["grade_id"] if meta.get("solution") else cell.source] = cell
    return plotting


@pytest.mark.slow
@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_the_autograded_notebook_and_its_feedback_show_every_plot(graded, assignment):
    autograded = read(notebook_path(graded / "autograded" / "solved", assignment))
    plotting = plotting_cells(autograded)
    assert plotting.keys() == plotting_cells(read(notebook_path(SOLUTIONS, assignment))).keys()
    for key, cell in plotting.items():
        assert not [o for o in cell.outputs if o.output_type == "error"], (key, cell.outputs)
        assert pngs(cell.outputs), f"{assignment}: {key[:40]!r} shows no figure"
    html = (graded / "feedback" / "solved" / assignment / f"{assignment}.html").read_text()
    shown = sum(len(pngs(cell.outputs)) for cell in autograded.cells if cell.cell_type == "code")
    assert len(IMAGES.findall(html)) == shown
