"""Checks of exercise 4, saturation: the saturated loop and the largest angle it still catches."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS, Params

from ..base import CheckFailed, graded_check
from ..checks import (
    as_array,
    as_trajectory,
    call,
    converges,
    describe,
    linear_model,
    reference_run,
    rng_for,
    signed,
    unseen_params,
)
from . import spec
from .spec import FALLING_START, POLES, T_FINAL

ASSIGNMENT = spec.ID


def gain(p: Params, design: str) -> np.ndarray:
    """The pole-placement ({−1, −2, −3, −4}) or LQR (Q = I₄, R = 1) gain of the upright model."""
    A, B, _ = linear_model(p)
    if design == "place":
        return control.place(A, B, POLES)
    return control.lqr(A, B, *lqr_weights())[0]


def _unseen() -> Params:
    return unseen_params(rng_for(f"{ASSIGNMENT}/unseen"), 1)[0]


def _where(p, design, u_max) -> str:
    return f"for {describe(p)}, the {design} gain and u_max = {u_max:g} N"


def _columns(answer, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X and U of an answer, shapes (4, k) and (k,): k = len(t), or fewer if the run stopped at
    a fall."""
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        raise CheckFailed("simulate_saturated should return two arrays: (X, U)")
    x = as_array(answer[0], "X of simulate_saturated")
    if not (x.ndim == 2 and x.shape[0] == 4 and 1 <= x.shape[1] <= t.size):
        x = as_trajectory(x, "X of simulate_saturated", t.size)
    u = as_array(answer[1], "U of simulate_saturated").ravel()
    if u.size != x.shape[1]:
        expected = "one force per time in t" if x.shape[1] == t.size else "one per column of X"
        raise CheckFailed(f"U has {u.size} values; expected {expected} ({x.shape[1]})")
    return x, u


def _where_it_ends(x: np.ndarray, t: np.ndarray, valid: int, fell: bool, where: str) -> None:
    """Fail unless the run ends where the grader's does: at the end of t, or within one time of
    the fall (the grader's run has `valid` times before it)."""
    if fell and x.shape[1] == t.size:
        raise CheckFailed(
            f"the rod falls {where}, but your run goes on to the end of t: stop it when the rod "
            "falls (a terminal event at |φ| = π/2), so that fewer columns come back"
        )
    if not fell and x.shape[1] < t.size:
        raise CheckFailed(
            f"your run {where} stops after t = {t[x.shape[1] - 1]:.2f} s, but u = sat(−K x) "
            "catches the rod there — check the model, the clipping and the tolerances"
        )
    if fell and abs(x.shape[1] - valid) > 1:
        raise CheckFailed(
            f"your run {where} stops after t = {t[x.shape[1] - 1]:.2f} s, but the rod falls "
            f"after t = {t[valid - 1]:.2f} s: stop it at |φ| = π/2, with the event terminal"
        )


