"""The grader's own versions of exercise 6's graded functions (output feedback).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control
import numpy as np

from pendlab import kernel
from pendlab.model import coefficients

from ..answering import STOPS, answer, as_gain, upright


@answer("output_feedback_gains")
def output_feedback_gains(p):
    """K placed at {−1, −2, −3, −4}, L at {−5, −6, −7, −8}."""
    A, B, C = upright(p)
    return control.place(A, B, [-1, -2, -3, -4]), control.place(A.T, C.T, [-5, -6, -7, -8]).T


def observed_loop(p, K, L, x0, t, w, eta, *, substeps: int = 4):
    """The grader's run of exercise 6's observed loop on the nonlinear plant.

    y = C x + η, u = −K x̂ + w on the plant, the observer fed y and the commanded −K x̂, x̂(0) = 0;
    the noise w (N,) and η (2, N) interpolated linearly between the times t. Between two grid
    points the noise is a straight line and the right-hand side smooth, so classical Runge–Kutta
    with `substeps` steps per interval is accurate to about 1e-8 (tests/test_checks.py compares
    it with DOP853 at rtol = 1e-12). Returns (X, Xhat, U) at the times t; shorter if the rod fell.
    """
    A, B, C = upright(p)
    K = as_gain(K)[0]
    L = np.asarray(L, dtype=float).reshape(4, 2)
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float).reshape(-1)
    eta = np.asarray(eta, dtype=float).reshape(2, -1)
    c = coefficients(p)
    F = A - L @ C  # x̂̇ = (A − LC) x̂ + B u + L y
    b = B[:, 0]

    def rhs(z, force_noise, measured_noise):
        x, xhat = z[:4], z[4:]
        command = -float(K @ xhat)
        plant = kernel.rates(c, x[1], x[2], x[3], command + force_noise)
        y = np.array([x[0], x[2]]) + measured_noise
        return np.concatenate([plant, F @ xhat + b * command + L @ y])

    z = np.concatenate([np.asarray(x0, dtype=float), np.zeros(4)])
    states = [z]
    for i in range(t.size - 1):
        h = (t[i + 1] - t[i]) / substeps
        dw = (w[i + 1] - w[i]) / substeps
        deta = (eta[:, i + 1] - eta[:, i]) / substeps
        for k in range(substeps):
            w0, e0 = w[i] + k * dw, eta[:, i] + k * deta
            k1 = rhs(z, w0, e0)
            k2 = rhs(z + 0.5 * h * k1, w0 + 0.5 * dw, e0 + 0.5 * deta)
            k3 = rhs(z + 0.5 * h * k2, w0 + 0.5 * dw, e0 + 0.5 * deta)
            k4 = rhs(z + h * k3, w0 + dw, e0 + deta)
            z = z + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if STOPS.reached(z) is not None:
            break
        states.append(z)
    Z = np.array(states).T
    X, Xhat = Z[:4], Z[4:]
    return X, Xhat, -(K @ Xhat) + w[: Z.shape[1]]


@answer("simulate_output_feedback")
def simulate_output_feedback(p, K, L, x0, t, w, eta):
    """Exercise 6's observed loop with the noise sequences w (N,) and η (2, N)."""
    return observed_loop(p, K, L, x0, t, w, eta)


@answer("kalman_gain")
def kalman_gain(p, QN, RN):
    """The steady-state Kalman gain for actuator-noise intensity QN and sensor intensity RN."""
    A, B, C = upright(p)
    return control.lqe(A, B, C, QN, RN)[0]


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "output_feedback_gains": output_feedback_gains,
    "simulate_output_feedback": simulate_output_feedback,
    "kalman_gain": kalman_gain,
}
