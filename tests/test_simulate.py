"""simulate: the nonlinear closed loop with feedback, saturation, noise, sampling, divergence."""

import time

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendlab
from pendlab import criteria, model
from pendlab.simulation import (
    ControllerError,
    Simulation,
    region_of_attraction,
    simulate,
    simulate_many,
)

POLES = [-1, -2, -3, -4]


def gains(preset):
    sys = pendlab.linearize(preset)
    K_place = control.place(sys.A, sys.B, POLES)
    K_lqr, _, _ = control.lqr(sys.A, sys.B, np.eye(4), 1)
    return {"place": K_place, "lqr": K_lqr}


GAINS = {preset: gains(preset) for preset in "ABC"}
X0 = np.array([0.0, 0.0, 0.2, 0.0])


def reference(p, x0, t_eval, u_of_x, **kwargs):
    """The same closed loop through solve_ivp and model.dynamics, with tight tolerances."""
    sol = solve_ivp(
        lambda t, x: model.dynamics(x, u_of_x(t, x), p),
        (0.0, t_eval[-1]),
        x0,
        t_eval=t_eval,
        rtol=1e-10,
        atol=1e-12,
        **kwargs,
    )
    assert sol.success
    return sol.y


# -- the closed loop converges ---------------------------------------------------------------


@pytest.mark.parametrize("design", ["place", "lqr"])
@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_feedback_stabilises_the_nonlinear_model_from_0_2_rad(preset, design):
    # LQR with Q = I, R = 1 has a slow cart mode (≈ −0.1 1/s) on B and C: give it time.
    sim = simulate(preset, X0, 60.0, K=GAINS[preset][design])
    assert isinstance(sim, Simulation)
    assert sim.status == "ok", sim.message
    assert sim.t[0] == 0.0
    assert sim.t[-1] == pytest.approx(60.0)
    assert sim.x.shape == (4, sim.t.size)
    assert sim.u.shape == (sim.t.size,)
    assert sim.y.shape == (2, sim.t.size)
    assert sim.xhat is None
    np.testing.assert_array_equal(sim.x[:, 0], X0)
    assert np.linalg.norm(sim.x[:, -1]) < 1e-2
    assert np.max(np.abs(sim.x[2])) < 0.5  # the rod never falls over on the way


@pytest.mark.parametrize("preset", ["A", "C"])
def test_simulate_matches_a_plain_solve_ivp_of_the_same_loop(preset):
    K = GAINS[preset]["lqr"]
    t_eval = np.linspace(0.0, 8.0, 41)
    sim = simulate(preset, [0.1, -0.2, 0.4, 0.3], 8.0, K=K, t_eval=t_eval, rtol=1e-10, atol=1e-12)
    expected = reference(
        pendlab.PRESETS[preset], [0.1, -0.2, 0.4, 0.3], t_eval, lambda t, x: -(K @ x).item()
    )
    np.testing.assert_array_equal(sim.t, t_eval)
    np.testing.assert_allclose(sim.x, expected, atol=1e-7)
    np.testing.assert_allclose(sim.u, -(K @ sim.x)[0], rtol=1e-12)
    np.testing.assert_allclose(sim.y, model.OUTPUT_MATRIX @ sim.x)


def test_gain_shapes_and_controller_give_the_same_run():
    K = GAINS["B"]["place"]
    a = simulate("B", X0, 5.0, K=K)
    b = simulate("B", X0, 5.0, K=np.ravel(K))
    c = simulate("B", X0, 5.0, K=np.ravel(K).tolist())
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.x, c.x)
    d = simulate("B", X0, 5.0, controller=lambda t, x: -(K @ x).item(), t_eval=a.t)
    np.testing.assert_allclose(d.x, a.x, atol=1e-6)
    np.testing.assert_allclose(d.u, a.u, atol=1e-5)


