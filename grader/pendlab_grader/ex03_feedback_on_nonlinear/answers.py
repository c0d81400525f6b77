"""The grader's own versions of exercise 3's graded functions (feedback on the nonlinear model).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control

from pendlab.design import lqr_weights

from ..answering import answer, as_gain, until_fall, upright
from ..ex02_state_feedback.answers import lqr_gain, place_gain


@answer("simulate_feedback")
def simulate_feedback(p, K, x0, t):
    """The nonlinear loop u = −K x from x0 at the times t, (4, len(t))."""
    return until_fall(p, as_gain(K), x0, t, atol=1e-8)[0]


@answer("catching_gain")
def catching_gain(p):
    """A gain that catches the rod of exercise 3's task: LQR with Q = I, R = 1."""
    A, B, _ = upright(p)
    return control.lqr(A, B, *lqr_weights())[0]


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "place_gain": place_gain,
    "lqr_gain": lqr_gain,
    "simulate_feedback": simulate_feedback,
    "catching_gain": catching_gain,
}
