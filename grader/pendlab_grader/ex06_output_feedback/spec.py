"""The spec of exercise 6: its graded cells and the constants its checks use."""

from __future__ import annotations

import numpy as np

from pendlab.design import OBSERVER_POLES

from ..specs import ByHand, Cell, Check

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "06-output-feedback"

T_FINAL = 8.0
#: The time grid of the design check's runs: the noise samples sit on it.
GRID = np.linspace(0.0, T_FINAL, 401)
#: The grid the student's simulation is compared on (the task names the same).
SIM_GRID = np.linspace(0.0, 4.0, 201)
#: The Kalman comparison: runs from rest on this grid, errors averaged from KALMAN_FROM s on.
KALMAN_GRID = np.linspace(0.0, 10.0, 501)
KALMAN_FROM = 2.0
#: The start of the graded runs: the rod leans, the observer starts from x̂0 = 0.
X0 = (0.0, 0.0, 0.1, 0.0)
SENSOR_NOISE = (0.001, 0.001)
ACTUATOR_NOISE = 0.1
#: Settled over the last 3 s: |r| < 0.1 m, |φ| < 0.02 rad; the estimation error below these.
SETTLED = np.array([0.1, np.inf, 0.02, np.inf])
ESTIMATED = np.array([0.01, 0.05, 0.01, 0.05])
#: The hand-placed observer the Kalman gain is compared with.
PLACED_OBSERVER_POLES = OBSERVER_POLES
#: Cases are drawn only where linear theory puts the Kalman gain's steady-state error variance
#: (the trace of its covariance) below this fraction of the placed observer's, so that one
#: simulated run tells them apart on every case drawn (tests/test_checks.py measures it).
KALMAN_ADVANTAGE = 0.7
#: A case's noise sequences are kept only where, on them, the steady-state Kalman gain's
#: estimation error (mean square from KALMAN_FROM s on) is at most this fraction of the placed
#: observer's; otherwise they are drawn again, at most KALMAN_DRAWS times. A gain as close to the
#: Kalman gain as the check requires then beats the placed observer too, on every case.
KALMAN_MARGIN = 0.9
KALMAN_DRAWS = 20

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "output_feedback_gains": Cell(
        points=2,
        names=("output_feedback_gains",),
        description="with your K and L the noisy nonlinear loop settles and the estimate converges",
    ),
    "simulate_output_feedback": Cell(
        points=3,
        names=("simulate_output_feedback",),
        description=(
            "simulate_output_feedback(...) is the observed loop on the given noise sequences"
        ),
    ),
    "kalman_gain": Cell(
        points=2,
        names=("kalman_gain",),
        description=(
            "kalman_gain(p, QN, RN) is the steady-state Kalman gain, and it beats the placed L"
        ),
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset({"simulate_output_feedback"})

#: pendlab's helpers that compute a graded quantity, withheld while that function is graded: the
#: exercise asks for it to be computed, not looked up (graded name → {helper: what it says}).
WITHHELD_HELPERS = {
    "kalman_gain": {
        "observer.kalman_gain": (
            "exercise 6 asks you to compute the Kalman gain yourself — with control.lqe, as the "
            "chapter on observers shows"
        )
    }
}

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "output_feedback_gains": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=1,
        runs=(
            "`output_feedback_gains(p)`, then the grader's own noisy nonlinear loop "
            "u = −K x̂ + w, y = C x + η with your K and L, for 8 s from φ0 = 0.1 rad, "
            "x̂(0) = 0, noise drawn with σ_w = 0.1 N, σ_η = (0.001 m, 0.001 rad)"
        ),
        hidden="",
        against=(
            "A − BK and A − LC stable, every observer pole left of every controller pole; "
            "over the last 3 s |r| < 0.1 m, |φ| < 0.02 rad and an estimation error below "
            "(0.01 m, 0.05 m/s, 0.01 rad, 0.05 rad/s)"
        ),
    ),
    "simulate_output_feedback": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=1,
        runs=(
            "`simulate_output_feedback(p, K, L, x0, t, w, eta)` for 4 s in steps of 0.02 s "
            "from φ0 = 0.1 rad, with the grader's placed gains (controller {−1, −2, −3, −4}, "
            "observer {−5, −6, −7, −8}) and noise σ_w = 0.1 N, σ_η = (0.001 m, 0.001 rad)"
        ),
        hidden="other starts and noise levels (σ_w from 0.05 to 0.2 N, other σ_η)",
        against=(
            "the grader's own run on the very same noise sequences: X, X̂ and U, to a relative 10⁻³"
        ),
    ),
    "kalman_gain": Check(
        visible=("A",),
        hidden_presets=("B", "C"),
        unseen=1,
        runs=(
            "`kalman_gain(p, QN, RN)` for the intensities of noise with σ_w = 0.1 N, "
            "σ_η = (0.001 m, 0.001 rad), Δt = 0.02 s"
        ),
        hidden=(
            "other noise levels; the unseen parameters are drawn only where linear theory "
            "puts the Kalman gain clearly ahead of the placed observer"
        ),
        against=(
            "the steady-state Kalman gain (`control.lqe`, to a relative 10⁻³). Each case's "
            "noise sequences are ones on which that gain's estimation error in the placed loop, "
            "from 2 s on, is at most 0.9 of the observer placed at {−5, −6, −7, −8}: the grader "
            "draws them again until it is so, so a gain that passes beats the placed one"
        ),
    ),
    "interpretation": ByHand(
        "Your answers to part 4 — how long the observer needs, what doubled sensor noise "
        "spoils, and how the placed observer compares with your Kalman gain: read by the "
        "instructor."
    ),
}
