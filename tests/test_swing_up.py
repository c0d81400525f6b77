"""The reference swing-up: the rod's energy, the pumping law, the switch, and the requirement."""

import itertools

import control
import numpy as np
import pytest

import pendlab
from pendlab.swing_up import (
    ANGLE_TOLERANCE,
    CART_TOLERANCE,
    HOLD_TIME,
    SAMPLE_TIME,
    TIME_LIMIT,
    U_MAX,
    check_swing_up,
    held_since,
    run_digital,
    wrap_angle,
)
from pendlab_grader.swing_up import (
    PARAMETER_RANGE,
    SwingUpDesign,
    balancing_gain,
    draw_params,
    pumping_acceleration,
    reference_controller,
    rod_energy,
    swing_up_force,
    switching_region,
    upright_energy,
)

HANGING = np.array([0.0, 0.0, np.pi, 0.0])


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.vstack(
        [
            rng.uniform(-1.0, 1.0, n),
            rng.uniform(-2.0, 2.0, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-6.0, 6.0, n),
        ]
    )


def time_derivative(func, x, xdot, h=1e-6):
    """d/dt func(x(t)) along ẋ, by a central difference."""
    return (func(x + h * xdot) - func(x - h * xdot)) / (2 * h)


# -- the rod's energy --------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_rod_energy_is_the_lectures_uniform_rod_about_its_pivot(preset):
    p = pendlab.PRESETS[preset]
    X = random_states(50)
    phi, omega = X[2], X[3]
    expected = 2.0 / 3.0 * p.m * p.l**2 * omega**2 + p.m * p.g * p.l * np.cos(phi)
    np.testing.assert_allclose(rod_energy(X, p), expected, rtol=1e-12, atol=1e-12)
    # the whole energy of the cart and rod with the cart at rest
    at_rest = X.copy()
    at_rest[1] = 0.0
    np.testing.assert_allclose(rod_energy(X, p), pendlab.energy(at_rest, p), rtol=1e-12)
    assert upright_energy(p) == pytest.approx(p.m * p.g * p.l, rel=1e-12)
    assert rod_energy(HANGING, p) == pytest.approx(-p.m * p.g * p.l, rel=1e-12)
    assert isinstance(rod_energy(HANGING, p), float)


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_the_cart_changes_the_rods_energy_only_through_its_acceleration(preset):
    # dE_rod/dt = −m l v̇ ω cos φ, from (10), whatever the force and the friction.
    p = pendlab.PRESETS[preset]
    X = random_states(40, seed=1)
    forces = np.random.default_rng(2).uniform(-20.0, 20.0, X.shape[1])
    for x, u in zip(X.T, forces, strict=True):
        xdot = pendlab.dynamics(x, u, p)
        rate = time_derivative(lambda y: rod_energy(y, p), x, xdot)
        assert rate == pytest.approx(-p.m * p.l * xdot[1] * x[3] * np.cos(x[2]), abs=1e-6)
        # and the whole energy changes by the force's power less the friction's
        total = time_derivative(lambda y: pendlab.energy(y, p), x, xdot)
        assert total == pytest.approx(u * x[1] - p.b * x[1] ** 2, abs=1e-6)


def test_wrap_angle_maps_into_the_half_open_interval():
    phi = np.linspace(-20.0, 20.0, 2001)
    wrapped = wrap_angle(phi)
    assert np.all((wrapped > -np.pi) & (wrapped <= np.pi))
    np.testing.assert_allclose(np.sin(wrapped), np.sin(phi), atol=1e-12)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(phi), atol=1e-12)
    assert wrap_angle(np.pi) == np.pi
    assert wrap_angle(-np.pi) == np.pi
    assert wrap_angle(3 * np.pi) == pytest.approx(np.pi)


# -- the pumping law -----------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B"])
def test_pumping_moves_the_energy_towards_upright(preset):
    p = pendlab.PRESETS[preset]
    design = SwingUpDesign()
    X = random_states(400, seed=3)
    a = pumping_acceleration(X, p, design)
    assert np.all(np.abs(a) <= design.acceleration_limit * p.g + 1e-12)
    error = rod_energy(X, p) - upright_energy(p)
    rate = -p.m * p.l * a * X[3] * np.cos(X[2])  # dE/dt with the cart at that acceleration
    moving = np.abs(X[3] * np.cos(X[2])) > 1e-9
    assert np.all(rate[moving] * error[moving] <= 0.0)
    assert np.all(rate[moving & (np.abs(error) > 1e-3)] != 0.0)


def test_the_force_produces_the_asked_acceleration():
    p = pendlab.PRESETS["B"]
    design = SwingUpDesign()
    for x in random_states(30, seed=4).T:
        u = swing_up_force(x, p, 1e6, design)  # no saturation in the way
        w_c = design.centering * np.sqrt(3 * p.g / (4 * p.l))
        asked = pumping_acceleration(x, p, design) - w_c**2 * x[0] - 2 * w_c * x[1]
        assert pendlab.dynamics(x, u, p)[1] == pytest.approx(asked, abs=1e-9)
        assert abs(swing_up_force(x, p, 2.0, design)) <= 2.0


