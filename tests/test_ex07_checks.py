"""The checks of exercise 7, sampled control: each typical mistake is named."""

from __future__ import annotations

import control
import numpy as np
import pytest
from checks_support import (
    CORRECT,
    _linear,
    discrete_lqr_gain,
    discrete_place_gain,
    discretize,
    fails,
    lqr_gain,
    notebook,
    place_gain,
    run,
    simulate_sampled,
    six_digits,
)
from scipy.integrate import solve_ivp

import pendlab
from pendlab import PRESETS, simulate
from pendlab_grader import checks as helpers

SAMPLED = "07-sampled-control"


def _euler_poles(p, T, poles):
    Phi, Gamma = discretize(p, T)
    return control.place(Phi, Gamma, 1.0 + np.asarray(poles) * T)


def _continuous_place(p, T, poles):
    return place_gain(p, poles)


def _continuous_lqr(p, T, Q, R):
    return lqr_gain(p, Q, R)


@pytest.mark.parametrize(
    ("grade_id", "mistake", "match"),
    [
        ("discrete_place_gain", _euler_poles, "at 1 \\+ sT, Euler's approximation"),
        ("discrete_place_gain", _continuous_place, "poles of the continuous loop A − BK"),
        ("discrete_lqr_gain", _continuous_lqr, "continuous LQR gain of \\(A, B\\)"),
    ],
)
def test_a_continuous_design_in_place_of_the_discrete_one_is_named(grade_id, mistake, match):
    fails(SAMPLED, grade_id, False, match, **{grade_id: mistake})


def test_an_euler_sampled_model_is_named():
    def euler(p, T):
        A, B, _ = _linear(p)
        return np.eye(4) + A * T, B * T

    fails(SAMPLED, "discretize", False, "I \\+ A T, Euler's approximation", discretize=euler)


def test_the_sampled_system_itself_is_told_to_give_its_matrices():
    def whole(p, T):
        return control.c2d(pendlab.linearize(p), T, "zoh")

    fails(SAMPLED, "discretize", False, "return its two matrices", discretize=whole)


@pytest.mark.parametrize(
    "answer",
    [
        lambda p, T: tuple(np.asarray(m).tolist() for m in discretize(p, T)),
        lambda p, T: (discretize(p, T)[0], discretize(p, T)[1].ravel()),
    ],
)
def test_the_sampled_model_in_any_array_form_passes(answer):
    run(SAMPLED, "discretize", True, discretize=answer)


@pytest.mark.parametrize("name", ["discrete_place_gain", "discrete_lqr_gain"])
def test_discrete_gains_copied_with_six_significant_digits_and_flat_pass(name):
    run(SAMPLED, name, True, **{name: six_digits(CORRECT[name])})
    run(SAMPLED, name, True, **{name: lambda *args: np.ravel(CORRECT[name](*args)).tolist()})


def test_the_discrete_lqr_weights_share_the_factor_t_or_leave_it_out():
    # Q_d = Q T, R_d = R T, or Q and R as they are: the same gain. One of them alone is not.
    def unscaled(p, T, Q, R):
        return control.dlqr(*discretize(p, T), Q, R)[0]

    def state_only(p, T, Q, R):
        return control.dlqr(*discretize(p, T), Q * T, R)[0]

    run(SAMPLED, "discrete_lqr_gain", True, discrete_lqr_gain=unscaled)
    fails(
        SAMPLED, "discrete_lqr_gain", False, "only one of the weights", discrete_lqr_gain=state_only
    )


def test_discrete_gains_for_preset_a_fail_the_hidden_cases():
    K_place = discrete_place_gain(PRESETS["A"], 0.1, [-1, -2, -3, -4])
    K_lqr = discrete_lqr_gain(PRESETS["A"], 0.1, np.eye(4), 1.0)
    run(SAMPLED, "discrete_place_gain", False, discrete_place_gain=lambda *_: K_place)
    run(SAMPLED, "discrete_lqr_gain", False, discrete_lqr_gain=lambda *_: K_lqr)
    fails(SAMPLED, "discrete_place_gain", True, "not e\\^", discrete_place_gain=lambda *_: K_place)
    fails(
        SAMPLED,
        "discrete_lqr_gain",
        True,
        "not the discrete LQR",
        discrete_lqr_gain=lambda *_: K_lqr,
    )


