"""The grader's own versions of exercise 5's graded functions (the observer).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import control
import numpy as np

from ..answering import answer, upright


@answer("observability_matrix")
def observability_matrix(p):
    """[C; CA; CA²; CA³] of the upright linearisation."""
    A, _, C = upright(p)
    return control.obsv(A, C)


@answer("observer_gain")
def observer_gain(p, poles):
    """L with eig(A − LC) = poles."""
    A, _, C = upright(p)
    return control.place(A.T, C.T, poles).T


@answer("observer_poles")
def observer_poles(controller_poles):
    """Four observer poles left of every controller pole."""
    fastest = float(np.min(np.real(controller_poles)))
    return [3 * fastest - k for k in range(4)]


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "observability_matrix": observability_matrix,
    "observer_gain": observer_gain,
    "observer_poles": observer_poles,
}
