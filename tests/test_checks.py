"""The graded checks: their shared readers, and correct answers passing every check.

The answers (``tests/checks_support.py``) are written the way a student would write them
(python-control, scipy); each assignment's typical mistakes are in ``tests/test_ex0N_checks.py``.
"""

from __future__ import annotations

import subprocess
import sys

import control
import numpy as np
import pytest
from checks_support import (
    CORRECT,
    place_gain,
    run,
    six_digits,
)
from scipy.integrate import solve_ivp

import pendlab
import pendlab_grader
from pendlab import PRESETS, Params, simulate
from pendlab_grader import ASSIGNMENTS, CheckFailed, checks_for
from pendlab_grader import checks as helpers

# -- helpers ---------------------------------------------------------------------------------


class _Unreadable:
    """An answer whose conversion to an array raises something else than TypeError."""

    def __array__(self, *args, **kwargs):
        raise RuntimeError("no")


@pytest.mark.parametrize(
    "value", [[1, 2, 3, 4], np.arange(4.0), np.ones((1, 4)), [[1, 2, 3, 4]], np.matrix(np.ones(4))]
)
def test_gain_answer_accepts_every_reasonable_form(value):
    assert helpers.gain_answer(value).shape == (1, 4)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (None, "forget a `return`"),
        ("K", "string"),
        ([1, 2, 3], r"shape \(3,\)"),
        (np.ones((2, 2)), r"shape \(2, 2\)"),
        (np.ones((4, 1)), r"shape \(4, 1\), a column; expected \(1, 4\).*did you transpose\?"),
        ([[1], [2], [3], [4]], "did you transpose"),
        ([1.0, np.nan, 0, 0], "NaN"),
        ({"K": 1}, "cannot be read"),
        (object(), "cannot be read"),
        (_Unreadable(), "cannot be read"),
    ],
)
def test_gain_answer_explains_what_is_wrong(value, match):
    with pytest.raises(CheckFailed, match=match):
        helpers.gain_answer(value)


def test_gain_answer_names_the_whole_lqr_result_also_as_plain_lists():
    sys_ = pendlab.linearize("A")
    result = control.lqr(sys_.A, sys_.B, np.eye(4), 1.0)
    plain = [np.asarray(part).tolist() for part in result]  # as it comes back from a sandbox
    for value in (result, tuple(plain), plain):
        with pytest.raises(
            CheckFailed,
            match=r"^lqr_gain looks like the whole result \(K, S, E\) of control.lqr; "
            "return its first element",
        ):
            helpers.gain_answer(value, "lqr_gain")


def test_gain_answer_accepts_complex_numbers_only_without_imaginary_parts():
    assert helpers.gain_answer(np.arange(4.0) + 0j).dtype == float
    with pytest.raises(CheckFailed, match="complex entries"):
        helpers.gain_answer(np.arange(4.0) + 1j)


def test_as_observer_gain_reports_a_transposed_gain():
    assert helpers.as_observer_gain(np.ones((4, 2))).shape == (4, 2)
    with pytest.raises(CheckFailed, match=r"shape \(2, 4\); expected \(4, 2\) — did you transpose"):
        helpers.as_observer_gain(np.ones((2, 4)))
    with pytest.raises(CheckFailed, match=r"shape \(8,\); expected \(4, 2\)$|expected \(4, 2\)"):
        helpers.as_observer_gain(np.ones(8))


def test_as_trajectory_reports_time_by_state():
    with pytest.raises(CheckFailed, match="did you transpose"):
        helpers.as_trajectory(np.zeros((10, 4)), "X", 10)
    assert helpers.as_trajectory(np.zeros((4, 10)), "X", 10).shape == (4, 10)


def test_as_trajectory_names_the_field_of_a_solver_result():
    t = np.linspace(0.0, 1.0, 11)
    result = solve_ivp(lambda _, x: -x, (0.0, 1.0), np.ones(4), t_eval=t)
    with pytest.raises(CheckFailed, match=r"solve_ivp result; return its array `\.y`"):
        helpers.as_trajectory(result, "X", t.size)
    run = simulate("A", [0, 0, 0.1, 0], 1.0, t_eval=t)
    with pytest.raises(CheckFailed, match=r"Simulation; return its array `\.x`"):
        helpers.as_trajectory(run, "X", t.size)


