"""The spec of exercise 5: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import OBSERVER_POLES

from ..specs import Cell, Check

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
        hidden="the poles {−4, −4, −6, −6} (repeated) and {−10, −11, −12, −13}",
        against="the requested poles: the eigenvalues of A − LC, with L of shape (4, 2)",
    ),
    "observer_poles": Check(
        visible=(),
        hidden_presets=(),
        unseen=0,
        runs="`observer_poles(controller_poles)` for the controller poles {−1, −2, −3, −4}",
        hidden=(
            "slower and faster controller poles, and complex ones as LQR gives them "
            "({−1 ± 0.8j, −3.5 ± 1.2j})"
        ),
        against=(
            "the rule: four stable poles, complex ones in conjugate pairs, every one left "
            "of every controller pole"
        ),
    ),
}
