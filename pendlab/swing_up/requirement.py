"""Exercise 8's requirement: run a controller as a computer does and decide whether it swings up.

:func:`check_swing_up` runs a controller at 100 Hz with a zero-order hold and the force clipped
at u_max (:func:`run_digital`) and decides: within :data:`TIME_LIMIT` the rod within
:data:`ANGLE_TOLERANCE` of upright and the cart within :data:`CART_TOLERANCE` of the origin,
both for :data:`HOLD_TIME` without a break (:func:`held_since`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import OUTPUT_MATRIX, equilibrium
from ..params import Params, as_params
from ..simulation import Simulation
from ..simulation.held import forces_asked, held_run
from ..simulation.reference import FOLLOW_SWINGS
from ..simulation.validation import positive
from .states import SAMPLE_TIME, U_MAX, _limit, _one_state, wrap_angle

__all__ = [
    "ANGLE_TOLERANCE",
    "CART_TOLERANCE",
    "HOLD_TIME",
    "TIME_LIMIT",
    "SwingUpResult",
    "check_swing_up",
    "forces_until_held",
    "held_since",
    "held_watch",
    "run_digital",
]


#: The time within which the rod must be up and held [s].
TIME_LIMIT = 20.0
#: How long the rod must stay up, and the cart home, without a break [s].
HOLD_TIME = 2.0
#: ``|φ|`` (wrapped to (−π, π]) below which the rod counts as up [rad].
ANGLE_TOLERANCE = 0.05
#: ``|r|`` below which the cart counts as home [m].
CART_TOLERANCE = 0.5


def run_digital(
    p: Params | str,
    controller: Callable[[NDArray[np.float64]], float],
    u_max: float = U_MAX,
    *,
    x0: ArrayLike | None = None,
    t_final: float = TIME_LIMIT,
    sample_time: float = SAMPLE_TIME,
) -> Simulation:
    """Run ``controller(x) -> u`` as a digital controller on the nonlinear plant (1)/(11).

    At t = k Ts the controller reads the state and its force is held until the next sample
    (zero-order hold), clipped to ``|u|`` ≤ u_max; the plant moves on by classical Runge–Kutta
    in steps of at most 10 ms (:func:`pendlab.simulation.held.held_run`). The record holds the
    samples: ``sim.u[k]`` is the force held from ``sim.t[k]`` on.

    Parameters
    ----------
    p : Params or str
    controller : callable
        ``controller(x) -> u`` with x = (r, v, φ, ω) as an array of shape (4,).
    u_max : float, default :data:`~pendlab.swing_up.states.U_MAX`
        [N].
    x0 : array_like, shape (4,), optional
        Default: hanging at rest, (0, 0, π, 0).
    t_final : float, default :data:`TIME_LIMIT`
        [s]; the run lasts ⌈t_final / sample_time⌉ sample periods.
    sample_time : float, default :data:`~pendlab.swing_up.states.SAMPLE_TIME`
        [s].

    Returns
    -------
    Simulation
        ``status`` "diverged" if the cart ran beyond 100 m or the state stopped being finite.

    Raises
    ------
    ValueError
        For a controller that returns anything but a finite number, and for arguments out of
        range.
    """
    if not callable(controller):
        raise TypeError(
            f"controller must be callable as controller(x) -> u, got {type(controller).__name__}"
        )
    p = as_params(p)
    u_max = _limit(u_max)
    t_final = positive("t_final", t_final, unit=" (in s)")
    sample_time = positive("sample_time", sample_time, unit=" (Ts in s)")
    x0 = equilibrium("hanging") if x0 is None else _one_state(x0)
    n = math.ceil(t_final / sample_time - 1e-9)
    run = held_run(
        p, lambda x: controller(np.array(x)), x0, sample_time, n, u_max=u_max, stops=FOLLOW_SWINGS
    )
    k = run.u.size
    x = run.x
    if run.stopped is not None:  # the last sample before the run left the bounded region
        message = (
            f"diverged: the state left the bounded region before t = {(k + 1) * sample_time:.4g} s"
        )
    else:
        message = f"digital controller at {1 / sample_time:.4g} Hz for {k} samples"
    return Simulation(
        t=sample_time * np.arange(k + 1),
        x=x,
        u=np.r_[run.u, run.u[-1:] if k else 0.0],
        y=OUTPUT_MATRIX @ x,
        xhat=None,
        status="ok" if run.stopped is None else "diverged",
        message=message,
        params=p,
        u_max=u_max,
        sample_time=sample_time,
    )


def held_since(
    t: ArrayLike,
    x: ArrayLike,
    *,
    angle: float = ANGLE_TOLERANCE,
    cart: float = CART_TOLERANCE,
    hold: float = HOLD_TIME,
) -> float | None:
    """When the rod first came up to stay: the start of the first stretch of `hold` seconds
    with ``|φ|`` < angle (φ wrapped) and ``|r|`` < cart at every recorded time, or None.

    Parameters
    ----------
    t : array_like, shape (T,)
        Increasing times [s].
    x : array_like, shape (4, T)
        The states at those times.
    angle, cart, hold : float
        The tolerances [rad, m] and the length of the stretch [s].

    Returns
    -------
    float or None
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape != (4, t.size):
        raise ValueError(f"x must have shape (4, {t.size}) for {t.size} times, got {x.shape}")
    for name, value in (("angle", angle), ("cart", cart), ("hold", hold)):
        positive(name, value)
    good = (np.abs(wrap_angle(x[2])) < angle) & (np.abs(x[0]) < cart)
    # Stretches of consecutive good points: each starts after a bad point (or at the start).
    edges = np.diff(np.concatenate([[False], good, [False]]).astype(int))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    for first, last in zip(starts, ends, strict=True):
        if t[last] - t[first] >= hold - 1e-9:
            return float(t[first])
    return None


