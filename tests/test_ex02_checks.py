"""The checks of exercise 2, state feedback: each typical mistake is named."""

from __future__ import annotations

import control
import numpy as np
import pytest
from checks_support import (
    _linear,
    fails,
    lqr_gain,
    place_gain,
    run,
)

from pendlab_grader import CheckFailed


def test_wrong_sign_of_k_is_named():
    fails(
        "02-state-feedback",
        "place_gain",
        False,
        r"u = \+Kx; this course uses u = −Kx",
        place_gain=lambda p, poles: -place_gain(p, poles),
    )
    fails(
        "02-state-feedback",
        "lqr_gain",
        False,
        r"u = \+Kx",
        lqr_gain=lambda p, Q, R: -lqr_gain(p, Q, R),
    )


def test_a_gain_that_leaves_the_open_loop_poles_is_named():
    fails(
        "02-state-feedback",
        "place_gain",
        False,
        "poles of the open loop",
        place_gain=lambda p, poles: np.zeros((1, 4)),
    )


def test_other_poles_than_requested_fail_without_revealing_them():
    def other(p, poles):
        return place_gain(p, [-1, -2, -3, -5])

    with pytest.raises(CheckFailed, match="not the requested ones") as info:
        run("02-state-feedback", "place_gain", False, place_gain=other)
    assert "-4" not in str(info.value)
    assert "−4" not in str(info.value)


def test_numbers_hard_coded_for_preset_a_pass_the_self_check_but_not_the_hidden_one():
    K_a = place_gain("A", [-1, -2, -3, -4])
    K_lqr = lqr_gain("A", np.eye(4), 1.0)
    run("02-state-feedback", "place_gain", False, place_gain=lambda p, poles: K_a)
    fails("02-state-feedback", "place_gain", True, "preset A", place_gain=lambda p, poles: K_a)
    run("02-state-feedback", "lqr_gain", False, lqr_gain=lambda p, Q, R: K_lqr)
    fails(
        "02-state-feedback",
        "lqr_gain",
        True,
        "preset A|Q = I, R = 1",
        lqr_gain=lambda p, Q, R: K_lqr,
    )


def test_gain_of_preset_a_on_other_parameters_is_named():
    fails(
        "02-state-feedback",
        "place_gain",
        True,
        "right for preset A but not for preset B",
        place_gain=lambda p, poles: place_gain("A", poles),
    )


def test_ignoring_q_and_r_fails_the_hidden_weights():
    def fixed_weights(p, Q, R):
        return lqr_gain(p, np.eye(4), 1.0)

    run("02-state-feedback", "lqr_gain", False, lqr_gain=fixed_weights)
    fails("02-state-feedback", "lqr_gain", True, "Q = I, R = 1", lqr_gain=fixed_weights)


def test_returning_the_whole_lqr_result_is_named():
    def whole(p, Q, R):
        A, B, _ = _linear(p)
        return control.lqr(A, B, Q, R)

    for assignment in ("02-state-feedback", "03-feedback-on-nonlinear"):
        grade_id = "lqr_gain" if assignment.startswith("02") else "gains_on_nonlinear"
        fails(assignment, grade_id, False, r"whole result \(K, S, E\)", lqr_gain=whole)


def test_swapped_weights_fail():
    def swapped(p, Q, R):
        return lqr_gain(p, np.eye(4) * 10.0, 1.0)

    fails("02-state-feedback", "lqr_gain", False, "not the LQR gain", lqr_gain=swapped)
