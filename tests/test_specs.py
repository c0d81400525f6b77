"""The assignments' specs are the one place the course's grading is written: what reads them agrees.

The README's table of assignments is prose, so this test holds it to the specs: every assignment in
course order, each naming every function its graded cells check.
"""

from __future__ import annotations

import re

import pytest
from nbgrader_helpers import ROOT

from pendlab_grader import checks_for
from pendlab_grader.assignments import ASSIGNMENTS, SLICES, spec
from pendlab_grader.specs import ByHand, Cell


def _readme_rows() -> dict[str, str]:
    rows = re.findall(r"^\| `(\d\d-[a-z-]+)` \| (.*) \|$", (ROOT / "README.md").read_text(), re.M)
    return dict(rows)


def test_the_readme_lists_every_assignment_in_course_order():
    assert list(_readme_rows()) == list(ASSIGNMENTS)


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_the_readme_names_every_function_the_spec_grades(assignment):
    row = _readme_rows()[assignment]
    graded = {name for cell in spec(assignment).CELLS.values() for name in cell.names}
    for name in graded:
        assert f"`{name}(" in row, (assignment, name)
    by_hand = [g for g, entry in spec(assignment).PAGE.items() if isinstance(entry, ByHand)]
    assert ("interpretation" in row) == bool(by_hand), assignment


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_each_spec_cell_has_its_check_and_its_page_entry(assignment):
    cells = spec(assignment).CELLS
    assert all(isinstance(cell, Cell) for cell in cells.values())
    assert list(checks_for(assignment)) == list(cells)
    autograded = [g for g, entry in spec(assignment).PAGE.items() if not isinstance(entry, ByHand)]
    assert autograded == list(cells)


def test_the_slices_are_the_course_order_of_their_ids():
    ids = [spec(assignment).ID for assignment in ASSIGNMENTS]
    assert ids == sorted(ids)
    assert [int(name[2:4]) for name in SLICES] == [int(i[:2]) for i in ids]