def test_params_object_and_preset_name_are_the_same():
    K = GAINS["A"]["lqr"]
    np.testing.assert_array_equal(
        simulate("A", X0, 3.0, K=K).x, simulate(pendlab.PRESETS["A"], X0, 3.0, K=K).x
    )


def test_without_feedback_the_rod_falls_and_energy_is_conserved():
    sim = simulate("A", [0.0, 0.0, 0.1, 0.0], 3.0, rtol=1e-10, atol=1e-12)
    assert sim.status == "ok"
    np.testing.assert_array_equal(sim.u, 0.0)
    assert np.max(np.abs(sim.x[2])) > 1.0
    e = model.energy(sim.x, "A")
    np.testing.assert_allclose(e, e[0], rtol=1e-8)


def test_hanging_at_rest_stays_there():
    sim = simulate("B", model.equilibrium("hanging"), 5.0)
    # sin(π) is 1.2e-16 in floating point, not 0: a tiny drift is physics of the rounding.
    np.testing.assert_allclose(sim.x[:, -1], [0.0, 0.0, np.pi, 0.0], atol=1e-7)


def test_a_time_varying_controller_gets_the_time():
    seen = []

    def push(t, x):
        seen.append(t)
        return 1.0 if t < 1.0 else 0.0

    sim = simulate("B", model.equilibrium("hanging"), 2.0, controller=push, t_eval=[0.0, 0.5, 1.5])
    assert max(seen) == pytest.approx(2.0)
    np.testing.assert_array_equal(sim.u, [1.0, 1.0, 0.0])


def test_t_eval_chooses_the_output_times():
    t_eval = np.linspace(0.0, 4.0, 9)
    sim = simulate("A", X0, 4.0, K=GAINS["A"]["lqr"], t_eval=t_eval)
    np.testing.assert_array_equal(sim.t, t_eval)
    partial = simulate("A", X0, 4.0, K=GAINS["A"]["lqr"], t_eval=[1.0, 2.0])
    np.testing.assert_allclose(partial.x, sim.x[:, [2, 4]], atol=1e-6)


# -- saturation ------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_applied_force_never_exceeds_u_max(preset):
    K = GAINS[preset]["place"]
    free = simulate(preset, X0, 10.0, K=K)
    u_max = 0.5 * np.max(np.abs(free.u))
    sim = simulate(preset, X0, 10.0, K=K, u_max=u_max)
    assert sim.u_max == u_max
    assert np.max(np.abs(sim.u)) <= u_max
    assert np.max(np.abs(sim.u)) == pytest.approx(u_max)  # the limit is actually reached
    # and the run is the Saturation block's: u = clip(−K x).
    np.testing.assert_allclose(sim.u, np.clip(-(K @ sim.x)[0], -u_max, u_max))


def test_saturation_matches_a_plain_solve_ivp():
    K = GAINS["A"]["lqr"]
    t_eval = np.linspace(0.0, 6.0, 31)
    sim = simulate("A", X0, 6.0, K=K, u_max=1.0, t_eval=t_eval, rtol=1e-10, atol=1e-12)
    expected = reference(
        pendlab.PRESETS["A"], X0, t_eval, lambda t, x: np.clip(-(K @ x).item(), -1.0, 1.0)
    )
    np.testing.assert_allclose(sim.x, expected, atol=1e-6)


def test_a_start_caught_without_saturation_is_lost_with_a_small_u_max():
    K = GAINS["A"]["lqr"]
    start = [0.0, 0.0, 0.5, 0.0]
    assert np.linalg.norm(simulate("A", start, 20.0, K=K).x[:, -1]) < 1e-3
    lost = simulate("A", start, 20.0, K=K, u_max=1.0)
    assert lost.status == "diverged" or np.max(np.abs(lost.x[2])) > np.pi / 2
    assert np.max(np.abs(lost.u)) <= 1.0


# -- divergence ------------------------------------------------------------------------------


