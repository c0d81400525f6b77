"""The release step: the registry's grade_ids and points go into the solution notebooks.

That the committed solutions are exactly what the step makes of them is tested in
``test_exercises.py``; here, what it repairs, that it changes nothing else, and what it refuses;
and that it records the self-checks' public cases where the course package is
(``test_selfcheck.py`` tests that the committed ones are current).
"""

from __future__ import annotations

import json
import shutil

import pytest
from nbgrader_helpers import ROOT, SOLUTIONS, notebook_path

from pendlab.selfcheck import records
from pendlab_grader import checks_for, public_cases
from pendlab_grader.release import (
    GRADED_HOW,
    ReleaseError,
    grading_limits,
    limits_paragraph,
    main,
    release,
    sync_notebook,
)

ASSIGNMENT = "02-state-feedback"
NAME = f"solutions/{ASSIGNMENT}/{ASSIGNMENT}.ipynb"


def _committed(assignment: str = ASSIGNMENT) -> str:
    return notebook_path(SOLUTIONS, assignment).read_text(encoding="utf-8")


def _edit(text: str, edit) -> str:
    """`text` with `edit(cells)` applied, written back as Jupyter writes it."""
    notebook = json.loads(text)
    edit(notebook["cells"])
    return json.dumps(notebook, indent=1, ensure_ascii=False) + "\n"


def _test_cell(cells, grade_id):
    return next(c for c in cells if c["metadata"].get("nbgrader", {}).get("grade_id") == grade_id)


def _sync(text: str, assignment: str = ASSIGNMENT):
    return sync_notebook(text, assignment, checks_for(assignment), name=NAME)


def test_points_grade_ids_and_run_check_lines_are_written_from_the_registry():
    committed = _committed()

    def disagree(cells):
        place = _test_cell(cells, "place_gain")
        place["metadata"]["nbgrader"]["points"] = 7
        place["source"] = [line.replace(ASSIGNMENT, "02-old-name") for line in place["source"]]
        lqr = _test_cell(cells, "lqr_gain")
        lqr["metadata"]["nbgrader"]["grade_id"] = "lqr"  # renamed in the notebook only
        del lqr["metadata"]["nbgrader"]["points"]

    text, changes = _sync(_edit(committed, disagree))
    assert text == committed, "everything else stays as it was, to the byte"
    assert len(changes) == 4
    assert any("points 7 → 3" in line for line in changes)
    assert _sync(text) == (text, []), "a second run changes nothing"


def test_the_run_check_call_names_the_check_when_the_metadata_does_not():
    committed = _committed()

    def rename(cells):
        cell = _test_cell(cells, "lqr_gain")
        cell["metadata"]["nbgrader"]["grade_id"] = "test-lqr"

    assert _sync(_edit(committed, rename))[0] == committed


def test_a_manually_graded_cell_keeps_its_points_from_the_notebook():
    def regrade(cells):
        _test_cell(cells, "interpretation")["metadata"]["nbgrader"]["points"] = 5

    text = _edit(_committed("04-saturation"), regrade)
    assert _sync(text, "04-saturation") == (text, [])


def test_a_test_cell_whose_check_is_not_registered_is_refused():
    def ghost(cells):
        cell = _test_cell(cells, "lqr_gain")
        cell["metadata"]["nbgrader"]["grade_id"] = "lqr_weights"
        cell["source"] = [line.replace('"lqr_gain"', '"lqr_weights"') for line in cell["source"]]

    with pytest.raises(ReleaseError) as refused:
        _sync(_edit(_committed(), ghost))
    message = str(refused.value)
    assert f"{NAME}: test cell 'lqr_weights', cell 10 (id 'test-lqr_gain')" in message
    assert "no registered check" in message
    assert f"checks registered for {ASSIGNMENT} ('place_gain', 'lqr_gain')" in message
    # ... and the check that lost its cell is named too.
    assert "no test cell runs the registered check 'lqr_gain'" in message


def test_a_registered_check_without_a_test_cell_is_refused():
    def drop(cells):
        cells.remove(_test_cell(cells, "place_gain"))

    with pytest.raises(
        ReleaseError, match=r"no test cell runs the registered check 'place_gain'"
    ) as e:
        _sync(_edit(_committed(), drop))
    assert f'calls run_check("{ASSIGNMENT}", "place_gain", globals())' in str(e.value)


