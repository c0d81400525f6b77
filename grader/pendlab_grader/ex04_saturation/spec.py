"""The spec of exercise 4: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import ByHand, Cell, Check, caught_in_words

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "04-saturation"

POLES = CONTROLLER_POLES
#: How long a run lasts before "caught" is decided [s]; the notebook states the same.
T_FINAL = 15.0

#: The self-check's start from which the saturated loop of preset A loses the rod [rad].
FALLING_START = 0.4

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

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "simulate_saturated": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=1,
        runs=(
            "`simulate_saturated(p, K, x0, u_max, t)` for 10 s with the grader's gain for the "
            "poles {−1, −2, −3, −4} and u_max = 2 N, from φ0 = 0.15 rad and from "
            f"φ0 = {FALLING_START} rad, where the rod falls"
        ),
        hidden=(
            "the LQR gain (Q = I₄, R = 1), and limits and starts drawn for each submission: "
            "4.5–6 N on preset B, 1–1.5 N on preset A once more, 2.5–4 N on the unseen set, "
            "and a start of preset B from 0.3 ≤ |φ0| ≤ 0.5 rad, where the rod falls"
        ),
        against=(
            "U must stay within ±u_max and be sat(−Kx) of your own X, and X must follow the "
            "grader's own run (to 10⁻³); where the rod falls, X and U must stop there (fewer "
            "columns, within one time of the grader's run); a plant driven by the unsaturated "
            "−Kx is named"
        ),
    ),
    "largest_angle": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=1,
        runs="`largest_angle(p, K, u_max)` with the grader's LQR gain and u_max = 2 N",
        hidden=(
            "the gain for the poles {−1, −2, −3, −4} on preset B and the LQR gain on the unseen "
            "set, at limits drawn for each submission (4–6 N and 2.5–4 N)"
        ),
        against=(
            "the grader's own bisection — the lower end of the final interval, shorter than "
            f"0.001 rad, each start judged {caught_in_words()} — within 0.01 rad + 2 %"
        ),
        uses=("simulate_saturated",),
    ),
    "interpretation": ByHand(
        "Your comparison of the two gains' largest angles on presets A and B, and of the "
        "bound the unstable mode sets at 2 N, with the reason: read by the instructor."
    ),
}
