"""The graded checks: correct answers pass, each typical mistake fails with an actionable message.

The answers here are written the way a student would write them (python-control, scipy); every
mistake is a small change of a correct answer. The same checks run in the notebooks' test cells.
"""

from __future__ import annotations

import subprocess
import sys

import block_diagrams
import control
import numpy as np
import pytest
import swing_up_answers
from scipy.integrate import solve_ivp

import pendlab
import pendlab_grader
from pendlab import PRESETS, Params, simulate
from pendlab_grader import ASSIGNMENTS, CheckFailed, checks_for
from pendlab_grader import checks as helpers


def _linear(p):
    sys_ = pendlab.linearize(p)
    return sys_.A, sys_.B, sys_.C


def place_gain(p, poles):
    A, B, _ = _linear(p)
    return control.place(A, B, poles)


def lqr_gain(p, Q, R):
    A, B, _ = _linear(p)
    return control.lqr(A, B, Q, R)[0]


def observer_gain(p, poles):
    A, _, C = _linear(p)
    return control.place(A.T, C.T, poles).T


def observability_matrix(p):
    A, _, C = _linear(p)
    return control.obsv(A, C)


def observer_poles(controller_poles):
    return [2.5 * min(np.real(controller_poles)) - k for k in range(4)]


def invpend(x, u, p):
    return pendlab.dynamics(x, u, p)


def simulate_open_loop(p, x0, t):
    def rhs(_, x):
        return invpend(x, 0.0, p)

    return solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-8).y


def simulate_feedback(p, K, x0, t):
    K = np.asarray(K).reshape(1, 4)

    def closed_loop(_, x):
        return pendlab.dynamics(x, -(K @ x).item(), p)

    return solve_ivp(closed_loop, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-8).y


def catching_gain(p):
    return lqr_gain(p, np.eye(4), 1.0)


def simulate_saturated(p, K, x0, u_max, t):
    K = np.asarray(K, dtype=float).reshape(1, 4)

    def force(x):
        return np.clip(-(K @ x), -u_max, u_max)

    def rhs(_, x):
        return pendlab.dynamics(x, force(x).item(), p)

    X = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-10).y
    return X, force(X)[0]


def largest_angle(p, K, u_max):
    t = np.linspace(0.0, 15.0, 301)
    low, high = 0.0, np.pi / 2
    while high - low > 1e-3:
        middle = (low + high) / 2
        X, _ = simulate_saturated(p, K, [0.0, 0.0, middle, 0.0], u_max, t)
        low, high = (middle, high) if pendlab.caught(X) else (low, middle)
    return low


def output_feedback_gains(p):
    return place_gain(p, [-1, -2, -3, -4]), observer_gain(p, [-5, -6, -7, -8])


def observed_loop_rhs(
    p, K, L, t, w, eta, *, feed_back="estimate", noise_on="output", observer_y="noisy"
):
    """The right-hand side of exercise 6's loop, and the mistakes a student can make in it."""
    A, B, C = _linear(p)
    K = np.asarray(K, dtype=float).reshape(1, 4)

    def rhs(time, z):
        x, xhat = z[:4], z[4:]
        u = -(K @ (xhat if feed_back == "estimate" else x)).item()
        eta_now = np.array([np.interp(time, t, eta[0]), np.interp(time, t, eta[1])])
        if noise_on == "state":  # the noise added to the state itself, which the plant then moves
            x = x + np.array([eta_now[0], 0.0, eta_now[1], 0.0])
            y = C @ x
        else:
            y = C @ x + eta_now
        if observer_y == "clean":
            y = C @ x
        xhat_dot = A @ xhat + B[:, 0] * u + L @ (y - C @ xhat)
        return np.concatenate([pendlab.dynamics(x, u + np.interp(time, t, w), p), xhat_dot])

    return rhs


def simulate_output_feedback(p, K, L, x0, t, w, eta, **mistake):
    rhs = observed_loop_rhs(p, K, L, t, w, eta, **mistake)
    z = solve_ivp(rhs, (t[0], t[-1]), np.r_[x0, np.zeros(4)], t_eval=t, rtol=1e-7, atol=1e-9).y
    K = np.asarray(K, dtype=float).reshape(1, 4)
    u_from = z[:4] if mistake.get("feed_back") == "state" else z[4:]
    return z[:4], z[4:], -(K @ u_from)[0] + w


def kalman_gain(p, QN, RN):
    A, B, C = _linear(p)
    return control.lqe(A, B, C, QN, RN)[0]


