"""The spec of exercise 8: its graded cells and the constants its checks use."""

from __future__ import annotations

from pendlab.design import BALANCING_WEIGHTS

from ..specs import Cell, Check

#: The assignment's id: its folder in ``solutions/`` and ``exercises/``, and nbgrader's name.
ID = "08-swing-up"

#: The balancing gain's weights in the task: Q = diag(10, 1, 10, 1), R = 1, at 100 Hz.
WEIGHTS = BALANCING_WEIGHTS
#: How many unseen parameter sets the hidden cases draw from exercise 8's range.
UNSEEN = 3
#: That range, as the exercise page states it (:data:`pendlab_grader.swing_up.PARAMETER_RANGE`).
UNSEEN_IN_WORDS = (
    "M 0.3–1 kg, m 0.1–0.5 kg, l 0.5–1.5 m, friction b 0–10 N s/m, the range on which the "
    "chapter's reference design meets the requirement"
)

#: The autograded test cells, by grade_id, in notebook order.
CELLS = {
    "rod_energy": Cell(
        points=1,
        names=("rod_energy",),
        description="rod_energy(x, p) is E = (2/3) m l² ω² + m g l cos φ",
    ),
    "pumping_acceleration": Cell(
        points=2,
        names=("pumping_acceleration",),
        description="pumping_acceleration(x, p) moves the rod's energy towards E_up, |a| ≤ g",
    ),
    "swing_up_force": Cell(
        points=2,
        names=("swing_up_force",),
        description="swing_up_force(x, p, u_max) gives the cart a_pump − k_r r − k_v v, clipped",
    ),
    "balancing_gain": Cell(
        points=1,
        names=("balancing_gain",),
        description="balancing_gain(p) is discrete LQR at 100 Hz, Q = diag(10, 1, 10, 1), R = 1",
    ),
    "in_balancing_region": Cell(
        points=2,
        names=("in_balancing_region",),
        description="in_balancing_region(x, K, u_max) holds at upright and only where K catches",
    ),
    "swing_up_controller": Cell(
        points=4,
        names=("swing_up_controller",),
        description=(
            "swing_up_controller(p, u_max) swings the rod up from hanging and holds it, run at "
            "100 Hz with the force clipped"
        ),
    ),
}

#: The graded functions that build a loop (or write a controller): pendlab's simulation is
#: withheld while they are checked, since the exercise asks for the loop to be built.
LOOP_FUNCTIONS = frozenset(
    {
        "rod_energy",
        "pumping_acceleration",
        "swing_up_force",
        "balancing_gain",
        "in_balancing_region",
        "swing_up_controller",
    }
)

#: What pendlab's withheld simulation says here: the whole design is the student's.
OWN_DESIGN = (
    "exercise 8 asks you to write the swing-up yourself: pendlab's simulation and its swing-up "
    "run are not available while your functions are graded"
)

#: pendlab's helpers that compute a graded quantity, withheld while that function is graded: the
#: exercise asks for it to be computed, not looked up (graded name → {helper: what it says}).
WITHHELD_HELPERS = {
    "rod_energy": {
        "energy": (
            "exercise 8 asks you to write the rod's energy yourself — pendlab.energy is the "
            "whole system's, cart included"
        )
    }
}

#: What each graded cell runs and what it is judged by, as the exercise page says it, in
#: notebook order (the cells graded by hand too); the page checks it against runs of the checks.
PAGE = {
    "rod_energy": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=3,
        runs="`rod_energy(x, p)` hanging, upright and at 6 states of all angles and rates",
        hidden="",
        against=(
            "E = (2/3) m l² ω² + m g l cos φ to a relative 10⁻⁶; the point mass's "
            "(1/2) m l² ω², the whole system's energy and a reversed potential are named"
        ),
    ),
    "pumping_acceleration": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=3,
        runs="`pumping_acceleration(x, p)` at rest hanging and at 40 states of all angles",
        hidden="",
        against=(
            "a property, not one law: a ≠ 0 at rest hanging, |a| ≤ g, and wherever "
            "|Ê| ≥ 0.05 and |ω cos φ|/ω₀ ≥ 0.1 the energy moving towards E_up "
            "(a Ê ω cos φ > 0, since dE/dt = −m l a ω cos φ); a reversed sign is named"
        ),
        uses=("rod_energy",),
    ),
    "swing_up_force": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=3,
        runs="`swing_up_force(x, p, u_max)` at 30 states near the origin, u_max = 20 N",
        hidden="",
        against=(
            "|u| ≤ u_max, and where the force is within the limit the cart's acceleration "
            "it causes by (11) equals the grader's pumping law minus k_r r + k_v v for "
            "constants k_r, k_v > 0 (a least-squares fit, to 10⁻⁶); no centering and "
            "(M + m) a are named"
        ),
        uses=("pumping_acceleration",),
    ),
    "balancing_gain": Check(
        visible=("A",),
        hidden_presets=("B",),
        unseen=3,
        runs="`balancing_gain(p)`",
        hidden="",
        against=(
            "`control.dlqr` on the upright model sampled with a zero-order hold at 0.01 s, "
            "Q = diag(10, 1, 10, 1), R = 1, to a relative 10⁻⁴; the continuous LQR gain and "
            "a gain for u = +K x are named"
        ),
    ),
    "in_balancing_region": Check(
        visible=(),
        hidden_presets=(),
        unseen=0,
        runs=(
            "`in_balancing_region(x, K, u_max)` with preset A's balancing gain and "
            "u_max = 20 N, at 4 states at upright (two after whole turns) and 48 near it"
        ),
        hidden="the balancing gains of preset B and of 3 unseen parameter sets",
        against=(
            "every state at upright inside, and from every state it admits the balancing "
            "gain, clipped at ±20 N at 100 Hz, catching the rod (φ wrapped first); an "
            "unwrapped angle and a region too wide are named"
        ),
    ),
    "swing_up_controller": Check(
        visible=("A", "B"),
        hidden_presets=(),
        unseen=3,
        runs=(
            "`swing_up_controller(p, u_max)` with u_max = 20 N: the controller it returns, "
            "run from hanging at rest for 20 s at 100 Hz, the force held and clipped"
        ),
        hidden="",
        against=(
            "the requirement — within 20 s the rod within 0.05 rad of upright and the cart "
            "within 0.5 m, held for 2 s at every sample. In the grader your controller runs "
            "in the confined child; the run is replayed from the forces it reports, and then a "
            "controller built anew by `swing_up_controller`, in a new child, is asked at states "
            "within a relative 10⁻¹⁰ of the start and of 40 samples of the run drawn by the "
            "grader for the same forces, so it must be a law of the state alone: no memory, no "
            "randomness. A controller asking more than u_max is told so"
        ),
        uses=("balancing_gain", "in_balancing_region", "swing_up_force"),
    ),
}
