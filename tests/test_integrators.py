"""The two integrators and the loop composer against DOP853 at rtol = 1e-12.

Every simulation of the course integrates a :class:`pendlab.simulation.loop.Loop` with the
adaptive engine or the fixed-step Runge–Kutta method. Each reference the grader and the book
rely on is compared here with an independent integration: ``solve_ivp`` (DOP853, rtol = 1e-12)
of the loop written from ``pendlab.model.dynamics``, the lecture's (1) checked in test_model.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendlab
from pendlab import criteria, model
from pendlab.model import coefficients
from pendlab.simulation import Stops, reference_run, simulate_many
from pendlab.simulation.fixed_step import rk4
from pendlab.simulation.laws import ControlLaw, ZeroOrderHold
from pendlab.simulation.loop import LinearObserver, Loop

P = pendlab.PRESETS["A"]
SYS = pendlab.linearize(P)
K = control.lqr(SYS.A, SYS.B, np.eye(4), 1)[0]
TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}


def _truth(K, x0, t, u_max=math.inf, events=None):
    def rhs(_t, x):
        return model.dynamics(x, float(np.clip(-(K @ x).item(), -u_max, u_max)), P)

    return solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, events=events, **TIGHT)


@pytest.mark.parametrize(("u_max", "phi0"), [(None, 0.3), (2.0, 0.15)])
def test_reference_run_agrees_with_dop853_at_tight_tolerance(u_max, phi0):
    t = np.linspace(0.0, 10.0, 101)
    x0 = np.array([0.0, 0.0, phi0, 0.0])
    run = reference_run(P, x0, t, K=K, u_max=u_max)
    truth = _truth(K, x0, t, math.inf if u_max is None else u_max)
    assert run.stopped is None
    np.testing.assert_allclose(run.x, truth.y, rtol=0, atol=1e-8)


def test_reference_run_locates_the_fall_where_an_event_does():
    t = np.linspace(0.0, 3.0, 3001)
    x0 = np.array([0.0, 0.0, 0.1, 0.0])

    def falls(_t, x):
        return criteria.FALL_ANGLE - abs(x[2])

    falls.terminal = True
    truth = _truth(-K, x0, t, events=falls)
    run = reference_run(P, x0, t, K=-K)
    assert run.stopped == "fell"
    # The same output times up to the located fall, and the same states at them.
    assert run.t.size == truth.t.size
    np.testing.assert_allclose(run.x, truth.y, rtol=0, atol=1e-8)


@pytest.mark.parametrize(
    ("u_max", "tolerance"),
    [
        # Classical Runge–Kutta at 10 ms is of fourth order where the loop is smooth ...
        (None, 1e-6),
        # ... and loses accuracy at the corners of sat(), which a fixed step does not locate.
        (10.0, 5e-5),
    ],
)
def test_the_batch_integrator_agrees_with_dop853(u_max, tolerance):
    t_final = 5.0
    X0 = np.array([[0.0, 0.0, 0.2, 0.0], [0.1, 0.0, -0.4, 0.5], [0.0, 0.3, 0.8, -1.0]]).T
    batch = simulate_many(P, X0, t_final, K=K, u_max=u_max, dt=0.01, record_every=100)
    for j in range(X0.shape[1]):
        truth = _truth(K, X0[:, j], batch.t, math.inf if u_max is None else u_max)
        np.testing.assert_allclose(batch.x[:, j, :], truth.y, rtol=0, atol=tolerance)


def test_rk4_on_float_rows_and_array_rows_is_the_same_step():
    loop = Loop(coefficients(P), ControlLaw.from_arguments(K, None), 3.0)
    X = np.array([[0.1, -0.2, 0.3, 0.0], [0.0, 0.5, -0.7, 1.0]]).T
    batch = np.array(rk4(loop.rates, 0.0, list(X), 0.01))
    for j in range(X.shape[1]):
        one = rk4(loop.rates, 0.0, X[:, j].tolist(), 0.01)
        assert all(type(value) is float for value in one)
        np.testing.assert_array_equal(batch[:, j], one)


def test_per_column_coefficients_and_gains_run_different_loops_at_once():
    presets = [pendlab.PRESETS[name] for name in "ABC"]
    linear = [pendlab.linearize(p) for p in presets]
    gains = [control.lqr(sys.A, sys.B, np.eye(4), 1)[0].ravel() for sys in linear]
    c = tuple(np.array(column) for column in zip(*(coefficients(p) for p in presets), strict=True))
    batch = Loop(c, ControlLaw(gain=np.array(gains).T))
    X = np.tile(np.array([[0.0, 0.0, 0.2, 0.0]]).T, (1, 3))
    stepped = np.array(rk4(batch.rates, 0.0, list(X), 0.01))
    for j, (p, gain) in enumerate(zip(presets, gains, strict=True)):
        one = Loop(coefficients(p), ControlLaw(gain=gain))
        np.testing.assert_allclose(
            stepped[:, j], rk4(one.rates, 0.0, X[:, j].tolist(), 0.01), rtol=1e-15, atol=1e-15
        )


def test_the_observed_loop_in_floats_is_the_observer_written_with_matrices():
    L = pendlab.observer.luenberger_gain(SYS.A, SYS.C, [-5, -6, -7, -8])
    observer = pendlab.observer.LuenbergerObserver.for_params(P, L)
    loop = Loop(coefficients(P), ControlLaw.from_arguments(K, None), 5.0, observer)
    z = [0.1, -0.2, 0.3, 0.4, 0.0, 0.1, 0.2, -0.1]
    noise = (0.01, (0.002, -0.001))
    rates = loop.rates(0.0, z, *noise)
    x, xhat = np.array(z[:4]), np.array(z[4:])
    u_cmd = -(K @ xhat).item()
    y = SYS.C @ x + np.array(noise[1])
    expected = np.concatenate(
        [
            model.dynamics(x, float(np.clip(u_cmd + noise[0], -5, 5)), P),
            observer.derivative(0.0, xhat, float(np.clip(u_cmd, -5, 5)), y),
        ]
    )
    np.testing.assert_allclose(rates, expected, rtol=1e-12, atol=1e-13)
    assert isinstance(LinearObserver.of(observer), LinearObserver)


def test_stops_answer_alike_for_one_state_and_for_columns():
    stops = Stops(r_max=5.0, v_max=10.0, omega_max=20.0)
    states = [
        [0.0, 0.0, 0.1, 0.0],
        [6.0, 0.0, 0.1, 0.0],
        [0.0, 11.0, 0.1, 0.0],
        [0.0, 0.0, 0.1, -21.0],
        [0.0, 0.0, 2.0, 0.0],
        [0.0, math.nan, 0.1, 0.0],
        [0.0, 0.0, math.inf, 0.0],
    ]
    expected = [None, "diverged", "diverged", "diverged", "fell", "diverged", "diverged"]
    assert [stops.reached(x) for x in states] == expected
    inside, standing = stops.kept(np.array(states).T)
    kept = np.asarray(inside & standing)
    assert kept.tolist() == [condition is None for condition in expected]
    assert "exceeds r_max" in stops.violation(states[1])
    assert "not finite" in stops.violation(states[5])
    assert stops.margin(states[0]) > 0 > stops.margin(states[4])


def test_the_hold_delays_and_clips_each_asked_force():
    hold = ZeroOrderHold(delay=2, limit=1.0)
    assert [hold.apply(u) for u in (3.0, -0.5, 0.2, -4.0)] == [0.0, 0.0, 1.0, -0.5]
    assert ZeroOrderHold().apply(0.5, noise=0.25) == 0.75