def discretize(p, T):
    sampled = control.c2d(pendlab.linearize(p), T, "zoh")
    return sampled.A, sampled.B


def discrete_place_gain(p, T, poles):
    Phi, Gamma = discretize(p, T)
    return control.place(Phi, Gamma, np.exp(np.asarray(poles) * T))


def discrete_lqr_gain(p, T, Q, R):
    Phi, Gamma = discretize(p, T)
    return control.dlqr(Phi, Gamma, Q * T, R * T)[0]


def simulate_sampled(p, K, x0, T, n, *, late=False, held=True):
    """Exercise 7's loop, and two mistakes: the force applied one sample `late`, or not `held`
    (computed from x(t) inside the right-hand side)."""
    K = np.asarray(K, dtype=float).reshape(1, 4)

    def plant(_t, x, u):
        return pendlab.dynamics(x, u if held else -(K @ x).item(), p)

    def falls(_t, x, _u):
        return np.pi / 2 - abs(x[2])

    falls.terminal = True
    X, U, previous = [np.asarray(x0, dtype=float)], [], 0.0
    for k in range(n):
        u = -(K @ X[-1]).item()
        if late:
            u, previous = previous, u
        period = solve_ivp(
            plant,
            (k * T, (k + 1) * T),
            X[-1],
            method="DOP853",
            args=(u,),
            rtol=1e-8,
            atol=1e-10,
            events=falls,
        )
        if period.status == 1:
            break
        X.append(period.y[:, -1])
        U.append(u)
    return np.array(X).T, np.array(U)


#: Exercise 7's bisection as a notebook holds it: it finds `simulate_sampled` and
#: `discrete_place_gain` in the namespace it runs in, where a check binds the grader's versions.
LARGEST_SAMPLE_PERIOD = """
import math

import control
import numpy as np

import pendlab


def largest_sample_period(p, poles, design):
    sys = pendlab.linearize(p)
    K_continuous = control.place(sys.A, sys.B, poles)
    low, high = 0.0, 2.0
    while high - low > 1e-3:
        T = (low + high) / 2
        K = K_continuous if design == "continuous" else discrete_place_gain(p, T, poles)
        n = math.ceil(15.0 / T)
        X, _ = simulate_sampled(p, K, np.array([0.0, 0.0, 0.2, 0.0]), T, n)
        low, high = (T, high) if X.shape[1] == n + 1 and pendlab.caught(X) else (low, T)
    return low
"""


CORRECT = {
    "place_gain": place_gain,
    "lqr_gain": lqr_gain,
    "observer_gain": observer_gain,
    "observability_matrix": observability_matrix,
    "observer_poles": observer_poles,
    "invpend": invpend,
    "simulate_open_loop": simulate_open_loop,
    "simulate_feedback": simulate_feedback,
    "catching_gain": catching_gain,
    "simulate_saturated": simulate_saturated,
    "largest_angle": largest_angle,
    "output_feedback_gains": output_feedback_gains,
    "simulate_output_feedback": simulate_output_feedback,
    "kalman_gain": kalman_gain,
    "discretize": discretize,
    "discrete_place_gain": discrete_place_gain,
    "discrete_lqr_gain": discrete_lqr_gain,
    "simulate_sampled": simulate_sampled,
}


def notebook(**answers):
    """The correct answers in one namespace, as a notebook holds them, with `answers` in place of
    some; exercise 7's bisection and exercise 8's functions are defined in it, so they call what
    the namespace holds."""
    namespace = dict(CORRECT)
    exec(LARGEST_SAMPLE_PERIOD, namespace)
    exec(swing_up_answers.SWING_UP, namespace)
    namespace.update(answers)
    return namespace


CORRECT["largest_sample_period"] = notebook()["largest_sample_period"]
CORRECT.update({name: notebook()[name] for name in swing_up_answers.GRADED})


def run(assignment, grade_id, hidden, **overrides):
    namespace = notebook(**overrides)
    checks_for(assignment)[grade_id].run(namespace, hidden=hidden)


def fails(assignment, grade_id, hidden, match, **overrides):
    with pytest.raises(CheckFailed, match=match):
        run(assignment, grade_id, hidden, **overrides)


def six_digits(function):
    """The answer of `function` rounded to six significant digits, as if copied from a print."""

    def rounded(*args):
        value = np.asarray(function(*args), dtype=float)
        return np.array([float(f"{v:.6g}") for v in value.ravel()]).reshape(value.shape)

    return rounded


