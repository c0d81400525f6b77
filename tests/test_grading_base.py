"""The registry's own guarantees: unknown names, missing answers, and no in-kernel autograding."""

import pytest

from pendlab_grader import base


def test_unknown_assignment_and_grade_id():
    with pytest.raises(ValueError, match=r"unknown assignment '07-missing'"):
        base.checks_for("07-missing")
    with pytest.raises(ValueError, match=r"has no graded check 'nope'"):
        base.run_check("02-state-feedback", "nope", {})


def test_a_missing_answer_names_what_to_write():
    with pytest.raises(base.CheckFailed, match=r"does not define `place_gain`"):
        base.run_check("02-state-feedback", "place_gain", {})


def test_run_check_refuses_to_score_inside_nbgraders_autograde_kernel(monkeypatch):
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    with pytest.raises(RuntimeError, match=r"did not install pendlab's sandboxed grader"):
        base.run_check("02-state-feedback", "place_gain", {})


def test_run_check_still_works_for_nbgrader_validate(monkeypatch):
    monkeypatch.setenv("NBGRADER_EXECUTION", "validate")
    with pytest.raises(base.CheckFailed, match=r"does not define `place_gain`"):
        base.run_check("02-state-feedback", "place_gain", {})
