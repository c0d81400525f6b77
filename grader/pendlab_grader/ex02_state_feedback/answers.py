"""The grader's own versions of exercise 2's graded functions (state feedback).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control

from ..answering import answer, upright


@answer("place_gain")
def place_gain(p, poles):
    """K with eig(A − BK) = poles, upright linearisation."""
    A, B, _ = upright(p)
    return control.place(A, B, poles)


@answer("lqr_gain")
def lqr_gain(p, Q, R):
    """The LQR gain for Q, R, upright linearisation."""
    A, B, _ = upright(p)
    return control.lqr(A, B, Q, R)[0]


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "place_gain": place_gain,
    "lqr_gain": lqr_gain,
}
