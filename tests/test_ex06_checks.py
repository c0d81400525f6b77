"""The checks of exercise 6, output feedback with noise: each typical mistake is named."""

from __future__ import annotations

import block_diagrams
import control
import numpy as np
import pytest
from checks_support import (
    _linear,
    fails,
    kalman_gain,
    observer_gain,
    output_feedback_gains,
    place_gain,
    run,
    simulate_output_feedback,
)
from scipy.integrate import solve_ivp

import pendlab
from pendlab import PRESETS, simulate
from pendlab_grader import checks as helpers


def test_an_observer_slower_than_the_controller_is_named():
    def slow_observer(p):
        return place_gain(p, [-1, -2, -3, -4]), observer_gain(p, [-0.5, -0.6, -0.7, -0.8])

    fails(
        "06-output-feedback",
        "output_feedback_gains",
        False,
        "observer is slower",
        output_feedback_gains=slow_observer,
    )


def test_a_transposed_observer_gain_is_named_in_the_design():
    def transposed(p):
        K, L = output_feedback_gains(p)
        return K, L.T

    fails(
        "06-output-feedback",
        "output_feedback_gains",
        False,
        "did you transpose",
        output_feedback_gains=transposed,
    )


@pytest.mark.parametrize(
    ("mistake", "match"),
    [
        ({"feed_back": "state"}, "X differs"),  # K applied to x instead of x̂
        ({"noise_on": "state"}, "differs from the grader's run"),  # noise added to the state
        ({"observer_y": "clean"}, "differs from the grader's run"),  # the observer without η
    ],
)
def test_mistakes_in_the_observed_loop_differ_from_the_reference(mistake, match):
    def wrong(p, K, L, x0, t, w, eta):
        return simulate_output_feedback(p, K, L, x0, t, w, eta, **mistake)

    fails(
        "06-output-feedback",
        "simulate_output_feedback",
        False,
        match,
        simulate_output_feedback=wrong,
    )


def test_noise_held_instead_of_interpolated_differs():
    def held(p, K, L, x0, t, w, eta):
        # zero-order hold of the samples: not the convention the task states
        steps = np.linspace(t[0], t[-1], 20 * (t.size - 1) + 1)
        index = np.minimum(np.searchsorted(t, steps, side="right") - 1, t.size - 1)
        X, Xhat, _ = simulate_output_feedback(p, K, L, x0, steps, w[index], eta[:, index])
        pick = np.arange(0, steps.size, 20)
        return X[:, pick], Xhat[:, pick], -(np.asarray(K) @ Xhat[:, pick])[0] + w

    fails(
        "06-output-feedback",
        "simulate_output_feedback",
        False,
        "differs",
        simulate_output_feedback=held,
    )


def test_a_loop_that_delegates_to_pendlab_simulate_is_told_to_build_it():
    def delegated(p, K, L, x0, t, w, eta):
        run = simulate(p, x0, t[-1], K=K, observer=L, t_eval=t)
        return run.x, run.xhat, run.u

    fails(
        "06-output-feedback",
        "simulate_output_feedback",
        False,
        "exercise 6 asks you to build this loop yourself",
        simulate_output_feedback=delegated,
    )


def test_the_kalman_gain_for_swapped_intensities_fails():
    fails(
        "06-output-feedback",
        "kalman_gain",
        False,
        "not the steady-state Kalman gain",
        kalman_gain=lambda p, QN, RN: kalman_gain(p, RN[:1, :1], np.eye(2) * QN[0, 0]),
    )
    fails(
        "06-output-feedback",
        "kalman_gain",
        False,
        "did you transpose",
        kalman_gain=lambda p, QN, RN: kalman_gain(p, QN, RN).T,
    )


@pytest.mark.slow
def test_the_kalman_gain_beats_the_placed_observer_on_every_case_drawn():
    # The check keeps only noise on which the Kalman gain wins by the margin: so a correct
    # answer, within the check's 1e-3 of it, wins too, on every case it meets.
    from pendlab_grader.ex06_output_feedback import checks as ex06

    for p, actuator, sensor in ex06.kalman_cases(True):
        noise = ex06.kalman_noise(p, actuator, sensor)
        L = kalman_gain(p, *noise.intensities())
        kalman = ex06.estimation_error(p, L * (1 + 1e-3), noise)
        placed = ex06.estimation_error(p, ex06._placed(p)[1], noise)
        assert kalman < placed, (p, kalman / placed)


