"""The spec of exercise 3: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell, Check, caught_in_words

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
        description="catching_gain(p) catches the nonlinear pendulum from |φ0| = 1.1 rad",
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_feedback"})

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "gains_on_nonlinear": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs=(
            "your `place_gain` for the poles {−1, −2, −3, −4} and your `lqr_gain` for "
            "Q = I₄, R = 1, in the grader's nonlinear model under u = −Kx from φ0 = 0.1 and "
            "0.2 rad"
        ),
        hidden="a third start drawn for each submission, 0.1 ≤ |φ0| ≤ 0.25 rad",
        against=f"each run must be {caught_in_words()}; A − BK must be stable",
    ),
    "simulate_feedback": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs=(
            "`simulate_feedback(p, K, x0, t)` for 8 s from φ0 = 0.5 rad, with the grader's "
            "gain for the poles {−1, −2, −3, −4}"
        ),
        hidden=(
            "starts drawn for each submission (|φ0| up to 0.4 rad, some moving), and the "
            "grader's LQR gain (Q = I₄, R = 1) on preset B and on the unseen parameters"
        ),
        against="the grader's own run of the nonlinear loop (to 10⁻³)",
    ),
    "catching_gain": Check(
        visible=("A", "C"),
        hidden_presets=("B",),
        unseen=2,
        runs=(
            "`catching_gain(p)` in the grader's nonlinear model from φ0 = 0.5, 1.1 and "
            "−1.1 rad, at rest, where both gains of exercise 2 lose the rod of preset A"
        ),
        hidden="",
        against=f"A − BK must be stable and each run {caught_in_words()}",
        uses=("place_gain", "lqr_gain"),
    ),
}
