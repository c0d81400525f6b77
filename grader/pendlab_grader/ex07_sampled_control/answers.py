"""The grader's own versions of exercise 7's graded functions (sampled control).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.linalg

from pendlab import criteria
from pendlab.params import as_params
from pendlab.simulation.held import held_run

from ..answering import STOPS, answer, as_gain, upright

#: Exercise 7's bisection of the sample period: the start at rest, the interval [0, longest] s
#: and the width at which it stops [s].
SAMPLED_START = (0.0, 0.0, 0.2, 0.0)
LONGEST_PERIOD = 2.0
PERIOD_TOLERANCE = 1e-3


def zoh(p, T):
    """(Φ, Γ): the upright linearisation sampled with a zero-order hold for the period T, the
    blocks of exp([[A, B], [0, 0]] T)."""
    A, B, _ = upright(p)
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 5))]]) * float(T))
    return E[:4, :4], E[:4, 4:]


def placed_discrete(p, T, poles):
    """K_d with eig(Φ − ΓK_d) = e^{s T} for the continuous poles s."""
    Phi, Gamma = zoh(p, T)
    return control.place(Phi, Gamma, np.exp(np.asarray(poles, dtype=complex) * float(T)))


def dlqr_sampled(p, T, Q, R):
    """The discrete LQR gain of the sampled cost, Q_d = Q T and R_d = R T."""
    Phi, Gamma = zoh(p, T)
    T = float(T)
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float).reshape(1, 1)
    return control.dlqr(Phi, Gamma, Q * T, R * T)[0]


def sampled_loop(p, K, x0, T, n, *, delay: int = 0):
    """The grader's sampled-data loop of exercise 7 on the nonlinear plant.

    At t_k = k T the state is sampled and u = −K x_k computed; it is applied `delay` samples
    later (a force computed before the first sample is 0) and held until the next sample, while
    the plant (11) moves on (:func:`pendlab.simulation.held.held_run`: classical Runge–Kutta,
    steps of at most :data:`~pendlab.simulation.held.MAX_STEP`).

    Returns
    -------
    X : ndarray, shape (4, k + 1)
        The samples x_0 … x_k; k = n unless the rod fell or the run diverged (:data:`STOPS`)
        during interval k, whose end is not a sample.
    U : ndarray, shape (k,)
        The force held over each completed interval.
    """
    gains = as_gain(K)[0].tolist()

    def law(x):
        return -sum(k * value for k, value in zip(gains, x, strict=True))

    run = held_run(as_params(p), law, x0, float(T), int(n), delay=delay, stops=STOPS)
    return run.x, run.u


def sample_period_limit(p, poles, design: str) -> float:
    """Exercise 7's bisection: the largest sample period T at which the placed gain still catches
    the rod from :data:`SAMPLED_START` — the lower end of the final interval.

    `design` "continuous" uses K with eig(A − BK) = `poles` at every T; "discrete" places
    eig(Φ − ΓK_d) at e^{s T} for each T. Each run lasts ⌈CATCH_HORIZON / T⌉ samples.
    """
    if design == "continuous":
        A, B, _ = upright(p)
        fixed = control.place(A, B, poles)
    elif design != "discrete":
        raise ValueError(f'design must be "continuous" or "discrete", got {design!r}')
    low, high = 0.0, LONGEST_PERIOD
    while high - low > PERIOD_TOLERANCE:
        T = 0.5 * (low + high)
        K = fixed if design == "continuous" else placed_discrete(p, T, poles)
        n = math.ceil(criteria.CATCH_HORIZON / T)
        X, _ = sampled_loop(p, K, SAMPLED_START, T, n)
        if X.shape[1] == n + 1 and criteria.caught(X):
            low = T
        else:
            high = T
    return low


@answer("discretize")
def discretize(p, T):
    """(Φ, Γ) of the zero-order-hold sampled upright linearisation."""
    return zoh(p, T)


@answer("discrete_place_gain")
def discrete_place_gain(p, T, poles):
    """K_d with eig(Φ − ΓK_d) = e^{s T}."""
    return placed_discrete(p, T, poles)


@answer("discrete_lqr_gain")
def discrete_lqr_gain(p, T, Q, R):
    """control.dlqr(Φ, Γ, Q T, R T)'s gain."""
    return dlqr_sampled(p, T, Q, R)


#: The most samples the grader's version of exercise 7's loop runs (a check asks for thousands):
#: its run keeps every sample.
MAX_SAMPLES = 1_000_000


@answer("simulate_sampled")
def simulate_sampled(p, K, x0, T, n):
    """The sampled-data loop u_k = −K x_k, held: (X, U) at the n + 1 samples."""
    if int(n) > MAX_SAMPLES:
        raise ValueError(f"the grader's version runs at most {MAX_SAMPLES} samples, not {n}")
    return sampled_loop(p, K, x0, T, n)


@answer("largest_sample_period")
def largest_sample_period(p, poles, design):
    """The bisection of the largest sample period that still catches the rod."""
    return sample_period_limit(p, poles, design)


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "discretize": discretize,
    "discrete_place_gain": discrete_place_gain,
    "discrete_lqr_gain": discrete_lqr_gain,
    "simulate_sampled": simulate_sampled,
    "largest_sample_period": largest_sample_period,
}
