"""The grader's own versions of exercise 1's graded functions (the nonlinear model).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import functools

import numpy as np

from pendlab import kernel
from pendlab.model import coefficients, dynamics
from pendlab.params import Params
from pendlab.simulation.reference import reference_run

from ..answering import SWINGS, answer


@answer("invpend")
def invpend(x, u, p):
    """ẋ = f(x) + g(x)u, equation (11).

    One state with preset or explicit parameters, as a solver asks at every step, is computed
    as :func:`pendlab.model.dynamics` computes it, in plain floats, without its checks.
    """
    x = np.asarray(x, dtype=float)
    u = u if type(u) is float else float(np.asarray(u).item())
    if x.shape == (4,) and type(p) is Params:
        _, v, phi, omega = x.tolist()
        return np.array(kernel.rates(_coefficients(p), v, phi, omega, u))
    return dynamics(x, u, p)


#: The kernel's constants of a parameter set, kept for the calls of a run.
_coefficients = functools.lru_cache(maxsize=64)(coefficients)


@answer("simulate_open_loop")
def simulate_open_loop(p, x0, t):
    """The unforced nonlinear model from x0 at the times t, (4, len(t))."""
    run = reference_run(p, x0, t, stops=SWINGS, method="RK45", rtol=1e-8, atol=1e-8)
    return run.x


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "invpend": invpend,
    "simulate_open_loop": simulate_open_loop,
}