def test_the_hard_case_returns_quickly_and_says_diverged():
    # Preset C, poles {−1,…,−4}, φ0 = 1 rad: the rod spins, the cart runs away and the
    # equations become so fast that a plain solve_ivp takes minutes.
    start = time.perf_counter()
    sim = simulate("C", [0.0, 0.0, 1.0, 0.0], 10.0, K=GAINS["C"]["place"])
    elapsed = time.perf_counter() - start
    assert sim.status == "diverged"
    assert sim.diverged
    assert "diverged at t =" in sim.message
    assert sim.t[-1] < 10.0
    assert elapsed < 5.0  # generous: it takes milliseconds


def test_divergence_limits_are_configurable_and_named_in_the_message():
    K = GAINS["A"]["lqr"]
    sim = simulate("A", X0, 10.0, K=K, r_max=0.05)
    assert sim.status == "diverged"
    assert "|r|" in sim.message
    assert "r_max" in sim.message
    assert abs(sim.x[0, -1]) > 0.05
    assert np.all(np.abs(sim.x[0, :-1]) <= 0.05)
    sim = simulate("A", [0.0, 0.0, 0.1, 0.0], 10.0, omega_max=2.0)
    assert sim.status == "diverged"
    assert "|omega|" in sim.message
    sim = simulate("A", [0.0, 0.0, 0.1, 0.0], 10.0, v_max=0.5)
    assert sim.status == "diverged"
    assert "|v|" in sim.message


def test_max_steps_stops_a_run_honestly():
    sim = simulate("A", X0, 10.0, K=GAINS["A"]["lqr"], max_steps=5)
    assert sim.status == "diverged"
    assert "max_steps" in sim.message
    assert sim.t.size == 6


def test_divergence_with_t_eval_keeps_the_points_before_it():
    sim = simulate("C", [0.0, 0.0, 1.0, 0.0], 10.0, K=GAINS["C"]["place"], t_eval=[0, 0.5, 1, 5])
    assert sim.status == "diverged"
    np.testing.assert_array_equal(sim.t, [0.0, 0.5, 1.0])


# -- sampled loop ----------------------------------------------------------------------------


def test_a_small_sample_time_matches_the_continuous_loop():
    K = GAINS["A"]["lqr"]
    t_eval = np.linspace(0.0, 8.0, 81)
    cont = simulate("A", X0, 8.0, K=K, t_eval=t_eval)
    scale = np.max(np.abs(cont.x), axis=1, keepdims=True)
    errors = []
    for Ts in (0.02, 0.002):
        samp = simulate("A", X0, 8.0, K=K, t_eval=t_eval, sample_time=Ts)
        assert samp.sample_time == Ts
        errors.append(np.max(np.abs(samp.x - cont.x) / scale))
    # The hold delays u by Ts/2 on average: the error is first order in Ts.
    assert errors[1] < 0.005
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.2)


def test_the_sampled_input_is_held_between_samples():
    K = GAINS["A"]["lqr"]
    Ts = 0.1
    sim = simulate("A", X0, 2.0, K=K, sample_time=Ts)
    k = np.floor(sim.t / Ts + 1e-9).astype(int)
    k[-1] = min(k[-1], 19)
    for i in range(20):
        held = sim.u[k == i]
        assert held.size >= 1
        np.testing.assert_array_equal(held, held[0])
        # The value held is the law at the sample instant.
        at_sample = sim.x[:, np.flatnonzero(k == i)[0]]
        assert held[0] == pytest.approx(-(K @ at_sample).item())


def test_a_large_sample_time_destabilises_the_loop():
    K = GAINS["A"]["place"]
    assert simulate("A", X0, 20.0, K=K, sample_time=0.02).status == "ok"
    slow = simulate("A", X0, 20.0, K=K, sample_time=0.5)
    assert slow.status == "diverged" or np.max(np.abs(slow.x[2])) > np.pi / 2


# -- noise -----------------------------------------------------------------------------------


