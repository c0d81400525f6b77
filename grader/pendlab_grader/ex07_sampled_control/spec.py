"""The spec of exercise 7: its graded cells and the constants its checks use."""

from __future__ import annotations

import numpy as np

from pendlab.design import CONTROLLER_POLES

from ..specs import Cell

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "07-sampled-control"

#: The lecture's poles, and a set the self-checks never show.
POLES = CONTROLLER_POLES
OTHER_POLES = (-1.5, -2.5, -3.0, -6.0)
#: The hidden cases' weights besides Q = I₄, R = 1.
OTHER_WEIGHTS = (np.diag([10.0, 1.0, 100.0, 1.0]), 0.1)
#: The discrete LQR weights of the sampled cost, to first order in T, in the words of the notebook.
SAMPLED_WEIGHTS = "Q_d = Q T, R_d = R T"
#: The sample periods drawn for unseen cases [s].
DRAWN_PERIODS = (0.05, 0.4)

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "discretize": Cell(
        points=1,
        names=("discretize",),
        description="discretize(p, T) is the zero-order-hold sampled model (Φ, Γ)",
    ),
    "discrete_place_gain": Cell(
        points=2,
        names=("discrete_place_gain",),
        description="discrete_place_gain(p, T, poles) places the poles of Φ − ΓK_d at e^{sT}",
    ),
    "discrete_lqr_gain": Cell(
        points=2,
        names=("discrete_lqr_gain",),
        description=f"discrete_lqr_gain(p, T, Q, R) is the discrete LQR gain for {SAMPLED_WEIGHTS}",
    ),
    "simulate_sampled": Cell(
        points=3,
        names=("simulate_sampled",),
        description=(
            "simulate_sampled(p, K, x0, T, n) samples the nonlinear plant, holds u_k = −K x_k"
        ),
    ),
    "largest_sample_period": Cell(
        points=3,
        names=("largest_sample_period",),
        description="largest_sample_period(p, poles, design) is the longest T that still catches",
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_sampled", "largest_sample_period"})