@pytest.mark.parametrize(
    ("mistake", "match"),
    [
        ({"late": True}, "applies each force one sample late"),
        ({"held": False}, "your force follows the state between the samples"),
    ],
)
def test_mistakes_of_the_sampled_loop_are_named(mistake, match):
    def wrong(p, K, x0, T, n):
        return simulate_sampled(p, K, x0, T, n, **mistake)

    fails(SAMPLED, "simulate_sampled", False, match, simulate_sampled=wrong)


def test_a_late_force_reported_as_the_one_computed_is_named_too():
    def reported(p, K, x0, T, n):
        X, _ = simulate_sampled(p, K, x0, T, n, late=True)
        return X, -(np.asarray(K) @ X[:, :-1])[0]

    fails(SAMPLED, "simulate_sampled", False, "one sample late", simulate_sampled=reported)


def test_a_sampled_loop_pushing_the_wrong_way_is_told_to_check_the_sign():
    def pushing(p, K, x0, T, n):
        return simulate_sampled(p, -np.asarray(K), x0, T, n)

    fails(SAMPLED, "simulate_sampled", False, "check the sign", simulate_sampled=pushing)


def test_a_sampled_loop_with_a_force_for_every_sample_and_plain_lists_passes():
    def with_last(p, K, x0, T, n):
        X, U = simulate_sampled(p, K, x0, T, n)
        return X.tolist(), np.r_[U, -(np.asarray(K) @ X[:, -1])].reshape(1, -1)

    run(SAMPLED, "simulate_sampled", True, simulate_sampled=with_last)


def test_the_sampled_loop_through_python_control_blocks_passes():
    def blocks(p, K, x0, T, n):
        plant = pendlab.nlsys(p)
        X, U = [np.asarray(x0, dtype=float)], []
        for k in range(n):
            u = -(np.asarray(K).reshape(1, 4) @ X[-1]).item()
            period = control.input_output_response(
                plant,
                [k * T, (k + 1) * T],
                u,
                X0=X[-1],
                solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10},
            )
            X.append(period.states[:, -1])
            U.append(u)
        return np.array(X).T, np.array(U)

    run(SAMPLED, "simulate_sampled", False, simulate_sampled=blocks)


def test_a_sampled_loop_that_delegates_to_pendlab_simulate_is_told_to_build_it():
    def delegated(p, K, x0, T, n):
        run_ = simulate(p, x0, n * T, K=K, sample_time=T, t_eval=T * np.arange(n + 1))
        return run_.x, run_.u[:-1]

    fails(
        SAMPLED,
        "simulate_sampled",
        False,
        "pendlab.simulate is not available here: exercise 7 asks you to build this loop",
        simulate_sampled=delegated,
    )


def test_a_sampled_loop_that_delegates_to_pendlabs_held_run_is_told_to_build_it():
    def delegated(p, K, x0, T, n):
        from pendlab.simulation.held import held_run

        gain = np.asarray(K, dtype=float).reshape(4)
        run_ = held_run(p, lambda x: -float(gain @ np.array(x)), x0, T, n)
        return run_.x, run_.u

    fails(
        SAMPLED,
        "simulate_sampled",
        False,
        r"pendlab\.simulation\.held\.held_run is not available here: exercise 7 asks you to",
        simulate_sampled=delegated,
    )


def test_the_bisection_is_graded_with_the_graders_loop_and_gains():
    # A wrong loop or wrong discrete gains cost only their own points: the bisection runs with
    # the grader's versions bound in their place.
    def late(p, K, x0, T, n):
        return simulate_sampled(p, K, x0, T, n, late=True)

    run(
        SAMPLED,
        "largest_sample_period",
        True,
        simulate_sampled=late,
        discrete_place_gain=_euler_poles,
    )


@pytest.mark.parametrize(
    ("answer", "match"),
    [
        (lambda *_: 0.05, "still catches the rod at sample periods longer than yours"),
        (lambda *_: 0.5, "does not catch the rod at your T"),
        (lambda *_: [0.2, 1.2], "one sample period"),
    ],
)
def test_wrong_sample_periods_are_named(answer, match):
    fails(SAMPLED, "largest_sample_period", False, match, largest_sample_period=answer)


