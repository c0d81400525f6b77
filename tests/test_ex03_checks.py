"""The checks of exercise 3, feedback on the nonlinear model: each typical mistake is named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from checks_support import (
    _linear,
    catching_gain,
    fails,
    lqr_gain,
    place_gain,
    run,
    simulate_feedback,
)
from scipy.integrate import solve_ivp

from pendlab import PRESETS
from pendlab_grader import CheckFailed
from pendlab_grader import checks as helpers

ROOT = Path(__file__).resolve().parents[1]


def test_closed_loop_with_u_plus_kx_is_named():
    def plus(p, K, x0, t):
        return simulate_feedback(p, -np.asarray(K), x0, t)

    fails(
        "03-feedback-on-nonlinear", "simulate_feedback", False, "u = −K x", simulate_feedback=plus
    )


def test_linearised_closed_loop_instead_of_the_nonlinear_one_is_named():
    def linear(p, K, x0, t):
        A, B, _ = _linear(p)
        closed = A - B @ np.asarray(K).reshape(1, 4)
        return solve_ivp(lambda _, x: closed @ x, (t[0], t[-1]), x0, t_eval=t, rtol=1e-9).y

    fails(
        "03-feedback-on-nonlinear",
        "simulate_feedback",
        False,
        "linearised closed loop",
        simulate_feedback=linear,
    )


def test_slow_poles_keep_the_rod_up_but_are_named_too_slow_not_unstable():
    # With these poles the nonlinear loop keeps the rod of preset A up from 0.5 rad and brings
    # it upright only later than 15 s: it must not be told that it fails to stabilise it.
    K = place_gain("A", [-0.3, -0.4, -0.5, -0.6])
    t = np.linspace(0.0, 60.0, 61)
    _, _, fell = helpers.reference_run("A", [0, 0, 0.5, 0], t, K=K)
    assert not fell
    with pytest.raises(CheckFailed) as failure:
        run("03-feedback-on-nonlinear", "catching_gain", False, catching_gain=lambda p, K=K: K)
    message = str(failure.value)
    assert "not the nonlinear model" not in message
    assert "keeps the rod of the nonlinear model of preset A from φ0 = 0.5 rad up" in message
    assert "not upright and still after 15 s" in message
    assert "too slow" in message


def test_a_gain_under_which_the_rod_falls_is_named_so():
    fails(
        "03-feedback-on-nonlinear",
        "catching_gain",
        False,
        r"stabilises the linear model but not the nonlinear model of preset A from φ0 = 0.5 rad: "
        "the rod falls",
        catching_gain=lambda p: place_gain(p, [-0.01, -0.02, -0.03, -0.04]),
    )


def test_catch_outcome_tells_caught_fallen_runaway_and_unsettled_apart():
    def outcome(poles, phi0):
        return helpers.catch_outcome("A", place_gain("A", poles), [0, 0, phi0, 0])

    assert outcome([-1, -2, -3, -4], 0.5) == "caught"
    assert outcome([-0.3, -0.4, -0.5, -0.6], 0.2) == "unsettled"
    assert outcome([-0.2, -0.3, -0.4, -0.5], 1.0) == "fell"
    assert outcome([-0.2, -0.3, -0.4, -0.5], 0.5) == "diverged"
    assert helpers.converges("A", place_gain("A", [-1, -2, -3, -4]), [0, 0, 0.5, 0])
    assert not helpers.converges("A", place_gain("A", [-0.3, -0.4, -0.5, -0.6]), [0, 0, 0.2, 0])


@pytest.mark.parametrize(
    "design",
    [
        lambda p: place_gain(p, [-1, -2, -3, -4]),
        lambda p: lqr_gain(p, np.eye(4), 1.0),
    ],
    ids=["placed", "lqr"],
)
def test_both_gains_of_exercise_2_lose_the_rod_in_the_self_check(design):
    # The design task is real: neither of exercise 2's gains earns its points, visibly.
    fails(
        "03-feedback-on-nonlinear",
        "catching_gain",
        False,
        "preset A from φ0 = 1.1 rad: the rod falls",
        catching_gain=design,
    )


def test_the_task_states_the_range_the_grader_draws_from():
    notebook = json.loads(
        (ROOT / "solutions/03-feedback-on-nonlinear/03-feedback-on-nonlinear.ipynb").read_text()
    )
    text = " ".join(" ".join("".join(cell["source"]).split()) for cell in notebook["cells"])
    assert helpers.unseen_in_words() in text


@pytest.mark.slow
def test_the_graders_design_catches_every_parameter_set_with_a_margin():
    # A design that meets the task must exist on every parameter set the check may draw: the
    # grader's catches from ±1.15 rad, beyond the task's ±1.1 rad, on the presets and 60 unseen
    # sets, while exercise 2's LQR gain loses some of them from 1.1 rad.
    sets = list(PRESETS.values()) + helpers.unseen_params(np.random.default_rng(3), 60)
    lost = 0
    for p in sets:
        K = catching_gain(p)
        for phi0 in (1.15, -1.15, 0.5):
            assert helpers.converges(p, K, [0.0, 0.0, phi0, 0.0]), (p, phi0)
        lost += not helpers.converges(p, lqr_gain(p, np.eye(4), 1.0), [0.0, 0.0, 1.1, 0.0])
    assert lost >= 10


def test_wrong_sign_gains_are_named_on_the_nonlinear_model():
    fails(
        "03-feedback-on-nonlinear",
        "gains_on_nonlinear",
        False,
        "does not stabilise the linearised model of preset A — −K would",
        place_gain=lambda p, poles: -place_gain(p, poles),
    )
