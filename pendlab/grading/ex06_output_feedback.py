"""Checks of exercise 6, feedback of the observed state with sensor and actuator noise."""

from __future__ import annotations

import control
import numpy as np

from ..params import PRESETS, Params
from ..simulate import simulate
from .base import CheckFailed, graded_check
from .checks import (
    FASTER_RULE,
    as_array,
    as_gain,
    as_observer_gain,
    as_trajectory,
    call,
    describe,
    linear_model,
    observer_is_faster,
    parameter_sets,
    rng_for,
    unseen_params,
)

ASSIGNMENT = "06-output-feedback"
T_FINAL = 8.0
#: The start of every graded run: the rod leans, the observer starts from x̂0 = 0.
X0 = (0.0, 0.0, 0.1, 0.0)
SENSOR_NOISE = (0.001, 0.001)
ACTUATOR_NOISE = 0.1
#: Settled over the last 3 s: |r| < 0.1 m, |φ| < 0.02 rad; the estimation error below these.
SETTLED = np.array([0.1, np.inf, 0.02, np.inf])
ESTIMATED = np.array([0.01, 0.05, 0.01, 0.05])


def reference(p: Params, K, L, x0, t, sensor_noise, actuator_noise, seed):
    """The grader's run of the observed loop: :func:`pendlab.simulate.simulate`, accurately."""
    return simulate(
        p,
        x0,
        t[-1],
        K=K,
        observer=L,
        sensor_noise=sensor_noise,
        actuator_noise=actuator_noise,
        seed=seed,
        t_eval=t,
        rtol=1e-8,
        atol=1e-10,
    )


def _gains(answers, p):
    where = f"for {describe(p)}"
    answer = call(answers, "output_feedback_gains", p, context=where)
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        raise CheckFailed("output_feedback_gains(p) should return two arrays: (K, L)")
    K = as_gain(answer[0], f"K of output_feedback_gains {where}")
    L = as_observer_gain(answer[1], f"L of output_feedback_gains {where}")
    return K, L


@graded_check(
    ASSIGNMENT,
    "output_feedback_gains",
    points=2,
    names=("output_feedback_gains",),
    description="with your K and L the noisy nonlinear loop settles and the estimate converges",
)
def check_output_feedback_gains(answers, hidden):
    t = np.linspace(0.0, T_FINAL, 501)
    for p in parameter_sets(f"{ASSIGNMENT}/gains", hidden, n_unseen=1):
        K, L = _gains(answers, p)
        A, B, C = linear_model(p)
        where = f"for {describe(p)}"
        controller = np.linalg.eigvals(A - B @ K)
        observer = np.linalg.eigvals(A - L @ C)
        if np.max(controller.real) >= 0:
            raise CheckFailed(f"A − BK is not stable {where}: check K and the sign of u = −K x̂")
        if np.max(observer.real) >= 0:
            raise CheckFailed(f"A − LC is not stable {where}: check L")
        if not observer_is_faster(observer, controller):
            raise CheckFailed(
                f"the observer is slower than the controller {where}: {FASTER_RULE} (the poles "
                "of A − LC and of A − BK)"
            )
        run = reference(p, K, L, X0, t, SENSOR_NOISE, ACTUATOR_NOISE, seed=2026)
        late = t >= T_FINAL - 3.0
        if run.status != "ok" or run.x.shape[1] != t.size:
            raise CheckFailed(f"the observed nonlinear loop diverges {where} from φ0 = 0.1 rad")
        if np.any(np.max(np.abs(run.x[:, late]), axis=1) >= SETTLED):
            raise CheckFailed(
                f"the observed nonlinear loop with noise does not settle near upright {where} "
                f"within {T_FINAL - 3:g} s from φ0 = 0.1 rad"
            )
        if np.any(np.max(np.abs(run.x - run.xhat)[:, late], axis=1) >= ESTIMATED):
            raise CheckFailed(f"the estimation error x − x̂ does not die out {where}")


def _design(p: Params):
    A, B, C = linear_model(p)
    K = control.place(A, B, [-1.0, -2.0, -3.0, -4.0])
    L = control.place(A.T, C.T, [-5.0, -6.0, -7.0, -8.0]).T
    return K, L


@graded_check(
    ASSIGNMENT,
    "simulate_output_feedback",
    points=3,
    names=("simulate_output_feedback",),
    description="simulate_output_feedback(...) is the reference run with the same noise seed",
)
def check_simulate_output_feedback(answers, hidden):
    t = np.linspace(0.0, T_FINAL, 501)
    cases = [(PRESETS["A"], X0, SENSOR_NOISE, ACTUATOR_NOISE, 1)]
    if hidden:
        cases += [
            (PRESETS["B"], (0.1, 0.0, -0.05, 0.0), (0.002, 0.0005), 0.2, 7),
            (unseen_params(rng_for(f"{ASSIGNMENT}/sim"), 1)[0], X0, SENSOR_NOISE, 0.05, 11),
        ]
    for p, x0, sensor, actuator, seed in cases:
        K, L = _design(p)
        where = f"for {describe(p)}, seed {seed}"
        answer = call(
            answers,
            "simulate_output_feedback",
            p,
            K.copy(),
            L.copy(),
            np.array(x0),
            t.copy(),
            list(sensor),
            actuator,
            seed,
            context=where,
        )
        if not isinstance(answer, tuple | list) or len(answer) != 3:
            raise CheckFailed("simulate_output_feedback should return three arrays: (X, Xhat, U)")
        x = as_trajectory(answer[0], "X of simulate_output_feedback", t.size)
        xhat = as_trajectory(answer[1], "Xhat of simulate_output_feedback", t.size)
        u = as_array(answer[2], "U of simulate_output_feedback").ravel()
        if u.size != t.size:
            raise CheckFailed(f"U has {u.size} values; expected one force per time in t ({t.size})")
        run = reference(p, K, L, x0, t, sensor, actuator, seed)
        for name, mine, theirs in (("X", x, run.x), ("Xhat", xhat, run.xhat), ("U", u, run.u)):
            if not np.all(np.abs(mine - theirs) <= 1e-3 * (1.0 + np.abs(theirs))):
                raise CheckFailed(
                    f"{name} differs from the reference run {where} — pass K, L (as observer), "
                    "both noise levels and the seed to simulate, with rtol=1e-8, atol=1e-10"
                )
