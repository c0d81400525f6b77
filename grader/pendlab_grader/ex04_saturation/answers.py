"""The grader's own versions of exercise 4's graded functions (saturation).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import numpy as np

from pendlab import criteria

from ..answering import answer, as_gain, until_fall


@answer("simulate_saturated")
def simulate_saturated(p, K, x0, u_max, t):
    """The nonlinear loop u = sat(−K x) from x0 at the times t: (X, U)."""
    return until_fall(p, as_gain(K), x0, t, u_max=u_max, atol=1e-10)


@answer("largest_angle")
def largest_angle(p, K, u_max):
    """The lower end of the final bisection interval of the largest caught start angle."""
    t = np.linspace(0.0, criteria.CATCH_HORIZON, 301)
    low, high = 0.0, np.pi / 2
    while high - low > 1e-3:
        middle = 0.5 * (low + high)
        X, _ = simulate_saturated.__wrapped__(p, K, np.array([0.0, 0.0, middle, 0.0]), u_max, t)
        if X.shape[1] == t.size and criteria.caught(X):
            low = middle
        else:
            high = middle
    return low


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "simulate_saturated": simulate_saturated,
    "largest_angle": largest_angle,
}
