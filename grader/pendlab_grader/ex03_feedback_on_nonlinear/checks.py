"""Checks of exercise 3, state feedback on the nonlinear model: the gains, the loop, a design."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS

from ..base import CheckFailed, graded_check
from ..checks import (
    as_trajectory,
    call,
    catch_outcome,
    describe,
    gain_answer,
    linear_model,
    parameter_sets,
    reference_run,
    rng_for,
    signed,
    unseen_params,
)
from . import spec
from .spec import POLES, T_CAUGHT

ASSIGNMENT = spec.ID


def _stable(A, B, K) -> bool:
    return bool(np.max(np.linalg.eigvals(A - B @ K).real) < 0)


def _require_catch(p, K, angles, who: str) -> None:
    A, B, _ = linear_model(p)
    if not _stable(A, B, K):
        hint = " — −K would: this course uses u = −Kx" if _stable(A, B, -K) else ""
        raise CheckFailed(f"{who} does not stabilise the linearised model of {describe(p)}{hint}")
    for phi0 in angles:
        outcome = catch_outcome(p, K, [0.0, 0.0, phi0, 0.0], t_final=T_CAUGHT)
        start = f"the nonlinear model of {describe(p)} from φ0 = {phi0:g} rad"
        if outcome == "fell":
            raise CheckFailed(f"{who} stabilises the linear model but not {start}: the rod falls")
        if outcome == "diverged":
            raise CheckFailed(
                f"{who} stabilises the linear model but not {start}: the cart runs away"
            )
        if outcome == "unsettled":
            raise CheckFailed(
                f"{who} keeps the rod of {start} up, but it is not upright and still after "
                f"{T_CAUGHT:g} s (|φ| < 0.01 rad, |ω| < 0.05 rad/s): the loop is too slow — "
                "place its poles further left"
            )


@graded_check(ASSIGNMENT, "gains_on_nonlinear")
def check_gains_on_nonlinear(answers, hidden):
    rng = rng_for(f"{ASSIGNMENT}/gains/angles")
    for p in parameter_sets(f"{ASSIGNMENT}/gains", hidden):
        angles = (0.1, 0.2, signed(rng, 0.1, 0.25)) if hidden else (0.1, 0.2)
        where = f"for {describe(p)}"
        K_place = gain_answer(
            call(answers, "place_gain", p, list(POLES), context=where), f"place_gain {where}"
        )
        K_lqr = gain_answer(
            call(answers, "lqr_gain", p, *lqr_weights(), context=where), f"lqr_gain {where}"
        )
        _require_catch(p, K_place, angles, "K from place_gain")
        _require_catch(p, K_lqr, angles, "K from lqr_gain")


def _linear_run(p, K, x0, t):
    A, B, _ = linear_model(p)
    closed = control.ss(A - B @ K, B, np.eye(4), 0)
    return np.asarray(control.initial_response(closed, t, x0).states)


@graded_check(ASSIGNMENT, "simulate_feedback")
def check_simulate_feedback(answers, hidden):
    t = np.linspace(0.0, 8.0, 401)
    cases = [(PRESETS["A"], "place", (0.0, 0.0, 0.5, 0.0))]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/simulate")
        unseen = unseen_params(rng, 2)
        start = rng.uniform(-0.2, 0.2, size=(4, 4))
        cases += [
            (PRESETS["B"], "lqr", (start[0, 0], 0.0, signed(rng, 0.1, 0.3), start[0, 3])),
            (PRESETS["C"], "place", (0.0, start[1, 1] / 2, signed(rng, 0.2, 0.4), 0.0)),
        ]
        cases += [(p, "lqr", (0.0, 0.0, signed(rng, 0.1, 0.3), 0.0)) for p in unseen]
    for p, design, x0 in cases:
        A, B, _ = linear_model(p)
        if design == "place":
            K = control.place(A, B, POLES)
        else:
            K = control.lqr(A, B, *lqr_weights())[0]
        where = f"for {describe(p)} from x0 = ({', '.join(f'{v:g}' for v in x0)})"
        answer = call(
            answers, "simulate_feedback", p, K.copy(), np.array(x0), t.copy(), context=where
        )
        x = as_trajectory(answer, "simulate_feedback(p, K, x0, t)", t.size)
        reference, _, fell = reference_run(p, x0, t, K=K)
        if fell:  # the cases are chosen so that the loop catches the rod
            raise AssertionError(f"reference run fell {where}")
        if not np.allclose(x[:, 0], x0, atol=1e-9):
            raise CheckFailed("the first column of simulate_feedback(p, K, x0, t) is not x0")
        error = np.abs(x - reference)
        if np.all(error <= 1e-3 * (1.0 + np.abs(reference))):
            continue
        if np.max(np.abs(x[2])) >= np.pi / 2:
            raise CheckFailed(
                f"the rod falls in your closed loop {where}, but u = −Kx with this K catches it — "
                "check the sign: the force is u = −K x"
            )
        if np.allclose(x, _linear_run(p, K, x0, t), rtol=1e-3, atol=1e-3):
            raise CheckFailed(
                f"your run {where} is the linearised closed loop; simulate the nonlinear model"
            )
        raise CheckFailed(
            f"your closed loop {where} departs from the nonlinear model under u = −Kx — check the "
            "model, the feedback and the integrator's tolerances (rtol=1e-8, atol=1e-8)"
        )


#: The starts the design must catch, at rest at the origin. From 1.1 rad both gains of exercise 2
#: lose the rod of preset A (the placed one loses every preset's), so the design has to be the
#: student's own; a design that catches these starts on every preset and over the whole unseen
#: range exists (tests/test_ex03_checks.py).
DESIGN_ANGLES = (0.5, 1.1, -1.1)


@graded_check(ASSIGNMENT, "catching_gain")
def check_catching_gain(answers, hidden):
    for p in parameter_sets(f"{ASSIGNMENT}/design", hidden, visible=("A", "C")):
        where = f"for {describe(p)}"
        K = gain_answer(call(answers, "catching_gain", p, context=where), f"catching_gain {where}")
        _require_catch(p, K, DESIGN_ANGLES, "K")