@graded_check(ASSIGNMENT, "simulate_saturated")
def check_simulate_saturated(answers, hidden):
    t = np.linspace(0.0, 10.0, 501)
    cases = [
        (PRESETS["A"], "place", 2.0, (0.0, 0.0, 0.15, 0.0)),
        (PRESETS["A"], "place", 2.0, (0.0, 0.0, FALLING_START, 0.0)),
    ]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/simulate")
        cases += [
            (PRESETS["B"], "lqr", rng.uniform(4.5, 6.0), (0.0, 0.0, signed(rng, 0.04, 0.08), 0.0)),
            (
                PRESETS["A"],
                "lqr",
                rng.uniform(1.0, 1.5),
                (rng.uniform(-0.1, 0.1), 0.0, signed(rng, 0.05, 0.1), 0.0),
            ),
            (_unseen(), "place", rng.uniform(2.5, 4.0), (0.0, 0.0, signed(rng, 0.02, 0.05), 0.0)),
            # a start far outside what the limit can catch: the rod falls
            (PRESETS["B"], "lqr", rng.uniform(4.5, 6.0), (0.0, 0.0, signed(rng, 0.3, 0.5), 0.0)),
        ]
    for p, design, u_max, x0 in cases:
        K = gain(p, design)
        where = _where(p, design, u_max)
        answer = call(
            answers, "simulate_saturated", p, K.copy(), np.array(x0), u_max, t.copy(), context=where
        )
        x, u = _columns(answer, t)
        if np.max(np.abs(u)) > u_max * (1 + 1e-6) + 1e-9:
            raise CheckFailed(f"the applied force exceeds u_max {where}")
        if not np.allclose(u, np.clip(-(K @ x)[0], -u_max, u_max), rtol=1e-3, atol=1e-3 * u_max):
            raise CheckFailed(f"U is not the saturated force sat(−K x) of your own run {where}")
        reference, _, fell = reference_run(p, x0, t, K=K, u_max=u_max)
        valid = int(np.count_nonzero(np.isfinite(reference[0])))
        _where_it_ends(x, t, valid, fell, where)
        k = min(x.shape[1], valid)
        x, reference = x[:, :k], reference[:, :k]
        if np.all(np.abs(x - reference) <= 1e-3 * (1.0 + np.abs(reference))):
            continue
        unsaturated, _, _ = reference_run(p, x0, t, K=K)
        unsaturated = unsaturated[:, :k]
        if np.all(np.abs(x - unsaturated) <= 1e-3 * (1.0 + np.abs(unsaturated))):
            raise CheckFailed(
                f"your plant is driven by the unsaturated force −K x {where}: the Saturation "
                "block belongs between the gain and the plant, so the plant gets sat(−K x)"
            )
        raise CheckFailed(
            f"your saturated loop {where} departs from the nonlinear model under "
            "u = sat(−K x) — check the model, the clipping and the tolerances"
        )


def largest_angle(p: Params, K: np.ndarray, u_max: float, *, tol: float = 1e-3) -> float:
    """The grader's bisection: the largest φ0 (at rest) that u = sat(−K x) still catches, as
    the lower end of the final interval (an angle known to be caught)."""
    low, high = 0.0, np.pi / 2
    if not converges(p, K, [0.0, 0.0, 1e-3, 0.0], u_max=u_max, t_final=T_FINAL):
        return 0.0
    while high - low > tol:
        middle = 0.5 * (low + high)
        if converges(p, K, [0.0, 0.0, middle, 0.0], u_max=u_max, t_final=T_FINAL):
            low = middle
        else:
            high = middle
    return low


@graded_check(ASSIGNMENT, "largest_angle")
def check_largest_angle(answers, hidden):
    cases = [(PRESETS["A"], "lqr", 2.0)]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/largest")
        cases += [
            (PRESETS["B"], "place", rng.uniform(4.0, 6.0)),
            (_unseen(), "lqr", rng.uniform(2.5, 4.0)),
        ]
    for p, design, u_max in cases:
        K = gain(p, design)
        where = _where(p, design, u_max)
        answer = call(answers, "largest_angle", p, K.copy(), u_max, context=where)
        angle = as_array(answer, f"largest_angle {where}")
        if angle.size != 1:
            raise CheckFailed(
                f"largest_angle should return one angle [rad]; got shape {angle.shape}"
            )
        angle = angle.item()
        expected = largest_angle(p, K, u_max)
        if abs(angle - expected) <= 0.01 + 0.02 * expected:
            continue
        if angle > expected:
            raise CheckFailed(
                f"the saturated loop does not catch the rod from your angle {where}: do you "
                "decide with `caught` after T_FINAL = 15 s of simulate_saturated, and return "
                "the lower end of the final interval?"
            )
        raise CheckFailed(
            f"the saturated loop still catches the rod from angles larger than yours {where} — "
            "bisect until the interval is below 0.001 rad"
        )