def noisy(seed, **kwargs):
    return simulate(
        "B",
        X0,
        3.0,
        K=GAINS["B"]["lqr"],
        sensor_noise=[0.01, 0.002],
        actuator_noise=0.5,
        seed=seed,
        **kwargs,
    )


def test_the_same_seed_gives_an_identical_run():
    a, b = noisy(7), noisy(7)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)


def test_different_seeds_give_different_runs():
    a, b = noisy(7), noisy(8)
    assert not np.allclose(a.u[: min(a.u.size, b.u.size)], b.u[: min(a.u.size, b.u.size)])
    assert not np.allclose(a.y[:, -1], b.y[:, -1])


def test_noise_is_held_over_its_sample_period_and_has_the_right_size():
    K = GAINS["B"]["lqr"]
    sim = simulate("B", X0, 20.0, K=K, sensor_noise=[0.01, 0.002], seed=1, noise_period=0.05)
    n = sim.y - model.OUTPUT_MATRIX @ sim.x
    k = np.floor(sim.t / 0.05 + 1e-9).astype(int)
    first = np.array([n[:, np.flatnonzero(k == i)[0]] for i in range(400)]).T
    for i in range(0, 400, 37):
        np.testing.assert_allclose(n[:, k == i], first[:, [i]] * np.ones((1, np.sum(k == i))))
    # 400 independent draws: the sample std is within 20 % of the one asked for.
    np.testing.assert_allclose(first.std(axis=1), [0.01, 0.002], rtol=0.2)
    # State feedback without an observer uses the true state: sensor noise alone leaves x as is.
    np.testing.assert_allclose(sim.x, simulate("B", X0, 20.0, K=K, t_eval=sim.t).x, atol=1e-6)


def test_actuator_noise_moves_the_plant_and_respects_saturation():
    sim = noisy(3, u_max=15.0)
    assert np.max(np.abs(sim.u)) <= 15.0
    assert np.max(np.abs(sim.u)) == pytest.approx(15.0)
    clean = simulate("B", X0, 3.0, K=GAINS["B"]["lqr"], u_max=15.0, t_eval=sim.t)
    assert np.max(np.abs(sim.x - clean.x)) > 1e-3


def test_zero_noise_is_no_noise():
    a = simulate("A", X0, 3.0, K=GAINS["A"]["lqr"], sensor_noise=0.0, actuator_noise=0.0, seed=1)
    b = simulate("A", X0, 3.0, K=GAINS["A"]["lqr"])
    np.testing.assert_array_equal(a.x, b.x)


# -- batches ---------------------------------------------------------------------------------


def test_simulate_many_agrees_with_simulate():
    K = GAINS["A"]["lqr"]
    X = np.array([[0.0, 0.0, 0.2, 0.0], [0.5, -0.3, -0.6, 1.0], [0.0, 0.0, 2.0, 0.0]]).T
    batch = simulate_many("A", X, 5.0, K=K, u_max=20.0)
    assert batch.x.shape == (4, 3, batch.t.size)
    assert batch.u.shape == (3, batch.t.size)
    for i in range(3):
        one = simulate("A", X[:, i], 5.0, K=K, u_max=20.0, t_eval=batch.t[batch.t <= 5.0])
        assert one.status == batch.status[i]
        n = one.t.size
        if one.status == "ok":
            np.testing.assert_allclose(batch.x[:, i, :n], one.x, atol=1e-5)
            np.testing.assert_allclose(batch.u[i, :n], one.u, atol=1e-4)


def test_simulate_many_with_a_vectorised_controller():
    K = GAINS["A"]["lqr"]
    X = np.array([[0.0, 0.0, 0.2, 0.0], [0.0, 0.0, -0.3, 0.5]]).T
    a = simulate_many("A", X, 3.0, K=K)
    b = simulate_many("A", X, 3.0, controller=lambda t, X: -(K @ X)[0])
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12)