def test_poles_match_ignores_order_and_rounding_but_not_a_wrong_pole():
    poles = np.array([-1.0, -2.0, -3.0, -4.0])
    assert helpers.poles_match(poles[::-1] * (1 + 1e-5), poles)
    assert not helpers.poles_match([-1.0, -2.0, -3.0, -4.1], poles)
    assert not helpers.poles_match([-1.0, -2.0, -3.0], poles)
    assert not helpers.poles_match([-1.0, -2.0, -3.0, np.nan], poles)


def test_poles_match_compares_repeated_poles_through_the_characteristic_polynomial():
    repeated = [-4.0, -4.0, -6.0, -6.0]
    # A relative perturbation of 1e-8 in the polynomial splits a double pole by ~1e-4·|p|.
    split = np.roots(np.poly(repeated) * (1 + 1e-8 * np.array([0, 1, -1, 1, -1])))
    assert helpers.poles_match(split, repeated)
    assert not helpers.poles_match([-4.0, -4.0, -6.0, -6.5], repeated)


def test_call_turns_every_failure_of_student_code_into_a_check_failure():
    def unfinished(*_):
        raise NotImplementedError()

    def broken(*_):
        return 1 / 0

    answers = pendlab_grader.Answers({"a": unfinished, "b": broken, "c": 3}, ("a", "b", "c", "d"))
    with pytest.raises(CheckFailed, match="not written yet"):
        helpers.call(answers, "a")
    with pytest.raises(CheckFailed, match="ZeroDivisionError"):
        helpers.call(answers, "b")
    with pytest.raises(CheckFailed, match="should be a function"):
        helpers.call(answers, "c")
    with pytest.raises(CheckFailed, match="does not define `d`"):
        helpers.call(answers, "d")


def test_unseen_parameters_are_none_of_the_presets_and_reproducible():
    first = helpers.unseen_params(helpers.rng_for("x"), 5)
    assert first == helpers.unseen_params(helpers.rng_for("x"), 5)
    assert not set(first) & set(PRESETS.values())
    assert all(isinstance(p, Params) for p in first)


def test_converges_tells_a_stabilising_gain_from_a_falling_rod():
    K = place_gain("A", [-1, -2, -3, -4])
    assert helpers.converges("A", K, [0, 0, 0.2, 0])
    assert not helpers.converges("A", -K, [0, 0, 0.2, 0])
    assert not helpers.converges("A", K, [0, 0, 0.2, 0], u_max=0.05)


@pytest.mark.process
def test_grading_imports_without_nbgrader():
    code = (
        "import sys; sys.modules['nbgrader'] = None\n"
        "import importlib, pendlab_grader.assignments as g\n"
        "for module in g.ASSIGNMENTS.values():\n"
        "    for part in ('spec', 'checks', 'answers', 'public'):\n"
        "        importlib.import_module(f'{module}.{part}')\n"
        "assert 'nbgrader' not in [m.split('.')[0] for m in sys.modules if sys.modules[m]]\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- every check: correct answers pass, visible and hidden -----------------------------------


def _all_checks():
    for assignment in ASSIGNMENTS:
        for grade_id, graded in checks_for(assignment).items():
            if set(graded.names) <= set(CORRECT):
                yield assignment, grade_id


def test_every_registered_check_is_exercised_here():
    registered = {(a, g) for a in ASSIGNMENTS for g in checks_for(a)}
    assert set(_all_checks()) == registered


@pytest.mark.parametrize(("assignment", "grade_id"), list(_all_checks()))
@pytest.mark.parametrize("hidden", [False, True])
def test_correct_answers_pass(assignment, grade_id, hidden):
    run(assignment, grade_id, hidden)


@pytest.mark.parametrize("name", ["place_gain", "lqr_gain", "observer_gain"])
def test_gains_copied_with_six_significant_digits_pass(name):
    assignment = "05-observer" if name == "observer_gain" else "02-state-feedback"
    run(assignment, name, True, **{name: six_digits(CORRECT[name])})
