"""The checks of exercise 4, saturation: each typical mistake is named."""

from __future__ import annotations

import numpy as np
from checks_support import (
    fails,
    largest_angle,
    lqr_gain,
    run,
    simulate_saturated,
)

from pendlab import PRESETS, simulate


def test_unsaturated_loop_is_caught():
    def unsaturated(p, K, x0, u_max, t):
        return simulate_saturated(p, K, x0, 1e6, t)

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "exceeds u_max",
        simulate_saturated=unsaturated,
    )


def test_a_force_that_is_not_the_applied_one_is_caught():
    def commanded(p, K, x0, u_max, t):
        X, _ = simulate_saturated(p, K, x0, u_max, t)
        return X, np.clip(-(np.asarray(K) @ X)[0], -u_max, u_max) * 0.5

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "not the saturated",
        simulate_saturated=commanded,
    )


def test_saturating_after_the_plant_is_named():
    def after_the_plant(p, K, x0, u_max, t):
        X, _ = simulate_saturated(p, K, x0, 1e9, t)  # the plant gets −K x unclipped
        return X, np.clip(-(np.asarray(K) @ X)[0], -u_max, u_max)

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "Saturation block belongs between the gain and the plant",
        simulate_saturated=after_the_plant,
    )


def test_a_saturated_loop_that_delegates_to_pendlab_simulate_is_told_to_build_it():
    def delegated(p, K, x0, u_max, t):
        run = simulate(p, x0, t[-1], K=K, u_max=u_max, t_eval=t, rtol=1e-8, atol=1e-10)
        return run.x, run.u

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "pendlab.simulate is not available here: exercise 4 asks you to build this loop",
        simulate_saturated=delegated,
    )


def test_largest_angle_is_graded_with_the_graders_simulation():
    # A wrong simulate_saturated costs only its own points: largest_angle is graded with the
    # grader's version bound in its place.
    def wrong(p, K, x0, u_max, t):
        return simulate_saturated(p, -np.asarray(K), x0, u_max, t)

    run("04-saturation", "largest_angle", True, simulate_saturated=wrong)
    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "U is not the saturated force",
        simulate_saturated=wrong,
    )


def test_the_graders_versions_refuse_to_stand_in_for_an_answer():
    from pendlab_grader import reference

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        "is the grader's version of `simulate_saturated`",
        simulate_saturated=reference.REFERENCES["04-saturation"]["simulate_saturated"],
    )


def test_largest_angle_without_saturation_is_too_large():
    from pendlab.withholding import withheld
    from pendlab_grader.ex04_saturation.checks import largest_angle as bisection

    def ignoring_u_max(p, K, u_max):
        # The grader's bisection stands for a student's own: outside the rules that withhold
        # pendlab's loops from a student's function.
        with withheld({}):
            return bisection(p, K, 1e6)

    fails("04-saturation", "largest_angle", False, "does not catch", largest_angle=ignoring_u_max)


def test_a_coarse_bisection_is_not_enough():
    fails(
        "04-saturation", "largest_angle", False, "larger than yours", largest_angle=lambda *_: 0.05
    )


def test_largest_angle_hard_coded_for_the_self_check_fails_the_hidden_cases():
    value = largest_angle(PRESETS["A"], lqr_gain("A", np.eye(4), 1.0), 2.0)
    run("04-saturation", "largest_angle", False, largest_angle=lambda *_: value)
    fails(
        "04-saturation",
        "largest_angle",
        True,
        "than yours|does not catch",
        largest_angle=lambda *_: value,
    )


def test_a_run_that_goes_on_after_the_rod_fell_is_told_to_stop_there():
    from scipy.integrate import solve_ivp

    import pendlab

    def no_event(p, K, x0, u_max, t):
        def rhs(_t, x):
            return pendlab.dynamics(x, np.clip(-(np.asarray(K) @ x)[0], -u_max, u_max), p)

        X = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-10).y
        return X, np.clip(-(np.asarray(K) @ X)[0], -u_max, u_max)

    for hidden in (False, True):  # the self-check has a start that falls too
        fails(
            "04-saturation",
            "simulate_saturated",
            hidden,
            "the rod falls .* but your run goes on to the end of t: stop it",
            simulate_saturated=no_event,
        )


def test_a_run_that_stops_before_the_rod_falls_is_named():
    def early(p, K, x0, u_max, t):
        X, U = simulate_saturated(p, K, x0, u_max, t)
        if X.shape[1] < t.size:  # stopped at the fall: stop some 0.1 s sooner
            return X[:, :-5], U[:-5]
        return X, U

    fails(
        "04-saturation",
        "simulate_saturated",
        True,
        r"stops after t = .* but the rod falls after",
        simulate_saturated=early,
    )


def test_a_saturated_loop_that_delegates_to_the_graders_reference_run_is_told_to_build_it():
    # pendlab.simulation.reference_run is the loop itself; it is withheld with pendlab.simulate.
    def delegated(p, K, x0, u_max, t):
        from pendlab.simulation import reference_run

        run = reference_run(p, x0, t, K=K, u_max=u_max)
        return run.x, np.clip(-(np.asarray(K) @ run.x)[0], -u_max, u_max)

    fails(
        "04-saturation",
        "simulate_saturated",
        False,
        r"pendlab\.simulation\.reference_run is not available here: exercise 4 asks you to build",
        simulate_saturated=delegated,
    )