def test_a_bisection_that_keeps_the_continuous_gain_fails_the_discrete_cases():
    from pendlab.withholding import withheld
    from pendlab_grader.ex07_sampled_control.answers import sample_period_limit

    def emulating(p, poles, design):
        # The grader's bisection stands for a student's own, outside the rules that withhold
        # pendlab's loops from a student's function.
        with withheld({}):
            return sample_period_limit(p, poles, "continuous")

    run(SAMPLED, "largest_sample_period", False, largest_sample_period=emulating)
    fails(
        SAMPLED, "largest_sample_period", True, "longer than yours", largest_sample_period=emulating
    )


def _held(_t, x, u, p):
    return pendlab.dynamics(x, u, p)


def test_the_graders_sampled_loop_agrees_with_a_tight_adaptive_integration():
    from pendlab_grader.ex07_sampled_control.answers import placed_discrete, sampled_loop

    for p, T, K in (
        (PRESETS["A"], 0.1, placed_discrete("A", 0.1, [-1, -2, -3, -4])),
        (PRESETS["C"], 0.3, place_gain("C", [-1, -2, -3, -4])),
        (PRESETS["B"], 1.2, placed_discrete("B", 1.2, [-1, -2, -3, -4])),
    ):
        n = int(np.ceil(6.0 / T))
        X, U = sampled_loop(p, K, [0.0, 0.0, 0.2, 0.0], T, n)
        x = np.array([0.0, 0.0, 0.2, 0.0])
        for k in range(n):
            u = -(K @ x).item()
            assert abs(U[k] - u) <= 1e-5 * (1.0 + abs(u)), (p, T, k)
            x = solve_ivp(
                _held, (0.0, T), x, method="DOP853", args=(u, p), rtol=1e-12, atol=1e-12
            ).y[:, -1]
            assert np.all(np.abs(X[:, k + 1] - x) <= 1e-5 * (1.0 + np.abs(x))), (p, T, k)


def test_the_graders_sampled_loop_stops_when_the_rod_falls_and_delays_by_whole_samples():
    from pendlab_grader.ex07_sampled_control.answers import sampled_loop

    K = place_gain("A", [-1, -2, -3, -4])
    X, U = sampled_loop("A", K, [0.0, 0.0, 0.2, 0.0], 0.5, 30)  # emulated far beyond its limit
    assert X.shape[1] < 31
    assert U.size == X.shape[1] - 1
    assert np.abs(X[2]).max() < np.pi / 2
    X, U = sampled_loop("A", K, [0.0, 0.0, 0.1, 0.0], 0.05, 20, delay=1)
    assert U[0] == 0.0
    assert np.allclose(U[1:], -(K @ X[:, :-2])[0])


@pytest.mark.slow
def test_every_case_the_loop_and_bisection_checks_may_draw_is_graded_alike_by_a_students_loop():
    # The loop check's unseen runs (periods 0.05–0.25 s, φ0 = 0.1 rad, the discrete design) never
    # lose the rod; the bisection's unseen sets (rods falling no faster than e^{6t}) give the same
    # sample period with a student's adaptive loop as with the grader's.
    from pendlab_grader.ex07_sampled_control import checks as ex07
    from pendlab_grader.ex07_sampled_control.answers import (
        placed_discrete,
        sample_period_limit,
        sampled_loop,
    )

    rng = np.random.default_rng(7)
    for p in helpers.unseen_params(rng, 100):
        T = float(rng.uniform(0.05, 0.25))
        n = int(np.ceil(5.0 / T))
        X, _ = sampled_loop(p, placed_discrete(p, T, ex07.POLES), (0.0, 0.0, 0.1, 0.0), T, n)
        assert X.shape[1] == n + 1, (p, T)
    namespace = notebook()
    drawn = 0
    while drawn < 4:
        p = helpers.unseen_params(rng, 1)[0]
        if np.max(np.linalg.eigvals(_linear(p)[0]).real) > ex07.FASTEST_FALL:
            continue
        drawn += 1
        for poles, design in ((ex07.other_poles(rng), "continuous"), (ex07.POLES, "discrete")):
            expected = sample_period_limit(p, poles, design)
            assert namespace["largest_sample_period"](p, list(poles), design) == expected, p