# -- helpers ---------------------------------------------------------------------------------


class _Unreadable:
    """An answer whose conversion to an array raises something else than TypeError."""

    def __array__(self, *args, **kwargs):
        raise RuntimeError("no")


@pytest.mark.parametrize(
    "value", [[1, 2, 3, 4], np.arange(4.0), np.ones((1, 4)), np.ones((4, 1)), np.matrix(np.ones(4))]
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


def test_grading_imports_without_nbgrader():
    code = (
        "import sys; sys.modules['nbgrader'] = None\n"
        "import importlib, pendlab_grader as g\n"
        "for module in g.ASSIGNMENTS.values():\n"
        "    importlib.import_module(module)\n"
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


# -- exercise 1 ------------------------------------------------------------------------------


def test_invpend_without_friction_is_caught_on_preset_b():
    def no_friction(x, u, p):
        return pendlab.dynamics(x, u, Params(M=p.M, m=p.m, l=p.l, g=p.g, b=0.0))

    fails("01-nonlinear-model", "invpend", False, "check the terms with b", invpend=no_friction)


def test_invpend_with_the_wrong_sign_of_the_force_fails():
    def wrong_sign(x, u, p):
        return pendlab.dynamics(x, -u, p)

    fails(
        "01-nonlinear-model", "invpend", False, r"invpend\(x, u, p\) is wrong", invpend=wrong_sign
    )


@pytest.mark.parametrize("bad", [None, "xdot", [0.0, 1.0], [np.nan] * 4])
def test_invpend_returning_nonsense_fails_cleanly(bad):
    fails("01-nonlinear-model", "invpend", False, "invpend", invpend=lambda x, u, p: bad)


def test_invpend_hard_coded_for_preset_a_fails_the_hidden_cases():
    def preset_a(x, u, p):
        return pendlab.dynamics(x, u, "A")

    fails("01-nonlinear-model", "invpend", False, "preset B", invpend=preset_a)


def test_coarse_integration_fails_the_energy_check():
    def coarse(p, x0, t):
        return solve_ivp(lambda _, x: invpend(x, 0.0, p), (t[0], t[-1]), x0, t_eval=t).y

    fails("01-nonlinear-model", "simulate_open_loop", False, "energy", simulate_open_loop=coarse)


def test_linear_model_instead_of_the_nonlinear_one_fails():
    def linear(p, x0, t):
        A, _, _ = _linear(p)
        return solve_ivp(lambda _, x: A @ x, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8).y

    fails(
        "01-nonlinear-model",
        "simulate_open_loop",
        False,
        "falls at the wrong time|departs",
        simulate_open_loop=linear,
    )


def test_transposed_trajectory_fails_with_a_hint():
    def transposed(p, x0, t):
        return simulate_open_loop(p, x0, t).T

    fails(
        "01-nonlinear-model",
        "simulate_open_loop",
        False,
        "transpose",
        simulate_open_loop=transposed,
    )


# -- exercise 2 ------------------------------------------------------------------------------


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


# -- exercise 5 ------------------------------------------------------------------------------


def test_transposed_l_is_named():
    fails(
        "05-observer",
        "observer_gain",
        False,
        r"L .* has shape \(2, 4\); expected \(4, 2\) — did you transpose",
        observer_gain=lambda p, poles: observer_gain(p, poles).T,
    )


def test_open_loop_observer_and_wrong_sign_are_named():
    fails(
        "05-observer",
        "observer_gain",
        False,
        "poles of the open loop",
        observer_gain=lambda p, poles: np.zeros((4, 2)),
    )
    fails(
        "05-observer",
        "observer_gain",
        False,
        "A \\+ LC",
        observer_gain=lambda p, poles: -observer_gain(p, poles),
    )


def test_observer_poles_must_beat_the_fastest_controller_pole():
    fails(
        "05-observer",
        "observer_poles",
        False,
        "not faster",
        observer_poles=lambda poles: [-3.5, -5, -6, -7],
    )
    fails(
        "05-observer", "observer_poles", False, "not stable", observer_poles=lambda poles: [1] * 4
    )
    run("05-observer", "observer_poles", False, observer_poles=lambda _: [-5, -6, -7, -8])
    fails(
        "05-observer",
        "observer_poles",
        True,
        "not faster",
        observer_poles=lambda _: [-5, -6, -7, -8],
    )
    fails("05-observer", "observer_poles", False, "4", observer_poles=lambda poles: [-10])


def test_complex_controller_poles_are_named_when_min_fails_on_them():
    def with_min(controller_poles):
        return [2.5 * min(controller_poles) - k for k in range(4)]

    run("05-observer", "observer_poles", False, observer_poles=with_min)
    fails(
        "05-observer",
        "observer_poles",
        True,
        r"controller_poles may be complex \(here \[-1\+0.8j, -1-0.8j",
        observer_poles=with_min,
    )


def test_a_slow_observer_pole_is_shown_with_the_controllers():
    fails(
        "05-observer",
        "observer_poles",
        False,
        r"your poles \[-5, -6, -7, -0.5\] for the controller poles \[-1, -2, -3, -4\]",
        observer_poles=lambda c: [-5.0, -6.0, -7.0, -0.5],
    )


def test_observability_blocks_in_the_wrong_order_are_named():
    def swapped(p):
        O = observability_matrix(p)
        return np.vstack([O[2:4], O[0:2], O[4:]])

    fails(
        "05-observer",
        "observability_matrix",
        False,
        "rows 1–2 should be C but are CA",
        observability_matrix=swapped,
    )


def test_faster_means_every_observer_pole_left_of_every_controller_pole():
    controller = [-1, -2, -3, -4]
    assert helpers.observer_is_faster([-5, -6, -7, -8], controller)
    assert helpers.observer_is_faster([-4.5 + 3j, -4.5 - 3j, -6, -7], controller)
    # Left of the slowest controller pole but not of the fastest: not faster.
    assert not helpers.observer_is_faster([-3.5, -5, -6, -7], controller)
    assert not helpers.observer_is_faster([-4, -5, -6, -7], controller)
    assert not helpers.observer_is_faster([-5, -6, -7, -8], [-1 + 6j, -1 - 6j, -8.5, -9])


def test_exercises_5_and_6_judge_the_same_observer_poles_alike():
    # Poles left of the slowest controller pole (−1) but not of the fastest (−4).
    between = [-3.5, -5.0, -6.0, -7.0]
    fails("05-observer", "observer_poles", False, "not faster", observer_poles=lambda _: between)

    def between_gains(p):
        return place_gain(p, [-1, -2, -3, -4]), observer_gain(p, between)

    fails(
        "06-output-feedback",
        "output_feedback_gains",
        False,
        "observer is slower than the controller for preset A: every observer pole lies to the "
        "left of every controller pole",
        output_feedback_gains=between_gains,
    )


def test_observability_matrix_transposed_is_named():
    fails(
        "05-observer",
        "observability_matrix",
        False,
        "transpose",
        observability_matrix=lambda p: observability_matrix(p).T,
    )


# -- exercise 3 ------------------------------------------------------------------------------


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


def test_the_placed_gain_of_exercise_2_loses_the_heavy_rod_in_the_self_check():
    # The design task is real: exercise 2's placed gain fails visibly, on preset C from 0.9 rad.
    fails(
        "03-feedback-on-nonlinear",
        "catching_gain",
        False,
        "preset C from φ0 = 0.9 rad: the rod falls",
        catching_gain=lambda p: place_gain(p, [-1, -2, -3, -4]),
    )


@pytest.mark.slow
def test_lqr_with_unit_weights_catches_every_parameter_set_with_a_margin():
    # The design the solution uses must pass on every parameter set the check may draw: it
    # catches from ±1.0 rad, beyond the task's ±0.9 rad, on the presets and 30 unseen sets.
    sets = list(PRESETS.values()) + helpers.unseen_params(np.random.default_rng(3), 30)
    for p in sets:
        K = lqr_gain(p, np.eye(4), 1.0)
        for phi0 in (1.0, -1.0):
            assert helpers.converges(p, K, [0.0, 0.0, phi0, 0.0]), (p, phi0)


def test_wrong_sign_gains_are_named_on_the_nonlinear_model():
    fails(
        "03-feedback-on-nonlinear",
        "gains_on_nonlinear",
        False,
        "does not stabilise the linearised model of preset A — −K would",
        place_gain=lambda p, poles: -place_gain(p, poles),
    )


# -- exercise 4 ------------------------------------------------------------------------------


def test_unsaturated_loop_is_caught():
    def unsaturated(p, K, x0, u_max, t):
        return simulate_saturated(p, K, x0, 1e6, t)

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "exceeds u_max",
        simulate_saturated=unsaturated,
    )


def test_a_force_that_is_not_the_applied_one_is_caught():
    def commanded(p, K, x0, u_max, t):
        X, _ = simulate_saturated(p, K, x0, u_max, t)
        return X, np.clip(-(np.asarray(K) @ X)[0], -u_max, u_max) * 0.5

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "not the saturated",
        simulate_saturated=commanded,
    )


