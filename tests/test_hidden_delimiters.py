"""The grader knows a released test cell by the hidden-test delimiters the course configures."""

from __future__ import annotations

from nbformat import v4
from nbgrader.preprocessors import ClearHiddenTests
from nbgrader_helpers import SOLUTIONS, notebook_path
from traitlets.config.loader import PyFileConfigLoader

from pendlab_grader.preprocessors.source_notebook import _normalise, _Source

ASSIGNMENT = "02-state-feedback"
DEFAULT = ("### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS")
OURS = ("#>> graded cases only", "#<< graded cases only")
#: The test cell place_gain as the students get it: its visible check only.
RELEASED = _normalise(
    f'from pendlab.selfcheck import run_check\n\nrun_check("{ASSIGNMENT}", "place_gain", globals())'
)


def _course(root, delimiters, *, configured):
    """A course whose source notebook marks its hidden tests with `delimiters`; its config."""
    text = notebook_path(SOLUTIONS, ASSIGNMENT).read_text(encoding="utf-8")
    for default, ours in zip(DEFAULT, delimiters, strict=True):
        text = text.replace(default, ours)
    folder = root / "solutions" / ASSIGNMENT
    folder.mkdir(parents=True)
    (folder / f"{ASSIGNMENT}.ipynb").write_text(text, encoding="utf-8")
    config = [
        "c = get_config()",
        f"c.CourseDirectory.root = {str(root)!r}",
        'c.CourseDirectory.source_directory = "solutions"',
    ]
    if configured:
        config.append(f"c.ClearHiddenTests.begin_test_delimeter = {delimiters[0]!r}")
        config.append(f"c.ClearHiddenTests.end_test_delimeter = {delimiters[1]!r}")
    (root / "nbgrader_config.py").write_text("\n".join(config) + "\n")
    # Read as nbgrader reads a course's nbgrader_config.py.
    return PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()


def _source(config) -> _Source:
    return _Source(config, {"nbgrader": {"assignment": ASSIGNMENT, "notebook": ASSIGNMENT}})


def test_the_delimiters_the_course_configures_mark_the_hidden_tests(tmp_path):
    config = _course(tmp_path, OURS, configured=True)
    source = _source(config)
    assert source.by_source[RELEASED] == "place_gain"
    # What nbgrader's generate_assignment, configured so, gives the students.
    cell = source.cells["place_gain"]
    released = v4.new_code_cell(cell.source, metadata=cell.metadata)
    ClearHiddenTests(config=config).preprocess_cell(released, {}, 0)
    assert _normalise(released.source) == RELEASED
    # The text RepairSubmission knows a handed-in test cell by, to put its hidden tests back.
    assert source.released["place_gain"] == released.source


def test_lines_the_course_does_not_configure_are_not_delimiters(tmp_path):
    assert RELEASED not in _source(_course(tmp_path, OURS, configured=False)).by_source


def test_unconfigured_the_delimiters_are_nbgraders_defaults(tmp_path):
    assert _source(_course(tmp_path, DEFAULT, configured=False)).by_source[RELEASED] == "place_gain"
