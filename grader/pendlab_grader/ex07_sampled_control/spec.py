"""The spec of exercise 7: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import CONTROLLER_POLES

from ..specs import ByHand, Cell, Check, caught_in_words

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "07-sampled-control"

#: The lecture's poles.
POLES = CONTROLLER_POLES
#: Where the hidden cases' other pole sets are drawn for each submission, as (fastest, slowest,
#: spacing): four real poles between −6 and −1, at least 1 apart.
DRAWN_POLES = (6.0, 1.0, 1.0)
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

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "discretize": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`discretize(p, T)` for the sample period T = 0.1 s",
        hidden="periods drawn for each submission between 0.05 and 0.4 s",
        against=(
            "Φ = e^{AT} and Γ = ∫₀ᵀ e^{Aσ} dσ B of the upright linearisation, to a relative "
            "10⁻⁶; Euler's I + AT is named"
        ),
    ),
    "discrete_place_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`discrete_place_gain(p, T, poles)` for T = 0.1 s and the poles {−1, −2, −3, −4}",
        hidden=(
            "periods drawn for each submission between 0.05 and 0.4 s, and on preset C and an "
            "unseen set a pole set drawn: four real poles between −6 and −1, 1 apart"
        ),
        against=(
            "the poles of Φ − ΓK_d must be e^{sT} of the requested poles s: K_d is compared "
            "with the one gain that puts them there (to a relative 10⁻⁴), or its poles with "
            "them (to 10⁻³); poles at 1 + sT and a gain placed for A − BK are named"
        ),
        uses=("discretize",),
    ),
    "discrete_lqr_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=2,
        runs="`discrete_lqr_gain(p, T, Q, R)` for T = 0.1 s, Q = I₄, R = 1",
        hidden=(
            "periods drawn for each submission between 0.05 and 0.4 s, and on preset C and an "
            "unseen set weights drawn: Q diagonal with entries from 0.1 to 100, R from 0.01 to 10"
        ),
        against=(
            "the gain of `control.dlqr` on the sampled model for Q_d = Q T, R_d = R T (the "
            "same as for Q and R unscaled), to a relative 10⁻⁴; the continuous LQR gain is "
            "named"
        ),
        uses=("discretize",),
    ),
    "simulate_sampled": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=1,
        runs=(
            "`simulate_sampled(p, K, x0, T, n)` for 50 samples of 0.1 s from φ0 = 0.2 rad, "
            "with the grader's gain placed for T at the images of {−1, −2, −3, −4}"
        ),
        hidden=(
            "drawn for each submission: the continuous placed gain on preset B at T from 0.03 "
            "to 0.08 s, the discrete LQR gain on preset C at T from 0.1 to 0.25 s, the placed "
            "discrete gain on an unseen set at T from 0.05 to 0.25 s, and their starts — 5 s each"
        ),
        against=(
            "the grader's own sampled-data loop on the nonlinear model: X at every sample to "
            "10⁻³, and U[k] = −K X[:, k]; a force applied one sample late, or computed from "
            "x(t) between the samples, is named"
        ),
    ),
    "largest_sample_period": Check(
        visible=("A",),
        hidden_presets=("C",),
        unseen=2,
        runs=(
            "`largest_sample_period(p, poles, design)` for the poles {−1, −2, −3, −4}, the "
            "continuous design"
        ),
        hidden=(
            "the discrete design on presets A and C and on an unseen set, and a pole set drawn "
            "for each submission (four real poles between −6 and −1, 1 apart) emulated on "
            "another; the unseen sets have a rod that falls no faster than e^{6t}"
        ),
        against=(
            "the grader's own bisection — the lower end of the final interval, shorter than "
            f"0.001 s, each period judged {caught_in_words()} from φ0 = 0.2 rad — within "
            "0.005 s + 2 %"
        ),
        uses=("simulate_sampled", "discrete_place_gain"),
    ),
    "interpretation": ByHand(
        "Your comparison of the longest sample periods of the emulated and the discrete "
        "design on presets A and C, with the reasons each fails where it does: read by the "
        "instructor."
    ),
}
