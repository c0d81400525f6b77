"""Observer gains by duality and by lqe, observer objects, and observers inside simulate."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendlab
from pendlab import model, simulate
from pendlab.observer import (
    DiscreteLuenbergerObserver,
    LuenbergerObserver,
    kalman_gain,
    luenberger_gain,
)

C = model.OUTPUT_MATRIX
OBSERVER_POLES = [-4, -5, -6, -7]
X0 = np.array([0.0, 0.0, 0.2, 0.0])


def design(preset):
    sys = pendlab.linearize(preset)
    K = control.place(sys.A, sys.B, [-1, -2, -3, -4])
    L = luenberger_gain(sys.A, sys.C, OBSERVER_POLES)
    return sys, K, L


# -- gains -----------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_luenberger_gain_places_the_poles_of_a_minus_lc(preset):
    sys = pendlab.linearize(preset)
    L = luenberger_gain(sys.A, sys.C, OBSERVER_POLES)
    assert L.shape == (4, 2)
    poles = np.sort(np.linalg.eigvals(sys.A - L @ sys.C).real)
    np.testing.assert_allclose(poles, sorted(OBSERVER_POLES), atol=1e-8)


def test_luenberger_gain_places_a_complex_pair():
    sys = pendlab.linearize("B")
    L = luenberger_gain(sys.A, sys.C, [-3 + 2j, -3 - 2j, -5, -6])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(sys.A - L @ sys.C)),
        np.sort_complex(np.array([-3 + 2j, -3 - 2j, -5, -6])),
        atol=1e-8,
    )


def test_luenberger_gain_rejects_bad_shapes():
    sys = pendlab.linearize("A")
    with pytest.raises(ValueError, match="give 4 observer poles"):
        luenberger_gain(sys.A, sys.C, [-1, -2, -3])
    with pytest.raises(ValueError, match=r"C must have shape \(p, 4\)"):
        luenberger_gain(sys.A, np.ones((2, 3)), [-1, -2, -3, -4])
    with pytest.raises(ValueError, match="square"):
        luenberger_gain(np.ones((4, 3)), sys.C, [-1, -2, -3, -4])


def test_luenberger_gain_refuses_an_unobservable_pair_and_says_why():
    sys = pendlab.linearize("A")
    # From the cart's speed alone its position is never seen: rank 3 of 4.
    only_speed = np.array([[0.0, 1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"\(A, C\) is not observable.*rank 3.*needs rank 4"):
        luenberger_gain(sys.A, only_speed, [-1, -2, -3, -4])
    # From the angle alone it is not observable either (r and v never reach φ).
    with pytest.raises(ValueError, match="not observable"):
        luenberger_gain(sys.A, C[1:], [-1, -2, -3, -4])
    # The position alone is enough.
    L = luenberger_gain(sys.A, C[:1], [-1, -2, -3, -4])
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(sys.A - L @ C[:1]).real), [-4, -3, -2, -1], atol=1e-6
    )


def test_kalman_gain_docstring_speaks_of_intensities_and_held_noise():
    doc = kalman_gain.__doc__
    assert "covariance" not in doc.lower()
    assert "intensit" in doc
    assert "QN = σ² τ" in doc
    # v is the cart's velocity in this course; the sensor noise must have another name.
    assert "y = Cx + v" not in doc
    assert "sensor noise v" not in doc


def test_kalman_gain_is_lqe_and_stabilises_the_error():
    sys = pendlab.linearize("A")
    QN, RN = 0.5**2, np.diag([0.01**2, 0.002**2])
    L = kalman_gain(sys.A, sys.C, QN, RN, G=sys.B)
    expected, _, _ = control.lqe(sys.A, sys.B, sys.C, [[QN]], RN)
    assert L.shape == (4, 2)
    np.testing.assert_allclose(L, expected)
    assert np.all(np.linalg.eigvals(sys.A - L @ sys.C).real < 0)


def test_kalman_gain_expands_scalar_covariances():
    sys = pendlab.linearize("B")
    np.testing.assert_allclose(
        kalman_gain(sys.A, sys.C, 1.0, 0.1), kalman_gain(sys.A, sys.C, np.eye(4), 0.1 * np.eye(2))
    )


# -- observer objects ------------------------------------------------------------------------


def test_luenberger_observer_derivative_is_the_observer_equation():
    sys, _, L = design("B")
    obs = LuenbergerObserver(sys.A, sys.B, sys.C, L)
    rng = np.random.default_rng(1)
    xhat, y, u = rng.normal(size=4), rng.normal(size=2), 0.7
    expected = sys.A @ xhat + sys.B[:, 0] * u + L @ (y - sys.C @ xhat)
    np.testing.assert_allclose(obs.derivative(0.0, xhat, u, y), expected)
    np.testing.assert_allclose(obs.poles.real, sorted(OBSERVER_POLES), atol=1e-8)
    assert LuenbergerObserver.for_params("B", L).derivative(0.0, xhat, u, y) == pytest.approx(
        expected
    )


@pytest.mark.parametrize("Ts", [0.01, 0.1])
def test_discretize_is_zoh_with_the_poles_mapped_by_exp(Ts):
    sys, _, L = design("A")
    disc = LuenbergerObserver(sys.A, sys.B, sys.C, L).discretize(Ts)
    assert isinstance(disc, DiscreteLuenbergerObserver)
    assert disc.sample_time == Ts
    zoh = control.c2d(control.ss(sys.A, sys.B, sys.C, 0), Ts, method="zoh")
    np.testing.assert_allclose(disc.Phi, zoh.A, atol=1e-12)
    np.testing.assert_allclose(disc.Gamma, zoh.B, atol=1e-12)
    np.testing.assert_allclose(
        np.sort(disc.poles.real), np.sort(np.exp(np.array(OBSERVER_POLES) * Ts)), atol=1e-9
    )
    # One update is x̂⁺ = Φ x̂ + Γ u + L_d (y − C x̂).
    xhat, y = np.array([0.1, 0.0, -0.2, 0.3]), np.array([0.05, 0.01])
    np.testing.assert_allclose(
        disc.update(xhat, 1.5, y),
        disc.Phi @ xhat + disc.Gamma[:, 0] * 1.5 + disc.L @ (y - C @ xhat),
    )


def test_observer_objects_check_their_shapes():
    sys, _, L = design("A")
    with pytest.raises(ValueError, match=r"L must have shape \(4, 2\)"):
        LuenbergerObserver(sys.A, sys.B, sys.C, L.T)
    with pytest.raises(ValueError, match="sample_time must be > 0"):
        LuenbergerObserver(sys.A, sys.B, sys.C, L).discretize(0.0)


# -- observers in the loop -------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_estimation_error_decays_on_the_nonlinear_model(preset):
    _, K, L = design(preset)
    sim = simulate(preset, X0, 6.0, K=K, observer=L, xhat0=[0.1, 0.0, 0.0, -0.2])
    assert sim.status == "ok", sim.message
    assert sim.xhat.shape == sim.x.shape
    np.testing.assert_array_equal(sim.xhat[:, 0], [0.1, 0.0, 0.0, -0.2])
    error = np.linalg.norm(sim.x - sim.xhat, axis=0)
    assert error[0] > 0.1
    # Poles at −4…−7: after 3 s the error is down by far more than e^{-4·3}·(transient).
    assert np.max(error[sim.t >= 3.0]) < 1e-3 * error[0]
    assert np.linalg.norm(sim.x[:, -1]) < 0.05  # and the loop on x̂ stabilises the rod


def test_continuous_observer_matches_the_hand_written_augmented_system():
    sys, K, L = design("A")
    xhat0 = np.array([0.0, 0.1, 0.05, 0.0])
    t_eval = np.linspace(0.0, 5.0, 26)
    sim = simulate(
        "A", X0, 5.0, K=K, observer=L, xhat0=xhat0, t_eval=t_eval, rtol=1e-10, atol=1e-12
    )

    def rhs(t, z):
        x, xhat = z[:4], z[4:]
        u = -(K @ xhat).item()
        return np.r_[
            model.dynamics(x, u, "A"), sys.A @ xhat + sys.B[:, 0] * u + L @ (C @ x - C @ xhat)
        ]

    ref = solve_ivp(rhs, (0, 5), np.r_[X0, xhat0], t_eval=t_eval, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sim.x, ref.y[:4], atol=1e-7)
    np.testing.assert_allclose(sim.xhat, ref.y[4:], atol=1e-7)
    np.testing.assert_allclose(sim.u, -(K @ sim.xhat)[0], rtol=1e-12)


def test_with_saturation_the_observer_sees_the_saturated_force():
    sys, K, L = design("A")
    xhat0 = np.array([0.0, 0.0, 0.1, 0.0])
    t_eval = np.linspace(0.0, 8.0, 41)
    sim = simulate(
        "A", X0, 8.0, K=K, observer=L, u_max=2.0, xhat0=xhat0, t_eval=t_eval, rtol=1e-10, atol=1e-12
    )
    assert np.max(np.abs(sim.u)) == pytest.approx(2.0)
    error = np.linalg.norm(sim.x - sim.xhat, axis=0)
    assert np.max(error[sim.t >= 4.0]) < 1e-3 * error[0]

    def rhs(t, z):
        x, xhat = z[:4], z[4:]
        u = np.clip(-(K @ xhat).item(), -2.0, 2.0)
        return np.r_[
            model.dynamics(x, u, "A"), sys.A @ xhat + sys.B[:, 0] * u + L @ (C @ x - C @ xhat)
        ]

    ref = solve_ivp(rhs, (0, 8), np.r_[X0, xhat0], t_eval=t_eval, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sim.xhat, ref.y[4:], atol=1e-6)


def test_sampled_observer_error_decays_and_is_held_between_samples():
    _, K, L = design("A")
    Ts = 0.02
    sim = simulate("A", X0, 6.0, K=K, observer=L, sample_time=Ts, xhat0=[0.1, 0, 0, 0])
    assert sim.status == "ok"
    error = np.linalg.norm(sim.x - sim.xhat, axis=0)
    assert np.max(error[sim.t >= 3.0]) < 1e-2 * error[0]
    k = np.floor(sim.t / Ts + 1e-9).astype(int)
    for i in (0, 7, 123):
        held = sim.xhat[:, k == i]
        np.testing.assert_array_equal(held, held[:, [0]] * np.ones((1, held.shape[1])))


def test_a_discrete_observer_object_is_used_as_it_is():
    sys, K, L = design("A")
    disc = LuenbergerObserver(sys.A, sys.B, sys.C, L).discretize(0.05)
    a = simulate("A", X0, 3.0, K=K, observer=disc, sample_time=0.05)
    b = simulate("A", X0, 3.0, K=K, observer=L, sample_time=0.05)
    np.testing.assert_array_equal(a.xhat, b.xhat)
    with pytest.raises(ValueError, match="sample time"):
        simulate("A", X0, 3.0, K=K, observer=disc, sample_time=0.01)


def test_any_object_with_derivative_is_an_observer():
    class Silly:
        """An observer that trusts the measurement for r and φ and keeps v = ω = 0."""

        def derivative(self, t, xhat, u, y):
            return 50.0 * (np.array([y[0], 0.0, y[1], 0.0]) - xhat)

    sim = simulate("B", X0, 2.0, controller=lambda t, x: 0.0, observer=Silly())
    np.testing.assert_allclose(sim.xhat[2, -1], sim.x[2, -1], atol=0.05)


def test_observed_noisy_runs_repeat_with_the_seed():
    _, K, L = design("A")
    kwargs = {"K": K, "observer": L, "sensor_noise": [0.005, 0.002], "actuator_noise": 0.2}
    a = simulate("A", X0, 2.0, seed=5, **kwargs)
    b = simulate("A", X0, 2.0, seed=5, **kwargs)
    c = simulate("A", X0, 2.0, seed=6, **kwargs)
    np.testing.assert_array_equal(a.xhat, b.xhat)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.allclose(a.xhat[:, -1], c.xhat[:, -1])


def test_bad_observers_are_rejected():
    with pytest.raises(ValueError, match=r"observer gain L must have shape \(4, 2\)"):
        simulate("A", X0, 1.0, observer=np.ones((2, 4)))
    with pytest.raises(TypeError, match="observer must be"):
        simulate("A", X0, 1.0, observer="kalman")
    with pytest.raises(ValueError, match="xhat0 must have 4 entries"):
        simulate("A", X0, 1.0, observer=np.ones((4, 2)), xhat0=[0, 0])


def test_a_duck_typed_observer_gives_the_same_run_as_the_luenberger_class():
    sys, K, L = design("B")
    obs = LuenbergerObserver(sys.A, sys.B, sys.C, L)

    class Wrapped:
        def derivative(self, t, xhat, u, y):
            return obs.derivative(t, xhat, u, y)

    kwargs = {"u_max": 20.0, "sensor_noise": 0.01, "actuator_noise": 0.5, "seed": 2}
    t = np.linspace(0.0, 2.0, 21)
    fast = simulate("B", X0, 2.0, K=K, observer=obs, t_eval=t, **kwargs)
    duck = simulate("B", X0, 2.0, K=K, observer=Wrapped(), t_eval=t, **kwargs)
    law = simulate(
        "B", X0, 2.0, controller=lambda t, x: -(K @ x).item(), observer=L, t_eval=t, **kwargs
    )
    np.testing.assert_allclose(duck.x, fast.x, atol=1e-7)
    np.testing.assert_allclose(duck.xhat, fast.xhat, atol=1e-7)
    np.testing.assert_allclose(law.xhat, fast.xhat, atol=1e-7)
    np.testing.assert_allclose(duck.u, fast.u, atol=1e-6)
