"""The spec of exercise 4: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "04-saturation"

POLES = CONTROLLER_POLES
#: How long a run lasts before "caught" is decided [s]; the notebook states the same.
T_FINAL = 15.0

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "simulate_saturated": Cell(
        points=3,
        names=("simulate_saturated",),
        description="simulate_saturated(p, K, x0, u_max, t) is the loop u = sat(−K x) on the model",
    ),
    "largest_angle": Cell(
        points=3,
        names=("largest_angle",),
        description=(
            "largest_angle(p, K, u_max) is the largest start angle the saturated loop catches"
        ),
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_saturated", "largest_angle"})