def test_a_test_cell_that_runs_no_check_or_a_check_twice_is_refused():
    def no_call(cells):
        _test_cell(cells, "place_gain")["source"] = ["assert place_gain is not None"]

    with pytest.raises(ReleaseError, match=r"'place_gain', cell 6 .* has no run_check"):
        _sync(_edit(_committed(), no_call))

    def twice(cells):
        cell = _test_cell(cells, "lqr_gain")
        cell["metadata"]["nbgrader"]["grade_id"] = "place_gain"
        cell["source"] = [line.replace('"lqr_gain"', '"place_gain"') for line in cell["source"]]

    with pytest.raises(ReleaseError, match=r"runs check 'place_gain', which test cell .* already"):
        _sync(_edit(_committed(), twice))

    def both(cells):
        cell = _test_cell(cells, "lqr_gain")
        cell["metadata"]["nbgrader"]["grade_id"] = "place_gain"

    with pytest.raises(ReleaseError, match=r"names 'place_gain', 'lqr_gain': more than one"):
        _sync(_edit(_committed(), both))


def test_nbgrader_metadata_of_no_role_is_refused():
    def no_role(cells):
        cells[-1]["metadata"]["nbgrader"] = {
            "grade": False,
            "grade_id": "explore",
            "locked": False,
            "schema_version": 3,
            "solution": False,
            "task": False,
        }

    with pytest.raises(ReleaseError, match=r"cell \d+ .*of no role \(grade_id 'explore'\)"):
        _sync(_edit(_committed(), no_role))


@pytest.fixture
def course(tmp_path):
    shutil.copytree(SOLUTIONS, tmp_path / "solutions")
    return tmp_path


def test_nothing_is_written_unless_every_notebook_passes(course):
    path = notebook_path(course / "solutions", ASSIGNMENT)
    repairable = _edit(path.read_text(encoding="utf-8"), lambda cells: None).replace(
        '"points": 3', '"points": 4'
    )
    path.write_text(repairable, encoding="utf-8")
    broken = notebook_path(course / "solutions", "05-observer")
    broken.write_text(
        _edit(
            broken.read_text(encoding="utf-8"), lambda c: c.remove(_test_cell(c, "observer_gain"))
        ),
        encoding="utf-8",
    )
    with pytest.raises(
        ReleaseError, match=r"05-observer.ipynb: no test cell runs .*'observer_gain'"
    ):
        release(course)
    assert path.read_text(encoding="utf-8") == repairable
    # Without the broken one, the step repairs the other and the command says what it wrote.
    shutil.copy2(notebook_path(SOLUTIONS, "05-observer"), broken)
    assert main(["--root", str(course), "--check"]) == 1
    assert path.read_text(encoding="utf-8") == repairable
    assert main(["--root", str(course)]) == 0
    assert path.read_text(encoding="utf-8") == _committed()
    assert release(course) == []


def test_a_folder_that_is_not_an_assignment_and_a_missing_notebook_are_refused(course, capsys):
    (course / "solutions" / "07-double-pendulum").mkdir()
    shutil.copy2(
        notebook_path(SOLUTIONS, ASSIGNMENT),
        course / "solutions" / "07-double-pendulum" / "07-double-pendulum.ipynb",
    )
    notebook_path(course / "solutions", "01-nonlinear-model").unlink()
    assert main(["--root", str(course)]) == 2
    refused = capsys.readouterr().err
    assert "solutions/07-double-pendulum: not an assignment with registered checks" in refused
    assert "01-nonlinear-model: no notebook solutions/01-nonlinear-model" in refused


def test_a_notebook_laid_out_otherwise_is_refused_rather_than_rewritten(course):
    path = notebook_path(course / "solutions", ASSIGNMENT)
    notebook = json.loads(path.read_text(encoding="utf-8"))
    _test_cell(notebook["cells"], "place_gain")["metadata"]["nbgrader"]["points"] = 1
    path.write_text(json.dumps(notebook, indent=2), encoding="utf-8")
    with pytest.raises(ReleaseError, match=r"not laid out as Jupyter and ruff write notebooks"):
        release(course, [ASSIGNMENT])


