"""pendlab.linear_analysis, each result against an independent form."""

import control
import numpy as np
import pytest

import pendlab
from pendlab.linear_analysis import (
    LoopMargins,
    brysons_rule,
    delayed_closed_loop,
    loop_margins,
    loop_transfer,
    position_zero,
    reference_gain,
    sensitivity_peak_bound,
)

POLES = [-1.0, -2.0, -3.0, -4.0]


def designs(name):
    lin = pendlab.linearize(name)
    K_place = control.place(lin.A, lin.B, POLES)
    K_lqr, _, _ = control.lqr(lin.A, lin.B, np.eye(4), 1.0)
    return lin, {"place": K_place, "lqr": K_lqr}


def stable_gains(A, B, K, ks, dt=0.0):
    """Which loop gains k keep A − k B K stable, by eigenvalues."""
    out = []
    for k in ks:
        eig = np.linalg.eigvals(A - k * B @ K)
        out.append(np.abs(eig).max() < 1 if dt else eig.real.max() < 0)
    return np.array(out)


def test_loop_transfer_equals_the_resolvent():
    lin, gains = designs("B")
    K = gains["lqr"]
    L = loop_transfer(lin.A, lin.B, K)
    for w in (0.1, 1.0, 7.0):
        direct = (K @ np.linalg.solve(1j * w * np.eye(4) - lin.A, lin.B))[0, 0]
        assert np.isclose(L(1j * w), direct)
    assert L.input_labels == ["u_in"]
    assert L.output_labels == ["u_out"]


@pytest.mark.parametrize("name", ["A", "B", "C"])
@pytest.mark.parametrize("design", ["place", "lqr"])
def test_gain_margins_bound_the_stable_gains(name, design):
    lin, gains = designs(name)
    K = gains[design]
    m = loop_margins(lin.A, lin.B, K)
    assert isinstance(m, LoopMargins)
    # Just inside the interval the loop is stable, just outside it is not.
    assert stable_gains(lin.A, lin.B, K, [m.gain_lower * 1.01, 1.0]).all()
    assert not stable_gains(lin.A, lin.B, K, [m.gain_lower * 0.99]).any()
    if np.isfinite(m.gain_upper):
        assert stable_gains(lin.A, lin.B, K, [m.gain_upper * 0.99]).all()
        assert not stable_gains(lin.A, lin.B, K, [m.gain_upper * 1.01]).any()
    else:
        assert stable_gains(lin.A, lin.B, K, np.logspace(0, 4, 50)).all()


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_lqr_guarantees_hold(name):
    """Kalman's identity |1 + L(jω)| >= 1 for R scalar, and with it GM (1/2, inf), PM >= 60°."""
    lin, gains = designs(name)
    m = loop_margins(lin.A, lin.B, gains["lqr"])
    assert m.return_difference >= 1 - 1e-6
    assert m.gain_lower <= 0.5
    assert m.gain_upper == np.inf
    assert m.phase_margin >= 60 - 1e-6


def test_phase_margin_is_the_destabilising_phase_lag():
    """A phase lag e^{-jθ} just above the phase margin gives a closed-loop pole on the axis."""
    lin, gains = designs("B")
    K = gains["place"]
    m = loop_margins(lin.A, lin.B, K)
    L_c = (K @ np.linalg.solve(1j * m.crossover * np.eye(4) - lin.A, lin.B))[0, 0]
    assert np.isclose(abs(L_c), 1.0)
    assert np.isclose(abs(1 + L_c * np.exp(-1j * np.radians(m.phase_margin))), 0.0, atol=1e-8)
    # python-control agrees on the phase margin and the return difference.
    _, pm, sm, _, _, _ = control.stability_margins(loop_transfer(lin.A, lin.B, K))
    assert np.isclose(pm, m.phase_margin, rtol=1e-6)
    assert np.isclose(sm, m.return_difference, rtol=1e-6)


def test_return_difference_against_a_dense_grid():
    lin, gains = designs("B")
    K = gains["place"]
    m = loop_margins(lin.A, lin.B, K)
    w = np.linspace(0.01, 20, 200_001)
    L = np.array([(K @ np.linalg.solve(1j * x * np.eye(4) - lin.A, lin.B))[0, 0] for x in w[::20]])
    assert m.return_difference <= np.abs(1 + L).min() + 1e-9
    assert np.isclose(m.return_difference, np.abs(1 + L).min(), rtol=1e-3)
    assert np.isclose(m.sensitivity_peak, 1 / m.return_difference)


def test_discrete_margins_against_eigenvalues():
    lin, _ = designs("A")
    Ts = 0.2
    d = control.c2d(lin, Ts, "zoh")
    K, _, _ = control.dlqr(d.A, d.B, np.eye(4), 1.0)
    m = loop_margins(d.A, d.B, K, dt=Ts)
    assert stable_gains(d.A, d.B, K, [m.gain_lower * 1.01, 1.0, m.gain_upper * 0.99], dt=Ts).all()
    assert not stable_gains(d.A, d.B, K, [m.gain_lower * 0.99, m.gain_upper * 1.01], dt=Ts).any()
    theta = np.linspace(1e-4, np.pi, 20_001)
    L = np.array(
        [(K @ np.linalg.solve(z * np.eye(4) - d.A, d.B))[0, 0] for z in np.exp(1j * theta)]
    )
    assert np.isclose(m.return_difference, np.abs(1 + L).min(), rtol=1e-4)


