"""Checks of exercise 6, feedback of the observed state with sensor and actuator noise.

The noise is given as sample sequences on the time grid, linearly interpolated between the grid
points (:mod:`pendlab.noise`), so the grader compares the student's run with its own run on the
very same sequences.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg

from pendlab.noise import noise_sequences
from pendlab.params import PRESETS, Params

from ..base import CheckFailed, graded_check
from ..checks import (
    FASTER_RULE,
    as_array,
    as_observer_gain,
    as_trajectory,
    call,
    describe,
    gain_answer,
    linear_model,
    observer_is_faster,
    parameter_sets,
    rng_for,
    unseen_params,
)
from . import spec
from .answers import observed_loop
from .spec import (
    ACTUATOR_NOISE,
    ESTIMATED,
    GRID,
    KALMAN_ADVANTAGE,
    KALMAN_FROM,
    KALMAN_GRID,
    PLACED_OBSERVER_POLES,
    SENSOR_NOISE,
    SETTLED,
    SIM_GRID,
    T_FINAL,
    X0,
)

ASSIGNMENT = spec.ID


def _noise(label: str, sensor=SENSOR_NOISE, actuator=ACTUATOR_NOISE, grid=GRID):
    seed = int(rng_for(label).integers(2**31))
    return noise_sequences(grid, actuator=actuator, sensor=sensor, seed=seed)


def _gains(answers, p):
    where = f"for {describe(p)}"
    answer = call(answers, "output_feedback_gains", p, context=where)
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        raise CheckFailed("output_feedback_gains(p) should return two arrays: (K, L)")
    K = gain_answer(answer[0], f"K of output_feedback_gains {where}")
    L = as_observer_gain(answer[1], f"L of output_feedback_gains {where}")
    return K, L


def _placed(p: Params):
    A, B, C = linear_model(p)
    K = control.place(A, B, [-1.0, -2.0, -3.0, -4.0])
    L = control.place(A.T, C.T, list(PLACED_OBSERVER_POLES)).T
    return K, L


#: The design check's unseen parameter sets have an upright rod that falls no faster than
#: e^{6 t} (the unstable eigenvalue of A at most 6 1/s): with noise of fixed size, a rod that falls
#: much faster (a short rod on a light cart) cannot be held within the settling band by the
#: designs the task suggests, whatever the student does right (tests/test_checks.py measures it).
FASTEST_FALL = 6.0
#: The design check's noise, (σ_r, σ_φ) and σ_w: with it the design the task suggests (poles
#: {−1 … −4} and {−5 … −8}) stays inside the bands with a margin of 1.6 on every case drawn —
#: the worst of 200 unseen sets reaches 0.63 of a band, of 30 noise draws on preset A 0.40.
DESIGN_NOISE = ((0.0005, 0.0005), 0.05)


def design_cases(hidden: bool) -> list[Params]:
    """The parameter sets of the design check: presets, and one unseen set (hidden)."""
    sets = parameter_sets(f"{ASSIGNMENT}/gains", hidden, n_unseen=0)
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/gains")
        while len(sets) < len(PRESETS) + 1:
            p = unseen_params(rng, 1)[0]
            if np.max(np.linalg.eigvals(linear_model(p)[0]).real) <= FASTEST_FALL:
                sets.append(p)
    return sets


@graded_check(ASSIGNMENT, "output_feedback_gains")
def check_output_feedback_gains(answers, hidden):
    for p in design_cases(hidden):
        noise = _noise(f"{ASSIGNMENT}/gains/noise/{describe(p)}", *DESIGN_NOISE)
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
        x, xhat, _ = observed_loop(p, K, L, X0, GRID, noise.w, noise.eta)
        late = GRID >= T_FINAL - 3.0
        if x.shape[1] != GRID.size:
            raise CheckFailed(
                f"the observed nonlinear loop loses the rod {where} from φ0 = 0.1 rad"
            )
        if np.any(np.max(np.abs(x[:, late]), axis=1) >= SETTLED):
            raise CheckFailed(
                f"the observed nonlinear loop with noise does not settle near upright {where} "
                f"within {T_FINAL - 3:g} s from φ0 = 0.1 rad"
            )
        if np.any(np.max(np.abs(x - xhat)[:, late], axis=1) >= ESTIMATED):
            raise CheckFailed(f"the estimation error x − x̂ does not die out {where}")


def _diagnose(x, xhat, u, reference, where: str) -> None:
    """Name the first of (X, Xhat, U) that differs from the grader's run."""
    for name, mine, theirs in (("X", x, reference[0]), ("Xhat", xhat, reference[1])):
        if not np.all(np.abs(mine - theirs) <= 1e-3 * (1.0 + np.abs(theirs))):
            raise CheckFailed(
                f"{name} differs from the grader's run on the same noise {where} — the plant gets "
                "u = −K x̂ + w, the observer sees y = C x + η and the commanded −K x̂, x̂(0) = 0, "
                "the noise is interpolated linearly between the points of t; use "
                "rtol=1e-7, atol=1e-9"
            )
    if not np.all(np.abs(u - reference[2]) <= 1e-3 * (1.0 + np.abs(reference[2]))):
        raise CheckFailed(
            f"U differs from the grader's run {where}: U is the force the plant gets, −K x̂ + w, "
            "at the times t"
        )


