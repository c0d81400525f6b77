"""The spec of exercise 5: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import OBSERVER_POLES

from ..specs import Cell, Check

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "05-observer"

POLES = OBSERVER_POLES
#: Where the hidden pole sets are drawn for each submission, as (fastest, slowest, spacing):
#: two poles each taken twice (two outputs allow multiplicity two), and four faster ones.
DRAWN_REPEATED_POLES = (7.0, 3.0, 1.0)
DRAWN_FAST_POLES = (14.0, 9.0, 0.5)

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

#: pendlab's helpers that compute a graded quantity, withheld while that function is graded: the
#: exercise asks for it to be computed, not looked up (graded name → {helper: what it says}).
WITHHELD_HELPERS = {
    "observer_gain": {
        "observer.luenberger_gain": (
            "exercise 5 asks you to compute the observer gain yourself — by duality, with "
            "control.place on (Aᵀ, Cᵀ), as the chapter on observers shows"
        )
    }
}

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "observability_matrix": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`observability_matrix(p)`",
        hidden="",
        against="[C; CA; CA²; CA³] of the upright linearisation (`control.obsv`), shape (8, 4)",
    ),
    "observer_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`observer_gain(p, poles)` for the poles {−5, −6, −7, −8}",
        hidden=(
            "for each parameter set two pole sets drawn for each submission: two poles between "
            "−7 and −3 each taken twice, and four between −14 and −9"
        ),
        against="the requested poles: the eigenvalues of A − LC, with L of shape (4, 2)",
    ),
    "observer_poles": Check(
        visible=(),
        hidden_presets=(),
        unseen=0,
        runs="`observer_poles(controller_poles)` for the controller poles {−1, −2, −3, −4}",
        hidden=(
            "controller poles drawn for each submission: four slower ones (between −2.5 and "
            "−0.3), four faster ones (between −30 and −10), and two complex pairs as LQR gives "
            "them (real parts between −1.5 and −0.5 and between −4.5 and −2.5)"
        ),
        against=(
            "the rule: four stable poles, complex ones in conjugate pairs, every one left "
            "of every controller pole"
        ),
    ),
}
