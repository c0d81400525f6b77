"""The spec of exercise 1: its graded cells and the constants its checks use."""

from __future__ import annotations

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "01-nonlinear-model"

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "invpend": Cell(
        points=3,
        names=("invpend",),
        description="invpend(x, u, p) equals ẋ = f(x) + g(x)u, equation (11), at random states",
    ),
    "simulate_open_loop": Cell(
        points=3,
        names=("simulate_open_loop",),
        description=(
            "simulate_open_loop(p, x0, t) follows the nonlinear model: the fall, the energy"
        ),
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_open_loop"})