@graded_check(ASSIGNMENT, "simulate_output_feedback")
def check_simulate_output_feedback(answers, hidden):
    grid = SIM_GRID
    cases = [(PRESETS["A"], X0, _noise(f"{ASSIGNMENT}/sim/A", grid=grid))]
    if hidden:
        cases += [
            (
                PRESETS["B"],
                (0.1, 0.0, -0.05, 0.0),
                _noise(f"{ASSIGNMENT}/sim/B", (0.002, 5e-4), 0.2, grid=grid),
            ),
            (
                unseen_params(rng_for(f"{ASSIGNMENT}/sim"), 1)[0],
                X0,
                _noise(f"{ASSIGNMENT}/sim/unseen", SENSOR_NOISE, 0.05, grid=grid),
            ),
        ]
    for p, x0, noise in cases:
        K, L = _placed(p)
        where = f"for {describe(p)} from x0 = ({', '.join(f'{v:g}' for v in x0)})"
        answer = call(
            answers,
            "simulate_output_feedback",
            p,
            K.copy(),
            L.copy(),
            np.array(x0),
            grid.copy(),
            noise.w.copy(),
            noise.eta.copy(),
            context=where,
        )
        if not isinstance(answer, tuple | list) or len(answer) != 3:
            raise CheckFailed("simulate_output_feedback should return three arrays: (X, Xhat, U)")
        x = as_trajectory(answer[0], "X of simulate_output_feedback", grid.size)
        xhat = as_trajectory(answer[1], "Xhat of simulate_output_feedback", grid.size)
        u = as_array(answer[2], "U of simulate_output_feedback").ravel()
        if u.size != grid.size:
            raise CheckFailed(
                f"U has {u.size} values; expected one force per time in t ({grid.size})"
            )
        _diagnose(x, xhat, u, observed_loop(p, K, L, x0, grid, noise.w, noise.eta), where)


def estimation_error(p: Params, L, noise) -> float:
    """Mean squared estimation error ‖x − x̂‖² of the placed loop u = −K x̂ started at rest at
    the upright equilibrium and driven by the noise only, from KALMAN_FROM s on."""
    K, _ = _placed(p)
    x, xhat, _ = observed_loop(p, K, L, np.zeros(4), noise.t, noise.w, noise.eta)
    late = noise.t[: x.shape[1]] >= KALMAN_FROM
    return float(np.mean(np.sum((x - xhat)[:, late] ** 2, axis=0)))