def held_watch(
    sample_time: float = SAMPLE_TIME,
    *,
    angle: float = ANGLE_TOLERANCE,
    cart: float = CART_TOLERANCE,
    hold: float = HOLD_TIME,
) -> Callable[[int, tuple[float, float, float, float]], bool]:
    """A watch over the samples x_k at t_k = k · `sample_time` of a run, in order: called with
    (k, x_k), it returns True at the first sample that completes a held stretch, the one
    :func:`held_since` would find on the samples so far (the run may stop there: the
    requirement is met)."""
    for name, value in (("sample_time", sample_time), ("angle", angle), ("cart", cart)):
        positive(name, value)
    positive("hold", hold)
    first: int | None = None  # the first sample of the stretch under way

    def completes(k: int, x) -> bool:
        nonlocal first
        if not (abs(wrap_angle(x[2])) < angle and abs(x[0]) < cart):
            first = None
            return False
        if first is None:
            first = k
        return sample_time * k - sample_time * first >= hold - 1e-9

    return completes


def forces_until_held(controller, p, x0, sample_time, n, u_max, fall):
    """:func:`~pendlab.simulation.held.forces_asked` of a run that ends where its first held
    stretch completes (:func:`held_watch`), or after `n` samples: what exercise 8's grader asks
    the child for, and replays (the rest of a run that met the requirement decides nothing)."""
    return forces_asked(
        controller, p, x0, sample_time, n, u_max, fall, until=held_watch(float(sample_time))
    )


@dataclass(frozen=True, eq=False)
class SwingUpResult:
    """The verdict of :func:`check_swing_up` on one run.

    Attributes
    ----------
    sim : Simulation
        The run.
    t_up : float or None
        The start of the first held stretch (:func:`held_since`) [s], None if there is none.
    peak_r : float
        The largest ``|r|`` of the run [m].
    peak_u : float
        The largest ``|u|`` applied [N].
    """

    sim: Simulation
    t_up: float | None
    peak_r: float
    peak_u: float

    @property
    def held(self) -> bool:
        """Whether the run meets the requirement: up and held within the time limit."""
        return self.t_up is not None


def check_swing_up(
    p: Params | str,
    controller: Callable[[NDArray[np.float64]], float],
    u_max: float = U_MAX,
    *,
    x0: ArrayLike | None = None,
    t_final: float = TIME_LIMIT,
    sample_time: float = SAMPLE_TIME,
) -> SwingUpResult:
    """Exercise 8's requirement for one parameter set: does `controller` bring the rod up and
    hold it?

    The controller runs as in :func:`run_digital` from hanging at rest for `t_final`; it passes
    when, within that time, the rod stays within :data:`ANGLE_TOLERANCE` of upright and the cart
    within :data:`CART_TOLERANCE` of the origin for :data:`HOLD_TIME` at every recorded time.

    Parameters
    ----------
    p, controller, u_max, x0, t_final, sample_time
        As in :func:`run_digital`.

    Returns
    -------
    SwingUpResult
    """
    sim = run_digital(p, controller, u_max, x0=x0, t_final=t_final, sample_time=sample_time)
    return SwingUpResult(
        sim,
        held_since(sim.t, sim.x),
        float(np.abs(sim.x[0]).max()),
        float(np.abs(sim.u).max()),
    )
