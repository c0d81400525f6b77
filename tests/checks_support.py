"""Correct answers of exercises 1–8 written as a student would, and running a check on them.

``tests/test_checks.py`` (the checks' shared readers, and every check on correct answers) and
``tests/test_ex0N_checks.py`` (each assignment's typical mistakes) grade these, each with one
answer replaced by a mistake.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import swing_up_answers
from scipy.integrate import solve_ivp

import pendlab
from pendlab_grader import CheckFailed, checks_for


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
    return lqr_gain(p, np.diag([1.0, 1.0, 1.0, 1000.0]), 1.0)


def simulate_saturated(p, K, x0, u_max, t):
    K = np.asarray(K, dtype=float).reshape(1, 4)

    def force(x):
        return np.clip(-(K @ x), -u_max, u_max)

    def rhs(_, x):
        return pendlab.dynamics(x, force(x).item(), p)

    def falls(_, x):
        return np.pi / 2 - abs(x[2])

    falls.terminal = True
    X = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-10, events=falls).y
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