def test_hanging_at_rest_the_controller_pushes_the_rod_off():
    controller = reference_controller("A")
    assert not controller.balancing(HANGING)
    assert abs(controller(HANGING)) > 0.5
    # the whole law sees φ only through sin and cos: 3π is the same hanging rod
    assert controller([0.0, 0.0, 3 * np.pi, 0.0]) == pytest.approx(controller(HANGING))


# -- the balancing gain and the switch ----------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B"])
def test_balancing_gain_stabilises_the_sampled_upright_model(preset):
    K = balancing_gain(preset)
    assert K.shape == (1, 4)
    sampled = control.c2d(pendlab.linearize(preset), SAMPLE_TIME, "zoh")
    assert np.abs(np.linalg.eigvals(sampled.A - sampled.B @ K)).max() < 1.0


@pytest.mark.parametrize("preset", ["A", "B"])
def test_switching_region_is_near_upright_where_the_gain_does_not_saturate(preset):
    K = balancing_gain(preset)
    region = switching_region(K, U_MAX, angle=0.5)
    k_phi, k_omega = K[0, 2], K[0, 3]
    half_width = U_MAX / abs(k_omega)  # of the strip |k_φ φ + k_ω ω| < u_max, cart at rest
    for phi in (-0.45, 0.0, 0.45):
        centre = -k_phi * phi / k_omega
        assert region.contains([0.0, 0.0, phi, centre + 0.99 * half_width])
        assert not region.contains([0.0, 0.0, phi, centre + 1.01 * half_width])
    assert region.contains([0.0, 0.0, 2 * np.pi + 0.1, -k_phi * 0.1 / k_omega])  # wrapped
    assert not region.contains([0.0, 0.0, 0.55, -k_phi * 0.55 / k_omega])  # the angle
    assert not region.contains(HANGING)
    X = random_states(200, seed=5)
    inside = region.contains(X)
    assert inside.shape == (200,)
    assert np.array_equal(inside, [region.contains(x) for x in X.T])


def assert_gain_catches_the_switching_region(p):
    """Every start of a grid inside the region, cart at rest, is caught within 15 s."""
    controller = reference_controller(p, U_MAX)
    phi0, omega0 = np.linspace(-0.6, 0.6, 19), np.linspace(-6.0, 6.0, 31)
    PHI, OMEGA = np.meshgrid(phi0, omega0, indexing="ij")
    grid = np.zeros((4, PHI.size))
    grid[2], grid[3] = PHI.ravel(), OMEGA.ravel()
    inside = controller.region.contains(grid).reshape(PHI.shape)
    caught = pendlab.region_of_attraction(p, controller.K, phi0, omega0, u_max=U_MAX)
    assert inside.sum() > 20
    assert caught[inside].all(), f"{p}: {np.count_nonzero(inside & ~caught)} starts lost"


@pytest.mark.parametrize("preset", ["A", "B"])
def test_balancing_gain_catches_every_start_of_the_switching_region(preset):
    assert_gain_catches_the_switching_region(pendlab.PRESETS[preset])


@pytest.mark.slow
def test_balancing_gain_catches_the_switching_region_at_the_corners_of_the_range():
    for values in itertools.product(*PARAMETER_RANGE.values()):
        assert_gain_catches_the_switching_region(
            pendlab.Params(**dict(zip(PARAMETER_RANGE, values, strict=True)))
        )


# -- the requirement -----------------------------------------------------------------------------


def test_held_since_finds_the_first_stretch_long_enough():
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    x = np.zeros((4, t.size))
    x[2] = np.pi
    x[2, (t >= 1.0) & (t < 2.5)] = 0.0  # up for 1.5 s only
    x[2, t >= 4.0] = 2 * np.pi + 0.01  # up for good, wrapped
    assert held_since(t, x) == pytest.approx(4.0)
    assert held_since(t, x, hold=1.4) == pytest.approx(1.0)
    x[0, t >= 5.0] = 0.6  # the cart leaves home at 5 s
    assert held_since(t, x) is None
    assert held_since(t, x, cart=1.0) == pytest.approx(4.0)
    x[0] = 0.0
    x[2, t >= 4.0] = 0.06  # not within 0.05 rad
    assert held_since(t, x) is None
    assert (ANGLE_TOLERANCE, CART_TOLERANCE, HOLD_TIME, TIME_LIMIT) == (0.05, 0.5, 2.0, 20.0)


def test_a_loop_without_force_does_not_swing_up():
    result = check_swing_up("A", lambda x: 0.0)
    assert not result.held
    assert result.t_up is None
    assert result.peak_u == 0.0


