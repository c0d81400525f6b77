"""The spec of exercise 5: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import OBSERVER_POLES

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "05-observer"

POLES = OBSERVER_POLES
#: Hidden pole sets: one with repeated poles (two outputs allow multiplicity two), one faster.
OTHER_POLES = ((-4.0, -4.0, -6.0, -6.0), (-10.0, -11.0, -12.0, -13.0))

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "observability_matrix": Cell(
        points=1,
        names=("observability_matrix",),
        description="observability_matrix(p) stacks C, CA, CA², CA³",
    ),
    "observer_gain": Cell(
        points=3,
        names=("observer_gain",),
        description="observer_gain(p, poles) is a (4, 2) L with eig(A − LC) at the requested poles",
    ),
    "observer_poles": Cell(
        points=2,
        names=("observer_poles",),
        description="observer_poles(controller_poles) are stable and faster than the controller's",
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset()
