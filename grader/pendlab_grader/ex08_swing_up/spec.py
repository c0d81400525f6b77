"""The spec of exercise 8: its graded cells and the constants its checks use."""

from __future__ import annotations

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "08-swing-up"

#: The balancing gain's weights in the task: Q = diag(10, 1, 10, 1), R = 1, at 100 Hz.
WEIGHTS = (10.0, 1.0, 10.0, 1.0)
#: How many unseen parameter sets the hidden cases draw from exercise 8's range.
UNSEEN = 3

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "rod_energy": Cell(
        points=1,
        names=("rod_energy",),
        description="rod_energy(x, p) is E = (2/3) m l² ω² + m g l cos φ",
    ),
    "pumping_acceleration": Cell(
        points=2,
        names=("pumping_acceleration",),
        description="pumping_acceleration(x, p) moves the rod's energy towards E_up, |a| ≤ g",
    ),
    "swing_up_force": Cell(
        points=2,
        names=("swing_up_force",),
        description="swing_up_force(x, p, u_max) gives the cart a_pump − k_r r − k_v v, clipped",
    ),
    "balancing_gain": Cell(
        points=1,
        names=("balancing_gain",),
        description="balancing_gain(p) is discrete LQR at 100 Hz, Q = diag(10, 1, 10, 1), R = 1",
    ),
    "in_balancing_region": Cell(
        points=2,
        names=("in_balancing_region",),
        description="in_balancing_region(x, K, u_max) holds at upright and only where K catches",
    ),
    "swing_up_controller": Cell(
        points=4,
        names=("swing_up_controller",),
        description=(
            "swing_up_controller(p, u_max) swings the rod up from hanging and holds it, run at "
            "100 Hz with the force clipped"
        ),
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset(
    {
        "rod_energy",
        "pumping_acceleration",
        "swing_up_force",
        "balancing_gain",
        "in_balancing_region",
        "swing_up_controller",
    }
)

#: What pendlab's withheld simulation says here: the whole design is the student's.
OWN_DESIGN = (
    "exercise 8 asks you to write the swing-up yourself: pendlab's simulation and its swing-up "
    "run are not available while your functions are graded"
)
