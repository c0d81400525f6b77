"""The spec of exercise 1: its graded cells and the constants its checks use."""

from __future__ import annotations

from ..specs import Cell, Check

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

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "invpend": Check(
        visible=("A", "B", "C"),
        hidden_presets=(),
        unseen=3,
        runs="`invpend(x, u, p)` at 8 random states x and forces u for each parameter set",
        hidden="",
        against="the grader's right-hand side of equation (11), to a relative 10⁻⁶",
    ),
    "simulate_open_loop": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=1,
        runs="`simulate_open_loop(p, x0, t)` for 4 s from φ0 = 0.1 rad, at rest",
        hidden=(
            "starts drawn for each submission: preset B at rest from 0.05 ≤ |φ0| ≤ 0.3 rad and "
            "near hanging (|φ0 − π| between 0.1 and 0.5 rad), preset C and the unseen set moving"
        ),
        against=(
            "the grader's own run: the time the rod falls (within 0.02 s), the energy "
            "where there is no friction, and the whole trajectory (to 10⁻³)"
        ),
        uses=("invpend",),
    ),
}
