"""The plots: Scope panels with units, the cart–pendulum drawing, the animation and ROA maps."""

import math

import matplotlib

matplotlib.use("Agg")

import control
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.animation import FuncAnimation

import pendlab
from pendlab import region_of_attraction, simulate
from pendlab.observer import luenberger_gain
from pendlab.plotting import (
    animate,
    draw_cartpole,
    plot_region_of_attraction,
    plot_response,
)

SYS = pendlab.linearize("A")
K = control.place(SYS.A, SYS.B, [-1, -2, -3, -4])
X0 = [0.0, 0.0, 0.3, 0.0]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_plot_response_has_three_labelled_panels():
    sim = simulate("A", X0, 5.0, K=K, u_max=3.0)
    fig = plot_response(sim)
    assert isinstance(fig, matplotlib.figure.Figure)
    ax_r, ax_phi, ax_u = fig.axes
    assert ax_r.get_ylabel() == "r [m]"
    assert ax_phi.get_ylabel() == "φ [rad]"
    assert ax_u.get_ylabel() == "u [N]"
    assert ax_u.get_xlabel() == "t [s]"
    np.testing.assert_array_equal(ax_phi.lines[0].get_ydata(), sim.x[2])
    np.testing.assert_array_equal(ax_u.lines[0].get_ydata(), sim.u)
    # ±u_max drawn as two horizontal lines
    levels = sorted(line.get_ydata()[0] for line in ax_u.lines[1:])
    assert levels == [-3.0, 3.0]


def test_plot_response_draws_the_estimate_dashed_and_the_noisy_measurement():
    L = luenberger_gain(SYS.A, SYS.C, [-4, -5, -6, -7])
    sim = simulate("A", X0, 3.0, K=K, observer=L, sensor_noise=0.01, seed=1)
    fig = plot_response(sim)
    ax_phi = fig.axes[1]
    styles = [line.get_linestyle() for line in ax_phi.lines]
    assert "--" in styles
    dashed = ax_phi.lines[styles.index("--")]
    np.testing.assert_array_equal(dashed.get_ydata(), sim.xhat[2])
    assert any(np.array_equal(line.get_ydata(), sim.y[1]) for line in ax_phi.lines)


def test_plot_response_of_a_sampled_run_draws_the_hold_as_steps():
    sim = simulate("A", X0, 2.0, K=K, sample_time=0.1)
    fig = plot_response(sim)
    assert fig.axes[2].lines[0].get_drawstyle() == "steps-post"


def test_plot_response_names_a_divergence():
    sim = simulate("A", [0, 0, 0.3, 0], 5.0, omega_max=1.0)
    fig = plot_response(sim)
    assert "diverged" in fig.axes[0].get_title()


def test_plot_response_rejects_other_things():
    with pytest.raises(TypeError, match="Simulation"):
        plot_response(np.zeros((4, 10)))


@pytest.mark.parametrize("phi", [0.0, 0.5, -1.2, math.pi])
def test_draw_cartpole_puts_the_rod_at_phi_clockwise_from_up(phi):
    p = pendlab.PRESETS["C"]
    fig, ax = plt.subplots()
    drawing = draw_cartpole(ax, [0.7, 0.0, phi, 0.0], p, u=5.0)
    (x_pivot, x_tip), (y_pivot, y_tip) = drawing.rod.get_data()
    assert x_pivot == pytest.approx(0.7)
    assert x_tip - x_pivot == pytest.approx(2 * p.l * math.sin(phi))  # φ > 0 leans towards +r
    assert y_tip - y_pivot == pytest.approx(2 * p.l * math.cos(phi))
    cart_x, _ = drawing.cart.get_xy()
    assert cart_x + drawing.cart.get_width() / 2 == pytest.approx(0.7)
    assert len(drawing.wheels) == 2
    assert drawing.arrow.get_visible()
    assert ax.get_xlabel() == "r [m]"
    fig.canvas.draw()


def test_draw_cartpole_force_arrow_points_the_way_of_the_force():
    _, ax = plt.subplots()
    for u, sign in ((4.0, 1), (-4.0, -1)):
        drawing = draw_cartpole(ax, [0.0, 0.0, 0.0, 0.0], u=u)
        (x0, _), (x1, _) = drawing.arrow_span
        assert np.sign(x1 - x0) == sign
    assert not draw_cartpole(ax, [0.0, 0.0, 0.0, 0.0]).arrow.get_visible()


@pytest.mark.slow
def test_animate_returns_a_funcanimation_small_enough_for_a_static_page():
    sim = simulate("A", X0, 10.0, K=K, u_max=5.0)
    anim = animate(sim)
    assert isinstance(anim, FuncAnimation)
    html = anim.to_jshtml()
    assert "<img id=" in html or "frames[0]" in html
    assert len(html.encode()) < 2_000_000, f"{len(html.encode()) / 1e6:.2f} MB"
    assert html.count("data:image/png;base64") == 120


def test_animate_follows_a_cart_that_runs_far_and_respects_max_frames():
    sys = pendlab.linearize("C")
    sim = simulate("C", [0.0, 0.0, 1.0, 0.0], 10.0, K=control.place(sys.A, sys.B, [-1, -2, -3, -4]))
    assert sim.status == "diverged"
    anim = animate(sim, max_frames=10, dpi=40)
    html = anim.to_jshtml()
    assert html.count("data:image/png;base64") == 10


def test_animate_checks_its_options():
    sim = simulate("A", X0, 1.0, K=K)
    with pytest.raises(ValueError, match="max_frames"):
        animate(sim, max_frames=1)
    with pytest.raises(ValueError, match="must be > 0"):
        animate(sim, fps=0)


def test_plot_region_of_attraction_draws_the_grid_with_units():
    phi0 = np.linspace(-1.0, 1.0, 5)
    omega0 = np.linspace(-2.0, 2.0, 3)
    roa = region_of_attraction("A", K, phi0, omega0, u_max=5.0, t_final=5.0)
    fig = plot_region_of_attraction(roa, phi0, omega0, title="preset A")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "φ(0) [rad]"
    assert ax.get_ylabel() == "ω(0) [rad/s]"
    assert ax.get_title() == "preset A"
    mesh = ax.collections[0]
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(3, 5), roa.T.astype(float))
    with pytest.raises(ValueError, match="roa must have shape"):
        plot_region_of_attraction(roa.T, phi0, omega0)