def test_margins_refuse_an_unstable_loop():
    lin, gains = designs("A")
    with pytest.raises(ValueError, match="not stable"):
        loop_margins(lin.A, lin.B, -gains["place"])
    with pytest.raises(ValueError, match="shape"):
        loop_margins(lin.A, lin.B[:3], gains["place"])
    with pytest.raises(TypeError):
        loop_margins(lin.A, lin.B, gains["place"], dt="fast")


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_position_zero_is_a_zero_of_the_transfer_function(name):
    lin = pendlab.linearize(name)
    z = position_zero(name)
    G = control.ss(lin.A, lin.B, [[1.0, 0.0, 0.0, 0.0]], 0.0)
    # The transfer function vanishes at s = z: the Rosenbrock matrix loses rank there.
    rosenbrock = np.block([[z * np.eye(4) - lin.A, -lin.B], [G.C, G.D]])
    assert abs(np.linalg.det(rosenbrock)) < 1e-9 * np.linalg.norm(rosenbrock) ** 5
    assert np.isclose(z, np.sqrt(3 * 9.8 / 4))


@pytest.mark.slow
def test_sensitivity_bound_holds_for_a_controller_on_position():
    """The bound against the formula, and a stabilising controller from r alone respects it."""
    assert np.isclose(sensitivity_peak_bound(3.0, 2.0), 5.0)
    lin = pendlab.linearize("C")
    p = np.linalg.eigvals(lin.A).real.max()
    bound = sensitivity_peak_bound(p, position_zero("C"))
    # An observer-based controller measuring r only: a stabilising output feedback from r.
    C_r = np.array([[1.0, 0.0, 0.0, 0.0]])
    K = control.place(lin.A, lin.B, POLES)
    L_obs = control.place(lin.A.T, C_r.T, [-5.0, -6.0, -7.0, -8.0]).T
    controller = control.ss(lin.A - lin.B @ K - L_obs @ C_r, L_obs, K, 0.0)  # u = −C(s) r
    plant = control.ss(lin.A, lin.B, C_r, 0.0)
    loop = plant * controller
    w = np.logspace(-3, 3, 20_000)
    S = 1 / (1 + np.array([complex(np.squeeze(loop(1j * x))) for x in w]))
    assert np.abs(S).max() >= bound * (1 - 1e-3)
    with pytest.raises(ValueError, match="coincide"):
        sensitivity_peak_bound(2.0, 2.0)
    with pytest.raises(ValueError, match="positive"):
        sensitivity_peak_bound(-1.0, 2.0)
    with pytest.raises(TypeError):
        sensitivity_peak_bound("3", 2.0)


def test_brysons_rule():
    Q, R = brysons_rule([0.5, np.inf, 0.1, 1.0], 10.0)
    assert np.allclose(np.diag(Q), [4.0, 0.0, 100.0, 1.0])
    assert isinstance(R, float)  # a number, as the tasks pass R
    assert np.isclose(R, 0.01)
    assert np.isclose(np.array([0.1, 0, 0.1, 0]) @ Q @ np.array([0.1, 0, 0.1, 0]), 0.04 + 1.0)
    with pytest.raises(ValueError, match="max_state"):
        brysons_rule([0.5, 0.0, 0.1, 1.0], 10.0)
    with pytest.raises(ValueError, match="max_input"):
        brysons_rule([0.5, 1, 0.1, 1.0], -1.0)


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_reference_gain_gives_unit_static_gain(name):
    lin, gains = designs(name)
    K = gains["lqr"]
    N = reference_gain(lin.A, lin.B, K)
    closed = control.ss(lin.A - lin.B @ K, lin.B * N, [[1.0, 0.0, 0.0, 0.0]], 0.0)
    assert np.isclose(control.dcgain(closed), 1.0)
    # Every cart position is an equilibrium of the pendulum (A's first column is zero), so the
    # steady state is x = (r_ref, 0, 0, 0) with u = 0, and N̄ = k_r: u = −K (x − r_ref e₁).
    assert np.isclose(N, K[0, 0])
    with pytest.raises(ValueError, match="not stable"):
        reference_gain(lin.A, lin.B, np.zeros((1, 4)))


def test_delayed_closed_loop_against_a_recursion():
    lin, _ = designs("A")
    Ts = 0.2
    d = control.c2d(lin, Ts, "zoh")
    K, _, _ = control.dlqr(d.A, d.B, np.eye(4), 1.0)
    M = delayed_closed_loop(d.A, d.B, K, delay=2)
    assert M.shape == (6, 6)
    x = np.array([0.0, 0.0, 0.1, 0.0])
    history = [x]
    z = np.concatenate([x, [0.0, 0.0]])
    for k in range(20):
        u = -K @ history[k - 2] if k >= 2 else np.zeros(1)
        x = d.A @ x + d.B @ u
        history.append(x)
        z = M @ z
        assert np.allclose(z[:4], x)
    assert np.allclose(delayed_closed_loop(d.A, d.B, K, delay=0), d.A - d.B @ K)
    assert np.isclose(
        np.abs(np.linalg.eigvals(delayed_closed_loop(d.A, d.B, K))).max(), 1.41, atol=0.005
    )
    with pytest.raises(ValueError, match="delay"):
        delayed_closed_loop(d.A, d.B, K, delay=-1)