def test_simulate_many_freezes_diverged_traces():
    X = np.array([[0.0, 0.0, 0.2, 0.0], [0.0, 0.0, 1.0, 0.0]]).T
    batch = simulate_many("C", X, 10.0, K=GAINS["C"]["place"])
    np.testing.assert_array_equal(batch.status, ["ok", "diverged"])
    assert 0.0 < batch.t_diverged[1] < 10.0
    assert np.isnan(batch.t_diverged[0])
    assert np.all(np.isnan(batch.x[:, 1, -1]))
    np.testing.assert_array_equal(batch.caught(), [True, False])
    np.testing.assert_array_equal(batch.outcomes(), ["caught", "diverged"])


def test_region_of_attraction_agrees_with_per_point_simulate():
    K = GAINS["A"]["lqr"]
    phi0 = np.linspace(-1.4, 1.4, 5)
    omega0 = np.linspace(-3.0, 3.0, 4)
    roa = region_of_attraction("A", K, phi0, omega0, u_max=5.0, t_final=10.0)
    assert roa.shape == (5, 4)
    assert roa.dtype == bool
    assert roa.any()
    assert not roa.all()
    for i, phi in enumerate(phi0):
        for j, omega in enumerate(omega0):
            sim = simulate("A", [0.0, 0.0, phi, omega], 10.0, K=K, u_max=5.0)
            caught = sim.status == "ok" and criteria.caught(sim.x)
            assert roa[i, j] == caught, (phi, omega, sim.message)