def test_saturating_after_the_plant_is_named():
    def after_the_plant(p, K, x0, u_max, t):
        X, _ = simulate_saturated(p, K, x0, 1e9, t)  # the plant gets −K x unclipped
        return X, np.clip(-(np.asarray(K) @ X)[0], -u_max, u_max)

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "Saturation block belongs between the gain and the plant",
        simulate_saturated=after_the_plant,
    )


def test_a_saturated_loop_that_delegates_to_pendlab_simulate_is_told_to_build_it():
    def delegated(p, K, x0, u_max, t):
        run = simulate(p, x0, t[-1], K=K, u_max=u_max, t_eval=t, rtol=1e-8, atol=1e-10)
        return run.x, run.u

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "pendlab.simulate is not available here: exercise 4 asks you to build this loop",
        simulate_saturated=delegated,
    )


def test_largest_angle_is_graded_with_the_graders_simulation():
    # A wrong simulate_saturated costs only its own points: largest_angle is graded with the
    # grader's version bound in its place.
    def wrong(p, K, x0, u_max, t):
        return simulate_saturated(p, -np.asarray(K), x0, u_max, t)

    run("04-saturation", "largest_angle", True, simulate_saturated=wrong)
    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "U is not the saturated force",
        simulate_saturated=wrong,
    )


