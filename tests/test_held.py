"""The fixed-step digital loop: sample, compute, hold — against an adaptive run of the same
held forces, and its clipping, delay, stops and refusals."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendlab
from pendlab import PRESETS
from pendlab.simulation import ControllerError, Stops
from pendlab.simulation.held import MAX_STEP, forces_asked, held_run
from pendlab.simulation.reference import FOLLOW_SWINGS

P = PRESETS["B"]


def test_the_samples_are_the_plant_under_the_held_forces():
    sys = pendlab.linearize(P)
    K = control.place(sys.A, sys.B, [-1.0, -2.0, -3.0, -4.0])[0]
    run = held_run(P, lambda x: -float(K @ np.array(x)), [0.0, 0.0, 0.2, 0.0], 0.05, 40)
    assert run.x.shape == (4, 41)
    assert run.u.shape == run.asked.shape == (40,)
    assert run.stopped is None
    for k in (0, 17, 39):  # each interval integrated tightly from its own sample
        interval = solve_ivp(
            lambda _t, x, u=run.u[k]: pendlab.dynamics(x, u, P),
            (0.0, 0.05),
            run.x[:, k],
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
        )
        np.testing.assert_allclose(run.x[:, k + 1], interval.y[:, -1], atol=1e-5)
        assert run.u[k] == pytest.approx(-K @ run.x[:, k])


def test_the_force_is_clipped_and_delayed_but_asked_as_computed():
    run = held_run(P, lambda x: 50.0, [0.0, 0.0, 0.0, 0.0], 0.01, 5, u_max=2.0, delay=2)
    np.testing.assert_array_equal(run.asked, [50.0] * 5)
    np.testing.assert_array_equal(run.u, [0.0, 0.0, 2.0, 2.0, 2.0])


def test_a_sample_period_is_cut_into_steps_no_longer_than_the_longest():
    assert MAX_STEP == 0.01
    coarse = held_run(P, lambda x: 0.0, [0.0, 0.0, 0.1, 0.0], 0.5, 2)
    fine = held_run(P, lambda x: 0.0, [0.0, 0.0, 0.1, 0.0], 0.01, 100)
    np.testing.assert_allclose(coarse.x[:, -1], fine.x[:, -1], atol=1e-9)


def test_a_fall_stops_the_run_and_the_last_asked_force_is_kept():
    run = held_run(P, lambda x: 0.0, [0.0, 0.0, 0.3, 0.0], 0.1, 100)
    assert run.stopped == "fell"
    assert run.asked.size == run.u.size + 1
    assert np.all(np.abs(run.x[2]) < np.pi / 2)
    swinging = held_run(P, lambda x: 0.0, [0.0, 0.0, 0.3, 0.0], 0.1, 100, stops=FOLLOW_SWINGS)
    assert swinging.stopped is None
    assert swinging.x.shape == (4, 101)
    away = held_run(P, lambda x: 20.0, [0.0] * 4, 0.1, 1000, stops=Stops(fall=False, r_max=5.0))
    assert away.stopped == "diverged"


def test_forces_asked_is_the_runs_asked_force_from_an_array_state():
    seen = []

    def controller(x):
        seen.append(type(x))
        return np.array([-x[2]])

    forces = forces_asked(controller, P, [0.0, 0.0, 0.1, 0.0], 0.02, 10, 5.0, False)
    run = held_run(P, lambda x: -x[2], [0.0, 0.0, 0.1, 0.0], 0.02, 10, u_max=5.0)
    np.testing.assert_array_equal(forces, run.asked)
    assert set(seen) == {np.ndarray}


@pytest.mark.parametrize(
    ("controller", "error", "match"),
    [
        (lambda x: 1 / 0, ControllerError, r"ZeroDivisionError at t = 0 s, x = \(0, 0, 0.1, 0\)"),
        (lambda x: "push", ValueError, "the str"),
        (lambda x: [1.0, 2.0], ValueError, r"shape \(2,\)"),
        (lambda x: float("nan"), ValueError, "finite"),
        (lambda x: None, ValueError, "forget a `return`"),
    ],
)
def test_a_controller_that_fails_or_returns_nonsense_is_named(controller, error, match):
    with pytest.raises(error, match=match):
        held_run(P, controller, [0.0, 0.0, 0.1, 0.0], 0.01, 3)


def test_the_held_watch_stops_a_run_where_held_since_finds_its_stretch_completed():
    from pendlab.swing_up import SAMPLE_TIME, held_since, held_watch

    rng = np.random.default_rng(3)
    for _ in range(200):
        # samples that wander in and out of the held box, in stretches of random length
        good = np.repeat(rng.random(40) < 0.7, rng.integers(1, 120, size=40))
        x = np.zeros((4, good.size))
        x[2] = np.where(good, 0.01, 0.2) * rng.choice([-1, 1], size=good.size)
        x[2] += 2 * np.pi * rng.integers(-1, 2, size=good.size)  # after whole turns too
        watch = held_watch(SAMPLE_TIME)
        stop = next((k for k in range(good.size) if watch(k, x[:, k])), None)
        t = SAMPLE_TIME * np.arange(good.size)
        if stop is None:
            assert held_since(t, x) is None
        else:
            assert held_since(t[: stop + 1], x[:, : stop + 1]) is not None
            assert held_since(t[:stop], x[:, :stop]) is None


def test_a_run_ends_at_the_first_sample_its_until_accepts():
    run = held_run(
        P, lambda x: -5.0 * x[2], [0.0, 0.0, 0.1, 0.0], 0.02, 50, until=lambda k, x: k == 7
    )
    assert run.x.shape == (4, 8)
    assert run.asked.size == 7
    assert run.stopped is None
