"""The checks of exercise 5, the observer: each typical mistake is named."""

from __future__ import annotations

import numpy as np
from checks_support import (
    fails,
    observability_matrix,
    observer_gain,
    place_gain,
    run,
)

import pendlab
from pendlab_grader import checks as helpers


def test_transposed_l_is_named():
    fails(
        "05-observer",
        "observer_gain",
        False,
        r"L .* has shape \(2, 4\); expected \(4, 2\) — did you transpose",
        observer_gain=lambda p, poles: observer_gain(p, poles).T,
    )


def test_open_loop_observer_and_wrong_sign_are_named():
    fails(
        "05-observer",
        "observer_gain",
        False,
        "poles of the open loop",
        observer_gain=lambda p, poles: np.zeros((4, 2)),
    )
    fails(
        "05-observer",
        "observer_gain",
        False,
        "A \\+ LC",
        observer_gain=lambda p, poles: -observer_gain(p, poles),
    )


def test_observer_poles_must_beat_the_fastest_controller_pole():
    fails(
        "05-observer",
        "observer_poles",
        False,
        "not faster",
        observer_poles=lambda poles: [-3.5, -5, -6, -7],
    )
    fails(
        "05-observer", "observer_poles", False, "not stable", observer_poles=lambda poles: [1] * 4
    )
    run("05-observer", "observer_poles", False, observer_poles=lambda _: [-5, -6, -7, -8])
    fails(
        "05-observer",
        "observer_poles",
        True,
        "not faster",
        observer_poles=lambda _: [-5, -6, -7, -8],
    )
    fails("05-observer", "observer_poles", False, "4", observer_poles=lambda poles: [-10])


def test_complex_controller_poles_are_named_when_min_fails_on_them():
    def with_min(controller_poles):
        return [2.5 * min(controller_poles) - k for k in range(4)]

    run("05-observer", "observer_poles", False, observer_poles=with_min)
    fails(
        "05-observer",
        "observer_poles",
        True,
        r"controller_poles may be complex \(here \[-[\d.]+\+[\d.]+j, -[\d.]+-[\d.]+j",
        observer_poles=with_min,
    )


def test_a_slow_observer_pole_is_shown_with_the_controllers():
    fails(
        "05-observer",
        "observer_poles",
        False,
        r"your poles \[-5, -6, -7, -0.5\] for the controller poles \[-1, -2, -3, -4\]",
        observer_poles=lambda c: [-5.0, -6.0, -7.0, -0.5],
    )


def test_observability_blocks_in_the_wrong_order_are_named():
    def swapped(p):
        O = observability_matrix(p)
        return np.vstack([O[2:4], O[0:2], O[4:]])

    fails(
        "05-observer",
        "observability_matrix",
        False,
        "rows 1–2 should be C but are CA",
        observability_matrix=swapped,
    )


def test_faster_means_every_observer_pole_left_of_every_controller_pole():
    controller = [-1, -2, -3, -4]
    assert helpers.observer_is_faster([-5, -6, -7, -8], controller)
    assert helpers.observer_is_faster([-4.5 + 3j, -4.5 - 3j, -6, -7], controller)
    # Left of the slowest controller pole but not of the fastest: not faster.
    assert not helpers.observer_is_faster([-3.5, -5, -6, -7], controller)
    assert not helpers.observer_is_faster([-4, -5, -6, -7], controller)
    assert not helpers.observer_is_faster([-5, -6, -7, -8], [-1 + 6j, -1 - 6j, -8.5, -9])


def test_exercises_5_and_6_judge_the_same_observer_poles_alike():
    # Poles left of the slowest controller pole (−1) but not of the fastest (−4).
    between = [-3.5, -5.0, -6.0, -7.0]
    fails("05-observer", "observer_poles", False, "not faster", observer_poles=lambda _: between)

    def between_gains(p):
        return place_gain(p, [-1, -2, -3, -4]), observer_gain(p, between)

    fails(
        "06-output-feedback",
        "output_feedback_gains",
        False,
        "observer is slower than the controller for preset A: every observer pole lies to the "
        "left of every controller pole",
        output_feedback_gains=between_gains,
    )


def test_observability_matrix_transposed_is_named():
    fails(
        "05-observer",
        "observability_matrix",
        False,
        "transpose",
        observability_matrix=lambda p: observability_matrix(p).T,
    )


def test_an_observer_gain_taken_from_pendlabs_helper_is_told_to_compute_it():
    def delegated(p, poles):
        sys = pendlab.linearize(p)
        return pendlab.observer.luenberger_gain(sys.A, sys.C, poles)

    fails(
        "05-observer",
        "observer_gain",
        False,
        r"pendlab\.observer\.luenberger_gain is not available here: exercise 5 asks you to "
        "compute the observer gain yourself",
        observer_gain=delegated,
    )
