"""The grader's own versions of exercise 6's graded functions (output feedback).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control
import numpy as np

from pendlab.model import coefficients
from pendlab.simulation.fixed_step import rk4
from pendlab.simulation.laws import ControlLaw
from pendlab.simulation.loop import LinearObserver, Loop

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
    (:func:`pendlab.simulation.fixed_step.rk4` on the loop's
    :class:`~pendlab.simulation.loop.Loop`, in plain floats) with `substeps` steps per interval
    is accurate to about 1e-8 (tests/test_checks.py compares it with DOP853 at rtol = 1e-12).
    Returns (X, Xhat, U) at the times t; shorter if the rod fell.
    """
    A, B, C = upright(p)
    K = as_gain(K)[0]
    L = np.asarray(L, dtype=float).reshape(4, 2)
    t = np.asarray(t, dtype=float).tolist()
    w = np.asarray(w, dtype=float).reshape(-1).tolist()
    eta_r, eta_phi = np.asarray(eta, dtype=float).reshape(2, -1).tolist()
    law = ControlLaw(gain=K)
    loop = Loop(
        coefficients(p),
        law,
        observer=LinearObserver((A - L @ C).tolist(), B[:, 0].tolist(), L.tolist()),
    )
    z = [*np.asarray(x0, dtype=float).tolist(), 0.0, 0.0, 0.0, 0.0]
    states = [z]
    for i in range(len(t) - 1):
        t0 = t[i]
        h = (t[i + 1] - t0) / substeps
        # The noise of the interval as straight lines through its ends, in time.
        slope = 1.0 / (t[i + 1] - t0)
        w0, dw = w[i], (w[i + 1] - w[i]) * slope
        r0, dr = eta_r[i], (eta_r[i + 1] - eta_r[i]) * slope
        f0, df = eta_phi[i], (eta_phi[i + 1] - eta_phi[i]) * slope

        def rates(time, rows, t0=t0, w0=w0, dw=dw, r0=r0, dr=dr, f0=f0, df=df):
            s = time - t0
            return loop.rates(time, rows, w0 + s * dw, (r0 + s * dr, f0 + s * df))

        for k in range(substeps):
            z = rk4(rates, t0 + k * h, z, h)
        if STOPS.reached(z) is not None:
            break
        states.append(z)
    Z = np.array(states).T
    X, Xhat = Z[:4], Z[4:]
    return X, Xhat, law.force(None, Xhat) + np.asarray(w[: Z.shape[1]])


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
