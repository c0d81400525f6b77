"""The spec of exercise 2: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell, Check

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "02-state-feedback"

#: The pole set of the lecture.
POLES = CONTROLLER_POLES
#: Where the hidden cases' other pole set is drawn, per submission, as (fastest, slowest,
#: spacing): four real poles between −6 and −1, at least 1 apart (closer or faster poles make
#: K so large that a gain rounded to six digits no longer places them).
DRAWN_POLES = (6.0, 1.0, 1.0)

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
        hidden=(
            "for each parameter set a second pole set drawn for each submission: four real "
            "poles between −6 and −1, at least 1 apart"
        ),
        against="the requested poles: the eigenvalues of A − BK of the upright linearisation",
    ),
    "lqr_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`lqr_gain(p, Q, R)` for Q = I₄, R = 1",
        hidden=(
            "for each parameter set other weights drawn for each submission: Q diagonal with "
            "entries from 0.1 to 100, R from 0.01 to 10"
        ),
        against="the LQR gain of the Riccati solution (`control.lqr`), to a relative 10⁻⁴",
    ),
}
