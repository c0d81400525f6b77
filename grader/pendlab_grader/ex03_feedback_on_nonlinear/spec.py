"""The spec of exercise 3: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "03-feedback-on-nonlinear"

POLES = CONTROLLER_POLES
#: The time by which the rod must be upright and at rest [s].
T_CAUGHT = 15.0

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "gains_on_nonlinear": Cell(
        points=2,
        names=("place_gain", "lqr_gain"),
        description="both gains of exercise 2 catch the nonlinear pendulum from small angles",
    ),
    "simulate_feedback": Cell(
        points=3,
        names=("simulate_feedback",),
        description="simulate_feedback(p, K, x0, t) is the nonlinear closed loop u = −Kx",
    ),
    "catching_gain": Cell(
        points=2,
        names=("catching_gain",),
        description="catching_gain(p) catches the nonlinear pendulum from |φ0| = 0.9 rad",
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_feedback"})
