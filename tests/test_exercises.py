"""The exercise notebooks as the registry and the release step make them.

The release notebooks' equality with a fresh ``nbgrader generate_assignment`` is tested with real
nbgrader in ``test_nbgrader_roundtrip.py``; that every solution runs with its self-checks passing
and every blank release fails only where the student writes, in a student's own environment, in
``test_student_route.py``.
"""

from __future__ import annotations

import pytest
from nbgrader_helpers import (
    EXERCISES,
    ROOT,
    SOLUTIONS,
    autograded_tests,
    nbgrader_cells,
    notebook_path,
    read,
)

from pendlab_grader import ASSIGNMENTS
from pendlab_grader.checks import FASTER_RULE
from pendlab_grader.ex07_sampled_control.spec import SAMPLED_WEIGHTS
from pendlab_grader.release import release

WRITTEN = list(ASSIGNMENTS)


def test_every_notebook_directory_is_an_assignment():
    for directory in (SOLUTIONS, EXERCISES):
        found = {path.name for path in directory.iterdir() if path.is_dir()}
        assert found == set(ASSIGNMENTS)


@pytest.mark.parametrize("assignment", WRITTEN)
def test_the_committed_solutions_are_what_the_release_step_makes_of_them(assignment):
    # The registry defines the test cells' grade_ids and points, and the release step refuses a
    # test cell or a check without the other (test_release.py); here it has nothing to write.
    assert release(ROOT, [assignment], check=True) == []


@pytest.mark.parametrize("assignment", WRITTEN)
def test_sources_are_well_formed(assignment):
    nb = read(notebook_path(SOLUTIONS, assignment))
    ids = [cell.metadata.nbgrader["grade_id"] for cell in nb.cells if "nbgrader" in cell.metadata]
    assert len(ids) == len(set(ids)), "every cell nbgrader knows has its own grade_id"
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader")
        if meta is None:
            # nbgrader's "-": code the students may edit and nothing grades (exercise 8's watch
            # cell), or the text cell for answers to the questions nothing grades; any other text
            # cell has a role.
            assert cell.cell_type == "code" or cell.source.startswith(UNGRADED_ANSWERS), (
                cell.source[:60]
            )
        else:
            # Metadata of no role would be a cell the gradebook does not record.
            assert any(meta.get(role) for role in ("solution", "grade", "locked", "task")), meta
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code")
    for cell in nbgrader_cells(nb, solution=True):
        if cell.cell_type == "code":
            assert "### BEGIN SOLUTION" in cell.source
    assert nbgrader_cells(nb, grade=True, solution=False), "at least one autograded cell"


#: How the text cells for answers that nothing grades begin (exercises 1 to 3).
UNGRADED_ANSWERS = "**Your answers** to the questions above — not graded"


@pytest.mark.parametrize(
    "assignment", ["01-nonlinear-model", "02-state-feedback", "03-feedback-on-nonlinear"]
)
def test_each_free_text_question_has_a_cell_for_its_answers(assignment):
    for directory in (SOLUTIONS, EXERCISES):
        nb = read(notebook_path(directory, assignment))
        cells = [
            c
            for c in nb.cells
            if c.cell_type == "markdown" and c.source.startswith(UNGRADED_ANSWERS)
        ]
        assert len(cells) == 1, (directory, assignment)
        assert "nbgrader" not in cells[0].metadata  # the student may edit it, nothing grades it


@pytest.mark.parametrize("assignment", ["05-observer", "06-output-feedback"])
@pytest.mark.parametrize("directory", [SOLUTIONS, EXERCISES])
def test_faster_than_the_controller_is_defined_as_the_checks_define_it(directory, assignment):
    # Exercises 5 and 6 must say in the same words what their checks test.
    nb = read(notebook_path(directory, assignment))
    text = " ".join(" ".join(c.source.split()) for c in nb.cells if c.cell_type == "markdown")
    assert f"**Faster than the controller** means here that {FASTER_RULE}." in text


@pytest.mark.parametrize("directory", [SOLUTIONS, EXERCISES])
def test_exercise_7_states_the_weights_of_the_sampled_cost_as_its_check_grades_them(directory):
    nb = read(notebook_path(directory, "07-sampled-control"))
    text = " ".join(" ".join(c.source.split()) for c in nb.cells if c.cell_type == "markdown")
    assert f"**{SAMPLED_WEIGHTS}**" in text


@pytest.mark.parametrize("assignment", WRITTEN)
def test_releases_hide_solutions_and_hidden_tests(assignment):
    release = read(notebook_path(EXERCISES, assignment))
    text = "\n".join(cell.source for cell in release.cells)
    for marker in ("BEGIN SOLUTION", "END SOLUTION", "hidden=True", "HIDDEN TESTS"):
        assert marker not in text
    assert autograded_tests(release) == autograded_tests(read(notebook_path(SOLUTIONS, assignment)))
    assert all(not cell.get("outputs") for cell in release.cells if cell.cell_type == "code")
