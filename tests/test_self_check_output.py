"""What a student reads when a check fails: the message, and the line of their own code that
raised — in the self-check in their kernel, and in the feedback, under the notebook's In [n];
and what the self-check prints when it passes."""

from __future__ import annotations

import nbformat
import pytest
from nbclient import NotebookClient
from nbgrader_helpers import kernel_env
from traitlets.config import Config

from pendlab.selfcheck import records
from pendlab.selfcheck.runner import HIDDEN_NOTICE
from pendlab_grader.preprocessors import SandboxedGrade
from pendlab_grader.reference import CHILD_HOOKS
from pendlab_grader.sandbox import Sandbox, StudentError

BROKEN_INVPEND = "def invpend(x, u, p):\n    forces = [u]\n    return forces[3]\n"
WORKING_INVPEND = "import pendlab\n\ndef invpend(x, u, p):\n    return pendlab.dynamics(x, u, p)\n"
SELF_CHECK = (
    "from pendlab.selfcheck import run_check\n\n"
    'run_check("01-nonlinear-model", "invpend", globals())'
)


@pytest.mark.process
def test_a_failed_self_check_shows_the_message_and_the_students_line_only(monkeypatch):
    for name, value in kernel_env().items():
        monkeypatch.setenv(name, value)
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell("x = 1"),
        nbformat.v4.new_code_cell(BROKEN_INVPEND),
        nbformat.v4.new_code_cell(SELF_CHECK),
        nbformat.v4.new_code_cell("1 / 0"),
        nbformat.v4.new_code_cell(WORKING_INVPEND + "\n" + SELF_CHECK[:-1] + ", hidden=True)"),
    ]
    NotebookClient(nb, allow_errors=True, timeout=120).execute()
    (failed,) = nb.cells[2].outputs
    assert failed["ename"] == "CheckFailed"
    assert failed["traceback"] == [f"CheckFailed: {failed['evalue']}"]
    assert "raised IndexError" in failed["evalue"]
    assert failed["evalue"].endswith("(In [2], line 3: return forces[3])")
    # other errors keep IPython's traceback
    (other,) = nb.cells[3].outputs
    assert other["ename"] == "ZeroDivisionError"
    assert len(other["traceback"]) > 1
    # a check that passes says so, and with hidden=True that the hidden cases are the grader's
    (passed,) = nb.cells[4].outputs
    (check, _) = records.load("01-nonlinear-model")["checks"]
    assert passed["text"] == f"✓ {check['description']}\n{HIDDEN_NOTICE}\n"


@pytest.mark.process
def test_the_child_runs_each_cell_under_its_notebook_label(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cells = ["x = 1", "def broken(v):\n    return v / 0\n"]
    with (
        Sandbox(cells, counts=[2, 5], hooks=CHILD_HOOKS) as box,
        pytest.raises(StudentError, match=r"\(In \[5\], line 2: return v / 0\)"),
    ):
        box.namespace()["broken"](1.0)
    with pytest.raises(ValueError, match="one whole number > 0 per cell"):
        Sandbox(cells, counts=[1])


@pytest.mark.process
def test_the_feedback_numbers_the_cells_as_the_notebook_does(tmp_path):
    nb = nbformat.v4.new_notebook()
    answer = {"grade": False, "solution": True, "locked": False, "schema_version": 3}
    test = {"grade": True, "solution": False, "locked": True, "points": 3, "schema_version": 3}
    nb.cells = [
        nbformat.v4.new_markdown_cell("# Exercise 1"),
        nbformat.v4.new_code_cell("import numpy as np"),
        nbformat.v4.new_code_cell(
            BROKEN_INVPEND, metadata={"nbgrader": {**answer, "grade_id": "answer_invpend"}}
        ),
        nbformat.v4.new_code_cell(
            SELF_CHECK, metadata={"nbgrader": {**test, "grade_id": "invpend"}}
        ),
        nbformat.v4.new_code_cell("y = 2"),
    ]
    config = Config()
    config.CourseDirectory.root = str(tmp_path)
    resources = {
        "nbgrader": {
            "assignment": "01-nonlinear-model",
            "notebook": "01-nonlinear-model",
            "student": "someone",
            "db_url": "",
        }
    }
    graded, _ = SandboxedGrade(config=config).preprocess(nb, resources)
    code = [cell for cell in graded.cells if cell.cell_type == "code"]
    assert [cell.execution_count for cell in code] == [1, 2, 3, 4]
    (verdict,) = code[2].outputs
    assert verdict["ename"] == "CheckFailed"
    assert "(In [2], line 3: return forces[3])" in verdict["evalue"]
