"""Checks of exercise 2, state feedback on the linearised model: pole placement and LQR."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS

from ..base import graded_check
from ..checks import (
    FROM_P,
    call,
    describe,
    diagnosed,
    drawn_poles,
    drawn_weights,
    gain_answer,
    linear_model,
    parameter_sets,
    poles_match,
    rng_for,
)
from . import spec
from .spec import DRAWN_POLES, POLES

ASSIGNMENT = spec.ID


def _place_gain(answers, p, poles):
    answer = call(answers, "place_gain", p, list(poles), context=f"for {describe(p)}")
    return gain_answer(answer, f"place_gain(p, poles) for {describe(p)}")


def _diagnose_gain(K, p, A, B, wanted_poles=None):
    """Why K is not the requested gain: a student-actionable phrase, or None if nothing fits."""
    if wanted_poles is not None and poles_match(np.linalg.eigvals(A + B @ K), wanted_poles):
        return "these poles are placed for u = +Kx; this course uses u = −Kx (negate K)"
    if poles_match(np.linalg.eigvals(A - B @ K), np.linalg.eigvals(A)):
        return "A − BK still has the poles of the open loop: K does not move them"
    A_a, B_a, _ = linear_model("A")
    if (
        p != PRESETS["A"]
        and wanted_poles is not None
        and poles_match(np.linalg.eigvals(A_a - B_a @ K), wanted_poles)
    ):
        return f"K is right for preset A but not for {describe(p)} — {FROM_P}"
    return None


@graded_check(ASSIGNMENT, "place_gain")
def check_place_gain(answers, hidden):
    rng = rng_for(f"{ASSIGNMENT}/place/poles")
    for p in parameter_sets(f"{ASSIGNMENT}/place", hidden):
        A, B, _ = linear_model(p)
        pole_sets = [POLES, drawn_poles(rng, *DRAWN_POLES)] if hidden else [POLES]
        for poles in pole_sets:
            K = _place_gain(answers, p, poles)
            if poles_match(np.linalg.eigvals(A - B @ K), poles):
                continue
            why = _diagnose_gain(K, p, A, B, poles)
            raise diagnosed(
                why
                or f"the closed-loop poles of A − BK are not the requested ones for {describe(p)}"
            )


@graded_check(ASSIGNMENT, "lqr_gain")
def check_lqr_gain(answers, hidden):
    rng = rng_for(f"{ASSIGNMENT}/lqr/weights")
    for p in parameter_sets(f"{ASSIGNMENT}/lqr", hidden):
        A, B, _ = linear_model(p)
        weights = [lqr_weights(), drawn_weights(rng)] if hidden else [lqr_weights()]
        for Q, R in weights:
            answer = call(answers, "lqr_gain", p, Q.copy(), R, context=f"for {describe(p)}")
            K = gain_answer(answer, f"lqr_gain(p, Q, R) for {describe(p)}")
            expected = control.lqr(A, B, Q, R)[0]
            if np.linalg.norm(K - expected) <= 1e-4 * np.linalg.norm(expected):
                continue
            raise diagnosed(_lqr_diagnosis(K, p, A, B, Q, R, expected))


def _lqr_diagnosis(K, p, A, B, Q, R, expected):
    def close(a, b):
        return np.linalg.norm(a - b) <= 1e-4 * np.linalg.norm(b)

    if close(-K, expected):
        return "this gain is for u = +Kx; this course uses u = −Kx (negate K)"
    A_a, B_a, _ = linear_model("A")
    if p != PRESETS["A"] and close(K, control.lqr(A_a, B_a, Q, R)[0]):
        return f"K is the LQR gain of preset A, not of {describe(p)} — {FROM_P}"
    Q_course, R_course = lqr_weights()
    if not (np.allclose(Q, Q_course) and R_course == R) and close(
        K, control.lqr(A, B, Q_course, R_course)[0]
    ):
        return "K is the LQR gain for Q = I, R = 1, not for the Q and R passed to lqr_gain"
    if np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
        return f"A − BK is not stable for {describe(p)}, so K cannot be the LQR gain"
    return (
        f"K stabilises the loop for {describe(p)} but is not the LQR gain of the Q and R passed "
        "in — check which weight goes where in the Riccati equation"
    )
