"""A digital controller on the nonlinear plant with a fixed step: sample, compute, hold.

At t_k = k T the state x_k is sampled and the controller's force computed from it; the force is
held over [t_k, t_(k+1)) (a zero-order hold, optionally clipped to ``|u|`` ≤ u_max and applied
whole samples late) while classical Runge–Kutta moves the plant (11), through
:func:`pendlab.kernel.rates` in plain floats, in steps of at most :data:`MAX_STEP`. A fixed step
costs four evaluations of (11) per step and no solver restart per sample: the grader's loops of
exercises 7 and 8 and ``pendlab.swing_up.run_digital`` run here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model import coefficients
from ..params import Params
from ..withholding import require_available
from .fixed_step import rk4
from .laws import ControllerError, ZeroOrderHold, one_force
from .loop import Loop
from .stops import Stops

__all__ = ["MAX_STEP", "HeldRun", "forces_asked", "held_run"]

#: The longest Runge–Kutta step [s]; a sample period is cut into equal steps no longer than it.
#: With the force held, classical Runge–Kutta is accurate to 1e-6 … 1e-5 per sample period at
#: it, a hundredth of what exercise 7's checks tolerate (tests/test_checks.py and
#: tests/test_held.py compare it with DOP853 at rtol = 1e-12).
MAX_STEP = 0.01


@dataclass(frozen=True, eq=False)
class HeldRun:
    """The samples of a :func:`held_run`. Its fields:

    ``x``, shape (4, k + 1)
        The samples x_0 … x_k; k = n unless a :class:`~pendlab.simulation.stops.Stops`
        condition was
        reached during interval k, whose end is then not a sample.
    ``u``, shape (k,)
        The force applied over each completed interval (clipped, delayed).
    ``asked``, shape (k,), or (k + 1,) if the run stopped
        What the controller computed from each sample taken, before the delay and the clipping
        (including the sample that began the interval during which the run stopped).
    ``stopped``
        "fell" or "diverged" if the run stopped early, else None.
    """

    x: NDArray[np.float64]
    u: NDArray[np.float64]
    asked: NDArray[np.float64]
    stopped: str | None


def _at(x) -> str:
    return "x = (" + ", ".join(f"{value:.4g}" for value in x) + ")"


def _held_interval(loop: Loop, x: list, u: float, h: float, steps: int, stops: Stops):
    """`steps` Runge–Kutta steps of h of (11) with the force u held, from x (plain floats).

    Returns ``(state, None)``, or ``(state, condition)`` as soon as a step reaches a `stops`
    condition ("fell" or "diverged").
    """
    held = loop.held(u)
    for _ in range(steps):
        x = rk4(held, 0.0, x, h)
        condition = stops.reached(x)
        if condition is not None:
            return x, condition
    return x, None


def held_run(
    p: Params,
    controller: Callable[[tuple[float, float, float, float]], float],
    x0,
    sample_time: float,
    n: int,
    *,
    u_max: float | None = None,
    delay: int = 0,
    stops: Stops | None = None,
    until: Callable[[int, tuple[float, float, float, float]], bool] | None = None,
) -> HeldRun:
    """Run ``controller(x) -> u`` as a digital controller for `n` sample periods.

    Parameters
    ----------
    p : Params
        Validated parameters.
    controller : callable
        Called with each sample as a tuple of four floats (r, v, φ, ω); returns the force [N] as
        a number (or an array holding one).
    x0 : array_like, shape (4,)
    sample_time : float
        T [s], > 0.
    n : int
        The number of sample periods.
    u_max : float, optional
        Clip the force to ``|u|`` ≤ u_max [N].
    delay : int, default 0
        Apply each force this many samples late (a force from before the first sample is 0).
    stops : Stops, optional
        When the run ends early; default ``Stops()``, a fall or divergence.
    until : callable, optional
        ``until(k, x_k)``, called with each sample (the start, k = 0, included), ends the run
        there when it returns True: a run that has shown what it was run for (the run is
        complete, ``stopped`` None, with k samples taken).

    Returns
    -------
    HeldRun

    Raises
    ------
    ~pendlab.simulation.laws.ControllerError
        If the controller raises; it says at which sample and state.
    ValueError
        If the controller returns anything but one finite number.
    """
    require_available("simulation.held.held_run")
    return _held_run(p, controller, x0, sample_time, n, u_max, delay, stops, until)


def _held_run(p, controller, x0, sample_time, n, u_max=None, delay=0, stops=None, until=None):
    """:func:`held_run` where it runs a student's controller for the grader (the sandbox's
    loop), inside the rules that withhold the simulation from the student's own code."""
    stops = Stops() if stops is None else stops
    loop = Loop(coefficients(p))
    steps = max(1, math.ceil(sample_time / MAX_STEP - 1e-9))
    h = sample_time / steps
    x = np.asarray(x0, dtype=float).reshape(4).tolist()
    samples, forces, asked = [x], [], []
    hold = ZeroOrderHold(delay, math.inf if u_max is None else u_max)
    stopped = None
    for k in range(int(n)):
        if until is not None and until(k, tuple(x)):
            break
        try:
            value = controller(tuple(x))
        except Exception as error:
            raise ControllerError(
                f"{type(error).__name__} at t = {k * sample_time:.4g} s, {_at(x)}: {error}",
                k * sample_time,
            ) from error
        force = one_force(value, f"at t = {k * sample_time:.4g} s, {_at(x)}")
        asked.append(force)
        u = hold.apply(force)
        x, stopped = _held_interval(loop, x, u, h, steps, stops)
        if stopped is not None:
            break
        samples.append(x)
        forces.append(u)
    return HeldRun(np.array(samples).T, np.array(forces), np.array(asked), stopped)


def forces_asked(
    controller: Callable[[NDArray[np.float64]], float],
    p: Params,
    x0,
    sample_time: float,
    n: int,
    u_max: float | None,
    fall: bool,
    until: Callable[[int, tuple[float, float, float, float]], bool] | None = None,
) -> NDArray[np.float64]:
    """``HeldRun.asked`` of ``controller(x) -> u`` (x an array of shape (4,)) run by
    :func:`held_run` with the force clipped at u_max, stopped by ``Stops(fall=fall)`` (and
    `until`).

    The sandboxed grader runs a student's controller this way in the confined child, where it
    lives, and gets back only the forces: it replays the run from them in its own process and
    asks the controller again at samples it picks (``pendlab_grader.ex08_swing_up.checks``).
    There it runs inside the rules of the call that returned the controller, which withhold
    :func:`held_run` from the student's own code but not from this run.
    """
    run = _held_run(
        p,
        lambda x: controller(np.array(x)),
        x0,
        float(sample_time),
        int(n),
        u_max=None if u_max is None else float(u_max),
        stops=Stops(fall=bool(fall)),
        until=until,
    )
    return run.asked