def test_the_graders_versions_refuse_to_stand_in_for_an_answer():
    from pendlab_grader import reference

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "is the grader's version of `simulate_saturated`",
        simulate_saturated=reference.REFERENCES["04-saturation"]["simulate_saturated"],
    )


def test_largest_angle_without_saturation_is_too_large():
    from pendlab_grader.ex04_saturation.checks import largest_angle as bisection

    def ignoring_u_max(p, K, u_max):
        return bisection(p, K, 1e6)

    fails("04-saturation", "largest_angle", False, "does not catch", largest_angle=ignoring_u_max)


def test_a_coarse_bisection_is_not_enough():
    fails(
        "04-saturation", "largest_angle", False, "larger than yours", largest_angle=lambda *_: 0.05
    )


def test_largest_angle_hard_coded_for_the_self_check_fails_the_hidden_cases():
    value = largest_angle(PRESETS["A"], lqr_gain("A", np.eye(4), 1.0), 2.0)
    run("04-saturation", "largest_angle", False, largest_angle=lambda *_: value)
    fails(
        "04-saturation",
        "largest_angle",
        True,
        "than yours|does not catch",
        largest_angle=lambda *_: value,
    )


# -- exercise 6 ------------------------------------------------------------------------------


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
    # The check draws unseen parameters where linear theory puts the Kalman gain's error
    # variance below 0.7 of the placed observer's; one simulated run must then agree.
    from pendlab_grader.ex06_output_feedback import checks as ex06

    for p, actuator, sensor in ex06.kalman_cases(True):
        noise = ex06._noise("margin", sensor, actuator, grid=ex06.KALMAN_GRID)
        kalman = ex06.estimation_error(p, kalman_gain(p, *noise.intensities()), noise)
        placed = ex06.estimation_error(p, ex06._placed(p)[1], noise)
        assert kalman < 0.9 * placed, (p, kalman / placed)


def test_the_graders_observed_loop_agrees_with_a_tight_adaptive_integration():
    # observed_loop integrates with classical Runge–Kutta between the grid points, where the
    # interpolated noise is a straight line; compare with DOP853 at rtol = 1e-12 per interval.
    from pendlab_grader.ex06_output_feedback.checks import SIM_GRID, X0, _placed
    from pendlab_grader.ex06_output_feedback.answers import observed_loop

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


# -- exercise 7 ------------------------------------------------------------------------------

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
    from pendlab_grader.ex07_sampled_control.answers import sample_period_limit

    def emulating(p, poles, design):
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
    from pendlab_grader.ex07_sampled_control.answers import placed_discrete, sample_period_limit, sampled_loop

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
        for poles, design in ((ex07.OTHER_POLES, "continuous"), (ex07.POLES, "discrete")):
            expected = sample_period_limit(p, poles, design)
            assert namespace["largest_sample_period"](p, list(poles), design) == expected, p