def test_the_course_has_nothing_for_the_step_to_refuse():
    release(ROOT, check=True)


@pytest.fixture
def course_with_the_package(course):
    """The course with the course package's recorded public cases beside its notebooks."""
    shutil.copytree(records.CASES_DIR, course / public_cases.CASES_FOLDER)
    return course


def test_the_release_records_the_public_cases_of_the_self_checks(course_with_the_package):
    cases = course_with_the_package / public_cases.CASES_FOLDER
    (cases / "05-observer.json").unlink()
    stale = cases / f"{ASSIGNMENT}.json"
    stale.write_text(stale.read_text(encoding="utf-8").replace("-26.6", "-27.6"), encoding="utf-8")
    expected = [
        f"pendlab/selfcheck/cases/{ASSIGNMENT}.json: the public cases of its self-checks "
        "(differs at /checks/1/cases/0/steps/0/accept/0/to/array/0/2)",
        "pendlab/selfcheck/cases/05-observer.json: the public cases of its self-checks (missing)",
    ]
    assert release(course_with_the_package, check=True) == expected
    assert not (cases / "05-observer.json").exists()
    assert release(course_with_the_package) == expected
    for name in (ASSIGNMENT, "05-observer"):
        assert (cases / f"{name}.json").read_bytes() == records.path_of(name).read_bytes()
    assert release(course_with_the_package) == []


def test_a_refused_release_records_no_cases(course_with_the_package):
    cases = course_with_the_package / public_cases.CASES_FOLDER
    (cases / "05-observer.json").unlink()
    broken = notebook_path(course_with_the_package / "solutions", ASSIGNMENT)
    broken.write_text(
        _edit(broken.read_text(encoding="utf-8"), lambda c: c.remove(_test_cell(c, "lqr_gain"))),
        encoding="utf-8",
    )
    with pytest.raises(ReleaseError, match=r"no test cell runs the registered check 'lqr_gain'"):
        release(course_with_the_package)
    assert not (cases / "05-observer.json").exists()


def _graded_how(text: str) -> str:
    cells = json.loads(text)["cells"]
    return next("".join(c["source"]) for c in cells if GRADED_HOW in "".join(c["source"]))


def test_each_notebook_states_the_limits_the_course_s_configuration_sets(tmp_path):
    committed = _committed()
    limits = limits_paragraph(grading_limits(ROOT))
    assert limits in _graded_how(committed), "the committed notebooks state today's limits"
    assert "60 s" in limits
    assert "30 s" in limits
    assert "5 min" in limits
    # another configuration, another paragraph in its place; then nothing more to write
    config = (ROOT / "nbgrader_config.py").read_text()
    (tmp_path / "nbgrader_config.py").write_text(
        config + "\nc.SandboxedGrade.cell_timeout = 90\nc.SandboxedGrade.notebook_timeout = 600\n"
    )
    other = limits_paragraph(grading_limits(tmp_path))
    assert "90 s" in other
    assert "10 min" in other
    text, changes = sync_notebook(
        committed, ASSIGNMENT, checks_for(ASSIGNMENT), name=NAME, limits=other
    )
    assert len(changes) == 1
    assert other in _graded_how(text)
    assert limits not in _graded_how(text)
    again = sync_notebook(text, ASSIGNMENT, checks_for(ASSIGNMENT), name=NAME, limits=other)
    assert again == (text, [])
    # with no configuration, the grader's defaults
    assert grading_limits(tmp_path / "nowhere") == grading_limits(ROOT)


def test_a_notebook_that_does_not_say_how_it_is_graded_is_refused():
    def unsaid(cells):
        for cell in cells:
            cell["source"] = [line.replace(GRADED_HOW, "**Grading.**") for line in cell["source"]]

    with pytest.raises(ReleaseError, match="no markdown cell says"):
        sync_notebook(
            _edit(_committed(), unsaid), ASSIGNMENT, checks_for(ASSIGNMENT), name=NAME, limits="x"
        )
