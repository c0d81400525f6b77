"""The unstable mode's bound and the Lyapunov level set, checked against independent forms."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, null_space

import pendlab
from pendlab.saturation_bounds import lyapunov_level_set, unstable_mode_bound

AT_REST = np.array([0.0, 0.0, 1.0, 0.0])  # the direction of a rod released at rest


def gains(preset):
    lin = pendlab.linearize(preset)
    K_place = control.place(lin.A, lin.B, [-1, -2, -3, -4])
    K_lqr, _, _ = control.lqr(lin.A, lin.B, np.eye(4), 1.0)
    return lin, K_place, K_lqr


# -- the unstable mode -----------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_left_eigenvector_solves_the_transposed_eigenproblem(preset):
    lin = pendlab.linearize(preset)
    bound = unstable_mode_bound(lin.A, lin.B, 2.0)
    # independently: λ the largest eigenvalue, w spanning the null space of Aᵀ − λI
    lam = np.linalg.eigvals(lin.A).real.max()
    assert bound.eigenvalue == pytest.approx(lam, rel=1e-10)
    w = null_space(lin.A.T - lam * np.eye(4))[:, 0]
    np.testing.assert_allclose(bound.w, w / w[-1], atol=1e-9)
    np.testing.assert_allclose(bound.w @ lin.A, lam * bound.w, atol=1e-9)
    # w_r = 0 (A's first column is zero) and w_φ = λ w_ω (A's last column is e_φ)
    assert bound.w[0] == pytest.approx(0.0, abs=1e-12)
    assert bound.w[2] == pytest.approx(lam * bound.w[3], rel=1e-10)


@pytest.mark.parametrize("u_max", [0.5, 2.0, 20.0])
def test_without_friction_the_bound_is_the_static_estimate(u_max):
    p = pendlab.PRESETS["A"]
    lin = pendlab.linearize(p)
    bound = unstable_mode_bound(lin.A, lin.B, u_max)
    assert bound.limit_along(AT_REST) == pytest.approx(u_max / ((p.M + p.m) * p.g), rel=1e-12)


def test_bound_scales_with_the_limit_and_friction_makes_it_smaller():
    a = pendlab.linearize("A")
    b = pendlab.linearize("B")
    one = unstable_mode_bound(b.A, b.B, 1.0).limit_along(AT_REST)
    assert unstable_mode_bound(b.A, b.B, 3.0).limit_along(AT_REST) == pytest.approx(3 * one)
    ratio = unstable_mode_bound(a.A, a.B, 2.0).limit_along(AT_REST) / one / 2.0
    assert 6.0 < ratio < 6.3


def test_outside_the_slab_no_admissible_force_turns_the_mode_back():
    lin = pendlab.linearize("B")
    bound = unstable_mode_bound(lin.A, lin.B, 2.0)
    x0 = 1.01 * bound.limit_along(AT_REST) * AT_REST
    assert not bound.contains(x0)
    # push with the best sign at full force all the time: z still grows (the linear model)
    sign = -np.sign(bound.mode(x0) * bound.input_gain)

    def rhs(t, x):
        return lin.A @ x + lin.B.ravel() * sign * 2.0

    sol = solve_ivp(rhs, (0.0, 3.0), x0, rtol=1e-10, atol=1e-12)
    z = bound.w @ sol.y
    assert np.all(np.diff(np.abs(z)) > 0)
    x_in = 0.99 * bound.limit_along(AT_REST) * AT_REST
    assert bound.contains(x_in)
    assert bound.contains(np.column_stack([x_in, x0])).tolist() == [True, False]


def test_measured_limits_on_preset_b_lie_just_below_the_bound():
    # the saturated nonlinear loop from rest: caught just below the bound, lost just above it
    lin, K_place, K_lqr = gains("B")
    limit = unstable_mode_bound(lin.A, lin.B, 2.0).limit_along(AT_REST)
    t = np.linspace(0.0, 15.0, 301)
    for K in (K_place, K_lqr):
        for factor, expect in ((0.95, True), (1.02, False)):
            run = pendlab.simulate("B", factor * limit * AT_REST, 15.0, K=K, u_max=2.0, t_eval=t)
            caught = np.all(np.abs(run.x[2]) < np.pi / 2) and abs(run.x[2, -1]) < 0.01
            assert bool(caught) is expect


def test_unstable_mode_bound_rejects_bad_input():
    lin = pendlab.linearize("A")
    with pytest.raises(ValueError, match="exactly one eigenvalue"):
        unstable_mode_bound(-np.eye(4), lin.B, 1.0)
    with pytest.raises(ValueError, match="exactly one eigenvalue"):
        unstable_mode_bound(np.diag([1.0, 2.0, -1.0, 0.0]), lin.B, 1.0)
    rotation = np.array([[1.0, -2.0], [2.0, 1.0]])  # a complex pair counts as two
    with pytest.raises(ValueError, match="exactly one eigenvalue"):
        unstable_mode_bound(rotation, [1.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="square"):
        unstable_mode_bound(np.ones((4, 3)), lin.B, 1.0)
    with pytest.raises(ValueError, match="shape"):
        unstable_mode_bound(lin.A, np.ones((3, 1)), 1.0)
    with pytest.raises(ValueError, match="not stabilisable"):
        unstable_mode_bound(np.diag([1.0, -1.0]), [0.0, 1.0], 1.0)
    with pytest.raises(ValueError, match="u_max"):
        unstable_mode_bound(lin.A, lin.B, -1.0)
    with pytest.raises(TypeError, match="u_max"):
        unstable_mode_bound(lin.A, lin.B, "2")
    with pytest.raises(TypeError, match="numeric"):
        unstable_mode_bound("A", lin.B, 1.0)
    with pytest.raises(ValueError, match="finite"):
        unstable_mode_bound(np.full((4, 4), np.nan), lin.B, 1.0)


# -- the Lyapunov level set ------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_level_set_solves_the_lyapunov_equation_and_touches_the_limit(preset):
    lin, K_place, K_lqr = gains(preset)
    for K in (K_place, K_lqr):
        cert = lyapunov_level_set(lin.A, lin.B, K, 5.0)
        closed = lin.A - lin.B @ K
        np.testing.assert_allclose(closed.T @ cert.P + cert.P @ closed, -np.eye(4), atol=1e-8)
        assert np.linalg.eigvalsh(cert.P).min() > 0
        x = cert.touching_point()
        assert cert.value(x) == pytest.approx(cert.level, rel=1e-10)
        assert (-K @ x).item() == pytest.approx(5.0, rel=1e-10)
        # independently: max |Kx| over the ellipsoid by sampling its boundary
        rng = np.random.default_rng(0)
        d = rng.standard_normal((4, 20_000))
        d *= np.sqrt(cert.level / cert.value(d))
        assert np.abs(K @ d).max() <= 5.0 * (1 + 1e-12)
        assert np.abs(K @ d).max() > 4.5


def test_a_start_in_the_set_stays_in_it_and_converges_on_the_linear_loop():
    lin, K_place, _ = gains("A")
    cert = lyapunov_level_set(lin.A, lin.B, K_place, 2.0)
    x0 = cert.touching_point() * 0.999
    closed = lin.A - lin.B @ K_place
    xs = np.column_stack([expm(closed * t) @ x0 for t in np.linspace(0.0, 20.0, 401)])
    v = cert.value(xs)
    assert np.all(np.diff(v) < 0)
    assert v[-1] < 1e-6 * v[0]
    assert np.abs(K_place @ xs).max() <= 2.0


def test_slice_boundary_lies_on_the_level_set():
    lin, _, K_lqr = gains("B")
    cert = lyapunov_level_set(lin.A, lin.B, K_lqr, 2.0, Q=np.diag([1.0, 1.0, 10.0, 1.0]))
    edge = cert.slice_boundary(2, 3, n=64)
    assert edge.shape == (2, 64)
    x = np.zeros((4, 64))
    x[2:] = edge
    np.testing.assert_allclose(cert.value(x), cert.level, rtol=1e-10)
    assert cert.contains(0.99 * x).all()
    assert not cert.contains(1.01 * x).any()


def test_lyapunov_level_set_rejects_bad_input():
    lin, K_place, _ = gains("A")
    with pytest.raises(ValueError, match="stable"):
        lyapunov_level_set(lin.A, lin.B, np.zeros((1, 4)), 1.0)
    with pytest.raises(ValueError, match="shape"):
        lyapunov_level_set(lin.A, lin.B, np.ones((2, 4)), 1.0)
    with pytest.raises(ValueError, match="symmetric"):
        lyapunov_level_set(lin.A, lin.B, K_place, 1.0, Q=np.triu(np.ones((4, 4))))
    with pytest.raises(ValueError, match="positive definite"):
        lyapunov_level_set(lin.A, lin.B, K_place, 1.0, Q=-np.eye(4))
    with pytest.raises(ValueError, match="u_max"):
        lyapunov_level_set(lin.A, lin.B, K_place, 0.0)
    cert = lyapunov_level_set(lin.A, lin.B, K_place.ravel(), 1.0)
    with pytest.raises(ValueError, match="state index"):
        cert.slice_boundary(2, 4)
    with pytest.raises(ValueError, match="different"):
        cert.slice_boundary(2, 2)
    with pytest.raises(ValueError, match="shape"):
        cert.contains(np.zeros(3))
