"""Plots of simulations: Scope-like responses, the cart–pendulum drawn and animated, and maps of
the region of attraction.

Everything here reads :class:`pendlab.Simulation` records; nothing in the model or the
simulation imports this module. Figures are made with pyplot so that they show in notebooks;
:func:`animate` closes its figure so that a notebook shows only the animation.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Rectangle
from numpy.typing import ArrayLike

from .params import Params, as_params
from .simulation import Simulation

__all__ = [
    "CartPoleDrawing",
    "animate",
    "draw_cartpole",
    "plot_region_of_attraction",
    "plot_response",
]

_ESTIMATE_STYLE = {"linestyle": "--", "linewidth": 1.2}


def _check_simulation(sim) -> Simulation:
    if not isinstance(sim, Simulation):
        raise TypeError(f"expected a pendlab.Simulation (from simulate), got {type(sim).__name__}")
    if sim.t.size == 0:
        raise ValueError("the simulation holds no points to plot")
    return sim


def plot_response(sim: Simulation, *, figsize: tuple[float, float] = (7.0, 6.0)):
    """The Scope: cart position r, rod angle φ and applied force u against time, stacked.

    The observer's estimates r̂, φ̂ are drawn dashed when the run had an observer; noisy
    measurements are drawn faintly behind the states; the saturation limits ±u_max are dotted.
    With a sample time the force is drawn as the staircase the zero-order hold makes.

    Parameters
    ----------
    sim : Simulation
        A result of :func:`pendlab.simulate`.
    figsize : tuple of float, default (7, 6)
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure
        With three axes sharing the time axis: ``fig.axes[0]`` r [m], ``[1]`` φ [rad],
        ``[2]`` u [N].
    """
    sim = _check_simulation(sim)
    fig, (ax_r, ax_phi, ax_u) = plt.subplots(3, 1, sharex=True, figsize=figsize)
    noisy = not np.allclose(sim.y, sim.x[[0, 2]], rtol=0.0, atol=0.0)
    for ax, row, y_row, name, unit in ((ax_r, 0, 0, "r", "m"), (ax_phi, 2, 1, "φ", "rad")):
        if noisy:
            ax.plot(sim.t, sim.y[y_row], color="0.75", linewidth=0.8, label=f"measured {name}")
        ax.plot(sim.t, sim.x[row], color="C0", label=name)
        if sim.xhat is not None:
            ax.plot(sim.t, sim.xhat[row], color="C1", label=f"estimate {name}̂", **_ESTIMATE_STYLE)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
        if noisy or sim.xhat is not None:
            ax.legend(loc="upper right", fontsize="small")
    drawstyle = "steps-post" if sim.sample_time is not None else "default"
    ax_u.plot(sim.t, sim.u, color="C2", drawstyle=drawstyle, label="u")
    if sim.u_max is not None:
        for sign in (1, -1):
            ax_u.axhline(sign * sim.u_max, color="0.4", linestyle=":", linewidth=1.0)
    ax_u.set_ylabel("u [N]")
    ax_u.set_xlabel("t [s]")
    ax_u.grid(True, alpha=0.3)
    if sim.status != "ok":
        ax_r.set_title(sim.message, fontsize="small", color="C3")
    fig.align_ylabels()
    fig.tight_layout()
    return fig


class CartPoleDrawing:
    """The artists of one cart–pendulum drawing, which :meth:`update` moves to a new state.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    p : Params or str, optional
        Parameters; the rod is drawn 2l long. Default: preset A (l = 1 m).
    u_scale : float, optional
        Force [N] drawn as an arrow of length l; default 10 N.

    Attributes
    ----------
    cart, wheels, rod, pivot, arrow
        The matplotlib artists.
    arrow_span : tuple or None
        The force arrow's tail and head ((x, y), (x, y)) in data coordinates, None without one.
    """

    def __init__(self, ax, p: Params | str | None = None, *, u_scale: float | None = None):
        self.ax = ax
        self.p = as_params("A" if p is None else p)
        l = self.p.l
        self.width, self.height, self.wheel = 0.6 * l, 0.3 * l, 0.08 * l
        self.u_scale = 10.0 if u_scale is None else float(u_scale)
        self.cart = Rectangle(
            (0, 0), self.width, self.height, facecolor="C0", edgecolor="k", zorder=3
        )
        self.wheels = [
            Circle((0, self.wheel), self.wheel, facecolor="0.3", edgecolor="k", zorder=4)
            for _ in range(2)
        ]
        (self.rod,) = ax.plot(
            [], [], color="C3", linewidth=max(3.0, 6.0 * l), solid_capstyle="round", zorder=5
        )
        self.pivot = Circle((0, 0), 0.03 * l, facecolor="k", zorder=6)
        self.arrow_span = None
        self.arrow = FancyArrowPatch(
            (0, 0), (0, 0), arrowstyle="-|>", mutation_scale=15, color="C2", linewidth=2.0, zorder=2
        )
        ax.add_patch(self.cart)
        for wheel in self.wheels:
            ax.add_patch(wheel)
        ax.add_patch(self.pivot)
        ax.add_patch(self.arrow)
        ax.axhline(0.0, color="k", linewidth=1.0, zorder=1)
        ax.set_aspect("equal")
        ax.set_xlabel("r [m]")
        ax.set_yticks([])

    def update(self, x: ArrayLike, u: float | None = None):
        """Move the drawing to the state x = (r, v, φ, ω), with a force arrow for u [N].

        The rod leans by φ clockwise from the upward vertical: φ > 0 tilts it towards +r.
        """
        r, _, phi, _ = np.asarray(x, dtype=float).reshape(4)
        l = self.p.l
        base = 2.0 * self.wheel
        self.cart.set_xy((r - self.width / 2, base))
        for wheel, dx in zip(self.wheels, (-0.3, 0.3), strict=True):
            wheel.center = (r + dx * self.width, self.wheel)
        pivot = (r, base + self.height)
        tip = (r + 2.0 * l * math.sin(phi), pivot[1] + 2.0 * l * math.cos(phi))
        self.rod.set_data([pivot[0], tip[0]], [pivot[1], tip[1]])
        self.pivot.center = pivot
        if u is None or u == 0.0 or not math.isfinite(u):
            self.arrow_span = None
            self.arrow.set_visible(False)
        else:
            # The arrow pushes on the cart's side, pointing the way the force acts.
            side = r - math.copysign(self.width / 2, u)
            length = l * u / self.u_scale
            y = base + self.height / 2
            self.arrow_span = ((side - length, y), (side, y))
            self.arrow.set_positions(*self.arrow_span)
            self.arrow.set_visible(True)
        return self

    def artists(self) -> list:
        """The artists that :meth:`update` changes (for blitting)."""
        return [self.cart, *self.wheels, self.rod, self.pivot, self.arrow]


def draw_cartpole(
    ax,
    x: ArrayLike,
    p: Params | str | None = None,
    *,
    u: float | None = None,
    u_scale: float | None = None,
) -> CartPoleDrawing:
    """Draw the cart (with wheels) and the rod at angle φ, clockwise from up, on `ax`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    x : array_like, shape (4,)
        State (r, v, φ, ω); v and ω are not drawn.
    p : Params or str, optional
        Parameters (the rod is 2l long); default preset A.
    u : float, optional
        A force [N] to draw as an arrow on the cart.
    u_scale : float, optional
        Force drawn as an arrow of length l [N]; default 10 N.

    Returns
    -------
    CartPoleDrawing
        Its :meth:`~CartPoleDrawing.update` moves the drawing.
    """
    drawing = CartPoleDrawing(ax, p, u_scale=u_scale).update(x, u)
    r = float(np.asarray(x, dtype=float).reshape(4)[0])
    reach = 2.0 * drawing.p.l + drawing.width
    ax.set_xlim(r - reach, r + reach)
    ax.set_ylim(-2.2 * drawing.p.l + 0.1, 2.0 * drawing.wheel + drawing.height + 2.2 * drawing.p.l)
    return drawing


def animate(
    sim: Simulation,
    *,
    fps: float = 20.0,
    max_frames: int = 120,
    speed: float = 1.0,
    dpi: float = 72.0,
    figsize: tuple[float, float] = (6.0, 3.0),
    u_scale: float | None = None,
) -> FuncAnimation:
    """Animate a simulation: the cart–pendulum moving as it did, with the force arrow.

    The run is resampled at evenly spaced frames (at most `max_frames`), played at `speed` times
    real time. Small frames at a modest dpi keep ``anim.to_jshtml()`` — the JavaScript player
    that works in a static HTML page — under about 2 MB for the defaults.

    Parameters
    ----------
    sim : Simulation
    fps : float, default 20
        Frames per second of playback, before `max_frames` caps the count.
    max_frames : int, default 120
    speed : float, default 1.0
        Playback speed relative to real time.
    dpi : float, default 72
    figsize : tuple of float, default (6, 3)
    u_scale : float, optional
        Force drawn as an arrow of length l [N]; default the largest ``|u|`` of the run.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Show it with ``IPython.display.HTML(anim.to_jshtml())``. Its figure is closed in pyplot
        so that notebooks do not also show a still image.
    """
    sim = _check_simulation(sim)
    if not (fps > 0 and speed > 0 and dpi > 0):
        raise ValueError(f"fps, speed and dpi must be > 0, got {fps}, {speed}, {dpi}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    duration = float(sim.t[-1] - sim.t[0])
    n = int(min(max_frames, max(2, math.ceil(duration * fps / speed) + 1)))
    times = np.linspace(sim.t[0], sim.t[-1], n)
    states = np.vstack([np.interp(times, sim.t, row) for row in sim.x])
    if sim.sample_time is not None:
        index = np.clip(np.searchsorted(sim.t, times, side="right") - 1, 0, sim.t.size - 1)
        forces = sim.u[index]
    else:
        forces = np.interp(times, sim.t, sim.u)
    if u_scale is None:
        peak = float(np.max(np.abs(sim.u))) if sim.u.size else 0.0
        u_scale = peak if peak > 0 else 1.0

    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    drawing = CartPoleDrawing(ax, sim.params, u_scale=u_scale)
    l = sim.params.l
    reach = 2.0 * l + drawing.width
    r_lo, r_hi = float(np.min(states[0])), float(np.max(states[0]))
    follow = r_hi - r_lo > 4.0 * reach  # a long run: the view follows the cart
    if not follow:
        ax.set_xlim(r_lo - reach, r_hi + reach)
    ax.set_ylim(-2.2 * l + 0.1, 2.0 * drawing.wheel + drawing.height + 2.2 * l)
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize="small")
    fig.tight_layout()

    def frame(i):
        drawing.update(states[:, i], forces[i])
        if follow:
            ax.set_xlim(states[0, i] - 2 * reach, states[0, i] + 2 * reach)
        label.set_text(f"t = {times[i]:.2f} s")
        return [*drawing.artists(), label]

    frame(0)
    interval = 1000.0 * duration / (speed * (n - 1)) if duration > 0 else 1000.0 / fps
    anim = FuncAnimation(fig, frame, frames=n, interval=interval, blit=False, repeat=True)
    plt.close(fig)
    return anim


def plot_region_of_attraction(
    roa: ArrayLike,
    phi0: ArrayLike,
    omega0: ArrayLike,
    *,
    ax=None,
    title: str | None = None,
):
    """Map which starts (φ(0), ω(0)) the feedback catches: a region of attraction.

    Parameters
    ----------
    roa : array_like of bool, shape (len(phi0), len(omega0))
        ``roa[i, j]`` for the start (0, 0, phi0[i], omega0[j]), as
        :func:`pendlab.region_of_attraction` returns it.
    phi0, omega0 : array_like
        The grid's initial angles [rad] and angular velocities [rad/s], increasing.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        φ(0) along the horizontal axis, ω(0) along the vertical.
    """
    roa = np.asarray(roa, dtype=bool)
    phi0 = np.asarray(phi0, dtype=float).reshape(-1)
    omega0 = np.asarray(omega0, dtype=float).reshape(-1)
    if roa.shape != (phi0.size, omega0.size):
        raise ValueError(
            f"roa must have shape (len(phi0), len(omega0)) = {(phi0.size, omega0.size)}, "
            f"got {roa.shape}"
        )
    if ax is None:
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
    else:
        fig = ax.figure
    colours = ListedColormap(["#f4cccc", "#6aa84f"])
    ax.pcolormesh(
        phi0, omega0, roa.T.astype(float), cmap=colours, vmin=0.0, vmax=1.0, shading="nearest"
    )
    ax.set_xlabel("φ(0) [rad]")
    ax.set_ylabel("ω(0) [rad/s]")
    ax.legend(
        handles=[
            Patch(color=colours(1.0), label="caught"),
            Patch(color=colours(0.0), label="lost"),
        ],
        loc="upper right",
        fontsize="small",
    )
    if title:
        ax.set_title(title)
    return fig