def test_region_of_attraction_orientation_rows_phi_columns_omega():
    K = GAINS["A"]["lqr"]
    roa = region_of_attraction("A", K, [0.1, 3.0], [0.0, 0.1, -0.1], t_final=10.0)
    assert roa.shape == (2, 3)
    np.testing.assert_array_equal(roa, [[True, True, True], [False, False, False]])


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"K": [1, 2, 3]}, r"K must have shape"),
        ({"K": np.ones((2, 4))}, r"K must have shape"),
        ({"K": [1, 2, np.nan, 4]}, "K must be finite"),
        ({"u_max": 0.0}, "u_max must be"),
        ({"u_max": -2.0}, "u_max must be"),
        ({"t_final": 0.0}, "t_final must be > 0"),
        ({"t_final": -1.0}, "t_final must be > 0"),
        ({"t_final": np.inf}, "t_final must be a finite number"),
        ({"sample_time": 0.0}, "sample_time must be > 0"),
        ({"sample_time": -0.1}, "sample_time must be > 0"),
        ({"sensor_noise": -0.1}, "sensor_noise must be finite and >= 0"),
        ({"sensor_noise": [0.1, -0.1]}, "sensor_noise must be finite and >= 0"),
        ({"sensor_noise": [0.1, 0.1, 0.1]}, "sensor_noise must be 1 or 2"),
        ({"actuator_noise": -1.0}, "actuator_noise must be finite and >= 0"),
        ({"noise_period": 0.0}, "noise_period must be > 0"),
        ({"t_eval": [0.0, 2.0, 1.0]}, "strictly increasing"),
        ({"t_eval": [0.0, 20.0]}, r"within \[0, t_final\]"),
        ({"xhat0": [0, 0, 0, 0]}, "give an observer"),
        ({"method": "Euler"}, "unknown method"),
        ({"K": [1, 2, 3, 4], "controller": lambda t, x: 0.0}, "not both"),
    ],
)
def test_bad_input_is_a_value_error_saying_what_was_expected(kwargs, match):
    args = {"t_final": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate("A", X0, **args)


@pytest.mark.parametrize(
    "x0", [[0, 0, 0.1], [0, 0, 0.1, 0, 0], np.zeros((4, 2)), [0, 0, np.nan, 0]]
)
def test_x0_must_be_four_finite_numbers(x0):
    with pytest.raises(ValueError, match="x0 must"):
        simulate("A", x0, 1.0)


def test_controller_must_be_callable():
    with pytest.raises(TypeError, match="callable"):
        simulate("A", X0, 1.0, controller=[1, 2, 3, 4])


def test_an_exception_in_the_controller_surfaces_with_its_time():
    def broken(t, x):
        if t > 0.25:
            raise ZeroDivisionError("no force today")
        return 0.0

    with pytest.raises(ControllerError, match=r"ZeroDivisionError at t = 0\.2[5-9]\d* s") as info:
        simulate("A", X0, 1.0, controller=broken)
    assert 0.25 < info.value.t < 0.5
    assert isinstance(info.value.__cause__, ZeroDivisionError)
    assert "no force today" in str(info.value)


def test_a_controller_returning_nonsense_is_named():
    with pytest.raises(ValueError, match="must return one force"):
        simulate("A", X0, 1.0, controller=lambda t, x: [1.0, 2.0])
    with pytest.raises(ValueError, match="non-finite force"):
        simulate("A", X0, 1.0, controller=lambda t, x: np.nan)


def test_batch_input_is_checked():
    with pytest.raises(ValueError, match=r"X0 must have shape \(4, N\)"):
        simulate_many("A", np.zeros((3, 5)), 1.0)
    with pytest.raises(ValueError, match="t_final must be > 0"):
        region_of_attraction("A", [1, 2, 3, 4], [0.1], [0.0], t_final=0.0)
    with pytest.raises(ValueError, match="u_max must be"):
        region_of_attraction("A", [1, 2, 3, 4], [0.1], [0.0], u_max=-1.0)


def test_the_main_verbs_are_functions_at_the_top_level():
    assert pendlab.simulate is simulate
    assert pendlab.simulate_many is simulate_many
    assert pendlab.region_of_attraction is region_of_attraction
    assert pendlab.Simulation is Simulation
    sim = pendlab.simulate("A", X0, 1.0, K=GAINS["A"]["lqr"])
    assert isinstance(sim, Simulation)


def test_t_eval_on_sample_and_noise_instants_gives_each_time_once():
    # 0.3 is not exactly 3 × 0.1 in floating point: no time may be recorded twice or lost.
    t_eval = np.round(np.arange(0.0, 2.0 + 1e-9, 0.1), 10)
    K = GAINS["A"]["lqr"]
    for kwargs in ({"sample_time": 0.1}, {"sensor_noise": 0.01, "noise_period": 0.1, "seed": 1}):
        sim = simulate("A", X0, 2.0, K=K, t_eval=t_eval, **kwargs)
        np.testing.assert_array_equal(sim.t, t_eval)
        assert sim.x.shape == (4, t_eval.size)


def test_region_of_attraction_agrees_on_the_hard_preset_c():
    K = GAINS["C"]["place"]
    phi0 = np.array([-1.0, 0.3, 0.9])
    omega0 = np.array([-1.0, 0.5])
    roa = region_of_attraction("C", K, phi0, omega0, t_final=10.0)
    assert roa.any()
    assert not roa.all()
    for i, phi in enumerate(phi0):
        for j, omega in enumerate(omega0):
            sim = simulate("C", [0.0, 0.0, phi, omega], 10.0, K=K)
            caught = sim.status == "ok" and criteria.caught(sim.x)
            assert roa[i, j] == caught, (phi, omega, sim.message)


def test_sensor_noise_draws_do_not_depend_on_actuator_noise():
    K = GAINS["B"]["lqr"]
    t = np.linspace(0.0, 1.0, 11)
    only = simulate("B", X0, 1.0, K=K, sensor_noise=0.01, seed=4, t_eval=t)
    both = simulate("B", X0, 1.0, K=K, sensor_noise=0.01, actuator_noise=0.3, seed=4, t_eval=t)
    n_only = only.y - model.OUTPUT_MATRIX @ only.x
    n_both = both.y - model.OUTPUT_MATRIX @ both.x
    np.testing.assert_allclose(n_only, n_both, atol=1e-12)
