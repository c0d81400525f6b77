"""The grader's own versions of exercise 3's graded functions (feedback on the nonlinear model).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control
import numpy as np

from ..answering import answer, as_gain, until_fall, upright
from ..ex02_state_feedback.answers import lqr_gain, place_gain


@answer("simulate_feedback")
def simulate_feedback(p, K, x0, t):
    """The nonlinear loop u = −K x from x0 at the times t, (4, len(t))."""
    return until_fall(p, as_gain(K), x0, t, atol=1e-8)[0]


#: The weights of the grader's design that catches the rod from ±1.1 rad: Q = I₄ with the rod's
#: rate weighted a thousand times, R = 1 (it catches from ±1.15 rad over the unseen range).
CATCHING_WEIGHTS = (np.diag([1.0, 1.0, 1.0, 1000.0]), 1.0)


@answer("catching_gain")
def catching_gain(p):
    """A gain that catches the rod of exercise 3's task: LQR with :data:`CATCHING_WEIGHTS`."""
    A, B, _ = upright(p)
    return control.lqr(A, B, *CATCHING_WEIGHTS)[0]


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "place_gain": place_gain,
    "lqr_gain": lqr_gain,
    "simulate_feedback": simulate_feedback,
    "catching_gain": catching_gain,
}