def test_noise_on_which_even_the_kalman_gain_loses_is_drawn_again(monkeypatch):
    # One finite run is a sample: on an unlucky one the Kalman gain loses to the placed
    # observer, and a correct answer would fail. Such noise is drawn again; if it never wins,
    # the case itself is wrong, and that is the grader's error, not the student's.
    from pendlab_grader.ex06_output_feedback import checks as ex06

    runs = []

    def error(p, L, noise):
        drawn = float(noise.w[1])  # which sequence this is
        runs.append(drawn)
        placed = np.allclose(L, ex06._placed(p)[1])
        return 1.0 if placed else (2.0 if drawn == runs[0] else 0.5)

    monkeypatch.setattr(ex06, "estimation_error", error)
    noise = ex06.kalman_noise(PRESETS["A"], 0.1, (0.001, 0.001))
    assert float(noise.w[1]) != runs[0]  # the first draw lost and was not used
    monkeypatch.setattr(ex06, "estimation_error", lambda p, L, noise: 1.0)
    with pytest.raises(AssertionError, match="no noise of 20 drawn"):
        ex06.kalman_noise(PRESETS["A"], 0.1, (0.001, 0.001))


def test_the_graders_observed_loop_agrees_with_a_tight_adaptive_integration():
    # observed_loop integrates with classical Runge–Kutta between the grid points, where the
    # interpolated noise is a straight line; compare with DOP853 at rtol = 1e-12 per interval.
    from pendlab_grader.ex06_output_feedback.answers import observed_loop
    from pendlab_grader.ex06_output_feedback.checks import SIM_GRID, X0, _placed

    p = PRESETS["B"]
    K, L = _placed(p)
    t = SIM_GRID
    noise = pendlab.noise_sequences(t, actuator=0.3, sensor=(2e-3, 2e-3), seed=5)
    X, Xhat, _ = observed_loop(p, K, L, X0, t, noise.w, noise.eta)
    A, B, C = _linear(p)
    z = np.r_[X0, np.zeros(4)]
    tight = [z]
    for i in range(t.size - 1):

        def rhs(time, z, i=i):
            s = (time - t[i]) / (t[i + 1] - t[i])
            w = noise.w[i] + s * (noise.w[i + 1] - noise.w[i])
            eta = noise.eta[:, i] + s * (noise.eta[:, i + 1] - noise.eta[:, i])
            x, xhat = z[:4], z[4:]
            u = -(K @ xhat).item()
            observer = A @ xhat + B[:, 0] * u + L @ (C @ x + eta - C @ xhat)
            return np.r_[pendlab.dynamics(x, u + w, p), observer]

        z = solve_ivp(rhs, (t[i], t[i + 1]), z, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        tight.append(z)
    tight = np.array(tight).T
    np.testing.assert_allclose(np.r_[X, Xhat], tight, rtol=1e-6, atol=1e-7)


@pytest.mark.slow
def test_the_suggested_design_holds_every_unseen_set_the_design_check_may_draw():
    # The design check draws its unseen set per student: the design the task suggests must stay
    # inside the settling bands with a margin on every set the draw admits, with fresh noise.
    from pendlab_grader.ex06_output_feedback import checks as ex06
    from pendlab_grader.ex06_output_feedback.answers import observed_loop

    rng = np.random.default_rng(2027)
    drawn = 0
    while drawn < 40:
        p = helpers.unseen_params(rng, 1)[0]
        A, _, _ = _linear(p)
        if np.max(np.linalg.eigvals(A).real) > ex06.FASTEST_FALL:
            continue
        drawn += 1
        K, L = output_feedback_gains(p)
        sensor, actuator = ex06.DESIGN_NOISE
        noise = pendlab.noise_sequences(
            ex06.GRID, actuator=actuator, sensor=sensor, seed=int(rng.integers(2**31))
        )
        x, xhat, _ = observed_loop(p, K, L, ex06.X0, ex06.GRID, noise.w, noise.eta)
        late = ex06.GRID >= ex06.T_FINAL - 3.0
        assert x.shape[1] == ex06.GRID.size, p
        assert np.all(np.max(np.abs(x[:, late]), axis=1) < 0.8 * ex06.SETTLED), p
        assert np.all(np.max(np.abs(x - xhat)[:, late], axis=1) < 0.8 * ex06.ESTIMATED), p


@pytest.mark.slow
def test_block_diagram_routes_pass():
    namespace = {"np": np, "control": control, "pendlab": pendlab}
    exec(block_diagrams.SIMULATE_SATURATED, namespace)
    exec(block_diagrams.SIMULATE_OUTPUT_FEEDBACK, namespace)
    run("04-saturation", "simulate_saturated", True, **namespace)
    run("06-output-feedback", "simulate_output_feedback", False, **namespace)


def test_a_kalman_gain_taken_from_pendlabs_helper_is_told_to_compute_it():
    def delegated(p, QN, RN):
        sys = pendlab.linearize(p)
        return pendlab.observer.kalman_gain(sys.A, sys.C, QN, RN, G=sys.B)

    fails(
        "06-output-feedback",
        "kalman_gain",
        False,
        r"pendlab\.observer\.kalman_gain is not available here: exercise 6 asks you to compute",
        kalman_gain=delegated,
    )
