"""The spec of exercise 2: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell, Check

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "02-state-feedback"

#: The pole set of the lecture, and one the self-check never shows.
POLES = CONTROLLER_POLES
OTHER_POLES = (-1.5, -2.5, -3.0, -6.0)

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "place_gain": Cell(
        points=3,
        names=("place_gain",),
        description="place_gain(p, poles) places the poles of A − BK where asked",
    ),
    "lqr_gain": Cell(
        points=3,
        names=("lqr_gain",),
        description="lqr_gain(p, Q, R) is the LQR gain of the Riccati solution for Q and R",
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset()

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "place_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`place_gain(p, poles)` for the poles {−1, −2, −3, −4}",
        hidden="the poles {−1.5, −2.5, −3, −6}",
        against="the requested poles: the eigenvalues of A − BK of the upright linearisation",
    ),
    "lqr_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`lqr_gain(p, Q, R)` for Q = I₄, R = 1",
        hidden="the weights Q = diag(10, 1, 100, 1), R = 0.1",
        against="the LQR gain of the Riccati solution (`control.lqr`), to a relative 10⁻⁴",
    ),
}