def assert_up_and_held(p):
    result = check_swing_up(p, reference_controller(p, U_MAX), U_MAX)
    assert result.sim.status == "ok", result.sim.message
    assert result.held, f"{p}: not up and held within {TIME_LIMIT} s"
    assert result.t_up <= TIME_LIMIT - HOLD_TIME
    assert result.peak_u <= U_MAX
    return result


@pytest.mark.parametrize("preset", ["A", "B"])
def test_reference_design_swings_the_presets_up_and_holds_them(preset):
    result = assert_up_and_held(pendlab.PRESETS[preset])
    sim = result.sim
    # a computer's force: held between the samples of 100 Hz
    steps = np.flatnonzero(np.diff(sim.u))
    np.testing.assert_allclose(np.mod(sim.t[steps + 1] + 1e-9, SAMPLE_TIME), 1e-9, atol=1e-8)
    assert result.t_up < 8.0
    assert result.peak_r < 1.0


@pytest.mark.parametrize("p", draw_params(2026, 3), ids=lambda p: f"M={p.M:.2f},l={p.l:.2f}")
def test_reference_design_swings_drawn_parameters_up(p):
    assert_up_and_held(p)


@pytest.mark.slow
def test_reference_design_swings_fifty_drawn_sets_up():
    # The sweep exercise 8 relies on (about 100 s).
    times = [assert_up_and_held(p).t_up for p in draw_params(1, 50)]
    assert max(times) < 12.0


@pytest.mark.slow
def test_reference_design_swings_the_corners_of_the_range_up():
    # The extremes: the longest rods with the most friction take the longest (about 12.6 s).
    for values in itertools.product(*PARAMETER_RANGE.values()):
        assert_up_and_held(pendlab.Params(**dict(zip(PARAMETER_RANGE, values, strict=True))))


def test_draw_params_stays_in_the_range_and_repeats_with_its_seed():
    sets = draw_params(7, 20)
    assert sets == draw_params(np.random.default_rng(7), 20)
    for name, (low, high) in PARAMETER_RANGE.items():
        assert all(low <= getattr(p, name) <= high for p in sets)
    assert all(p.g == 9.8 for p in sets)
    assert draw_params(0, 0) == []


def test_run_digital_starts_hanging_and_clips_the_force():
    sim = run_digital("B", lambda x: 100.0, 5.0, t_final=0.05)
    np.testing.assert_array_equal(sim.x[:, 0], HANGING)
    assert np.all(sim.u == 5.0)
    assert sim.sample_time == SAMPLE_TIME


# -- input validation ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: rod_energy([0.0, 0.0, 1.0], "A"), ValueError, "shape"),
        (lambda: rod_energy([0.0, 0.0, np.nan, 0.0], "A"), ValueError, "finite"),
        (lambda: rod_energy("hanging", "A"), TypeError, "state"),
        (lambda: rod_energy(HANGING, 3), TypeError, "Params"),
        (lambda: upright_energy("D"), ValueError, "preset"),
        (lambda: swing_up_force(HANGING, "A", None), ValueError, "u_max"),
        (lambda: swing_up_force(np.zeros((4, 2)), "A", 5.0), ValueError, "one state"),
        (lambda: reference_controller("A", 0.0), ValueError, "u_max"),
        (lambda: reference_controller("A", None), ValueError, "u_max"),
        (lambda: reference_controller("A", design={"energy_gain": 1}), TypeError, "design"),
        (lambda: reference_controller("A")(np.zeros(3)), ValueError, "shape"),
        (lambda: SwingUpDesign(energy_gain=-1.0), ValueError, "energy_gain"),
        (lambda: SwingUpDesign(switch_angle=0.0), ValueError, "switch_angle"),
        (lambda: SwingUpDesign(weights=(1.0, 1.0, 1.0)), ValueError, "weights"),
        (lambda: balancing_gain("A", sample_time=0.0), ValueError, "sample_time"),
        (lambda: balancing_gain("A", weights=(1, 1, -1, 1)), ValueError, "weights"),
        (lambda: switching_region(np.ones(4), 20.0, angle=-0.1), ValueError, "angle"),
        (lambda: switching_region(np.ones(3), 20.0), ValueError, "shape"),
        (lambda: switching_region(np.ones(4), 0.0), ValueError, "u_max"),
        (lambda: run_digital("A", 5.0), TypeError, "callable"),
        (lambda: run_digital("A", lambda x: 0.0, None), ValueError, "u_max"),
        (lambda: check_swing_up("A", lambda x: 0.0, -1.0), ValueError, "u_max"),
        (lambda: held_since(np.arange(3.0), np.zeros((4, 2))), ValueError, "shape"),
        (lambda: held_since(np.arange(3.0), np.zeros((4, 3)), hold=0.0), ValueError, "hold"),
        (lambda: draw_params(0, -1), ValueError, "n must"),
    ],
)
def test_public_functions_reject_bad_input_with_a_clear_message(call, error, match):
    with pytest.raises(error, match=match):
        call()