def steady_state_error(p: Params, L, QN, RN) -> float:
    """Linear theory: the trace of the steady-state covariance of e = x − x̂ for the observer L,
    ė = (A − LC) e + B w − L η."""
    A, B, C = linear_model(p)
    F = A - L @ C
    P = scipy.linalg.solve_continuous_lyapunov(F, -(B @ QN @ B.T + L @ RN @ L.T))
    return float(np.trace(P))


def kalman_cases(hidden: bool) -> list[tuple[Params, float, tuple[float, float]]]:
    """(p, σ_w, (σ_r, σ_φ)) of the Kalman check; unseen parameters only where linear theory puts
    the Kalman gain clearly ahead of the placed observer (:data:`KALMAN_ADVANTAGE`)."""
    cases = [(PRESETS["A"], ACTUATOR_NOISE, SENSOR_NOISE)]
    if not hidden:
        return cases
    cases += [(PRESETS["B"], 0.2, (0.002, 5e-4)), (PRESETS["C"], 0.5, (0.001, 0.002))]
    rng = rng_for(f"{ASSIGNMENT}/kalman")
    dt = KALMAN_GRID[1] - KALMAN_GRID[0]
    actuator, sensor = 0.2, (0.005, 0.005)
    QN, RN = np.array([[actuator**2 * dt]]), np.diag(np.square(sensor)) * dt
    while len(cases) < 4:
        p = unseen_params(rng, 1)[0]
        A, B, C = linear_model(p)
        kalman = control.lqe(A, B, C, QN, RN)[0]
        placed = _placed(p)[1]
        ratio = steady_state_error(p, kalman, QN, RN) / steady_state_error(p, placed, QN, RN)
        if ratio <= KALMAN_ADVANTAGE:
            cases.append((p, actuator, sensor))
    return cases


def kalman_noise(p: Params, actuator: float, sensor: tuple[float, float]):
    """The noise sequences of a Kalman case of `p`: drawn for the case, and drawn again until the
    steady-state Kalman gain's estimate beats the placed observer's on them by
    :data:`~.spec.KALMAN_MARGIN`.

    One finite run of the nonlinear loop is a sample: on an unlucky one even the Kalman gain
    may lose to the placed observer. Such a case would fail a correct answer; it is not used.
    """
    rng = rng_for(f"{ASSIGNMENT}/kalman/{describe(p)}")
    A, B, C = linear_model(p)
    placed = _placed(p)[1]
    for _ in range(spec.KALMAN_DRAWS):
        seed = int(rng.integers(2**31))
        noise = noise_sequences(KALMAN_GRID, actuator=actuator, sensor=sensor, seed=seed)
        QN, RN = noise.intensities()
        kalman = control.lqe(A, B, C, QN, RN)[0]
        if estimation_error(p, kalman, noise) <= spec.KALMAN_MARGIN * estimation_error(
            p, placed, noise
        ):
            return noise
    raise AssertionError(
        f"no noise of {spec.KALMAN_DRAWS} drawn for {describe(p)} lets the Kalman gain beat the "
        "placed observer: the case is not one linear theory said it was"
    )


@graded_check(ASSIGNMENT, "kalman_gain")
def check_kalman_gain(answers, hidden):
    for p, actuator, sensor in kalman_cases(hidden):
        noise = kalman_noise(p, actuator, sensor)
        QN, RN = noise.intensities()
        where = f"for {describe(p)}, QN = {QN[0, 0]:.3g}, RN = diag({RN[0, 0]:.3g}, {RN[1, 1]:.3g})"
        answer = call(answers, "kalman_gain", p, QN.copy(), RN.copy(), context=where)
        L = as_observer_gain(answer, f"kalman_gain {where}")
        A, B, C = linear_model(p)
        expected = control.lqe(A, B, C, QN, RN)[0]
        if not np.allclose(L, expected, rtol=1e-3, atol=1e-6 * np.max(np.abs(expected))):
            raise CheckFailed(
                f"L is not the steady-state Kalman gain {where}: the actuator noise enters "
                "through B (control.lqe(A, B, C, QN, RN)), QN is its intensity, RN the sensor's"
            )
