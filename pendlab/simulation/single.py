"""One simulation of the nonlinear cart–pendulum: :func:`simulate`, the lecture's block diagrams.

One function replaces the lab's Simulink diagrams: the plant ẋ = f(x) + g(x)u of (1)/(11)
integrated from x0 (the "Integrator" with its initial value), a state-feedback "Gain" u = −K x or
any control law, the "Saturation" block, a state observer, the "Gaussian Noise Generator" on the
input and the outputs, a sampled (computer-controlled) loop with a zero-order hold, and the
"Scope"/"To Workspace" record as a :class:`pendlab.Simulation`. The plant is
always the **nonlinear** model.

The signal path, block by block::

    u_cmd = −K x̂  (or controller(t, x̂); x̂ = x without an observer)
    u     = saturate(u_cmd + actuator noise, u_max)   → the plant, recorded as Simulation.u
    y     = C x + sensor noise                         → the observer, recorded as Simulation.y
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import integrate

from ..feedback import check_u_max
from ..observer import as_observer
from ..params import Params, as_params
from ..withholding import require_available
from .closed_loop import Run
from .engine import METHODS, Engine
from .laws import ControlLaw
from .records import Simulation
from .stops import Stops
from .validation import positive, standard_deviation, state0

__all__ = ["simulate"]


def simulate(
    p: Params | str,
    x0: ArrayLike,
    t_final: float = 10.0,
    *,
    K: ArrayLike | None = None,
    controller=None,
    u_max: float | None = None,
    observer=None,
    sensor_noise: float | ArrayLike | None = None,
    actuator_noise: float | None = None,
    sample_time: float | None = None,
    seed=None,
    t_eval: ArrayLike | None = None,
    xhat0: ArrayLike | None = None,
    noise_period: float | None = None,
    r_max: float = 100.0,
    v_max: float = 100.0,
    omega_max: float = 100.0,
    max_steps: int = 200_000,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-9,
) -> Simulation:
    """Simulate the nonlinear cart–pendulum (1)/(11) under feedback, saturation, noise, sampling.

    The plant is always the nonlinear ẋ = f(x) + g(x)u. Without `K` and `controller` the force
    is zero (exercise 1); ``K`` closes the loop u = −K x (exercise 3), ``u_max`` adds the
    Saturation block (exercise 4), ``observer`` feeds back the estimate x̂ instead of x
    (exercise 6), the noise arguments add Gaussian Noise Generators, and ``sample_time`` turns
    the loop into a computer-controlled one with a zero-order hold.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name ("A", "B", "C").
    x0 : array_like, shape (4,)
        Initial state (r, v, φ, ω) [m, m/s, rad, rad/s].
    t_final : float, default 10.0
        End time [s], > 0.
    K : array_like, optional
        State-feedback gain of u = −K x, (1, 4) or (4,) or anything
        :func:`pendlab.feedback.as_gain` accepts. With an observer, u = −K x̂.
    controller : callable, optional
        ``controller(t, x) -> u`` for any other law (x is x̂ with an observer); returns one
        number. Give `K` or `controller`, not both. An exception inside it is raised again as
        :class:`~pendlab.simulation.laws.ControllerError` naming the time.
    u_max : float, optional
        Saturation: the applied force is clipped to ``|u| ≤ u_max`` [N]. The Saturation block sits
        between the controller (plus actuator noise) and the plant, so the force that reaches the
        cart, ``Simulation.u``, never exceeds u_max.
    observer : array_like of shape (4, 2), or observer object, optional
        An observer gain L: a Luenberger observer
        ``x̂' = A x̂ + B u + L (y − C x̂)`` on the upright linearisation (A, B, C) of `p`
        (:class:`pendlab.observer.LuenbergerObserver`); or any object following the protocol of
        :mod:`pendlab.observer` (``derivative(t, xhat, u, y)`` in continuous time,
        ``discretize(Ts)`` or ``update(xhat, u, y)`` with a ``sample_time`` for a sampled loop).
        It is driven by the measured y = C x + sensor noise and by the force the controller
        commands after saturation, sat(u_cmd): the computer cannot know the actuator noise.
    sensor_noise : float or array_like of shape (2,), optional
        Standard deviations of Gaussian noise on the measured (r, φ) [m, rad]. It reaches the
        observer and ``Simulation.y``; without an observer the state feedback uses the true
        state, as the lecture's Gain block does.
    actuator_noise : float, optional
        Standard deviation of Gaussian noise added to the commanded force [N].
    sample_time : float, optional
        Ts [s], > 0: the controller and the observer run at t = k Ts on the sampled measurement
        and u is held in between (zero-order hold). A continuous observer is discretised with
        its ``discretize(Ts)`` (for :class:`~pendlab.observer.LuenbergerObserver`: ZOH
        discretisation of (A, B) and a discrete gain placing the poles at e^{λ Ts}).
    seed : int or numpy.random.Generator, optional
        Seed for ``numpy.random.default_rng``; the same seed gives an identical run.
    t_eval : array_like, optional
        Times at which to record the result, increasing within [0, t_final]; default: every
        step of the solver (and every sample or noise instant).
    xhat0 : array_like, shape (4,), optional
        The observer's initial estimate; default zeros (the observer knows nothing).
    noise_period : float, optional
        How long each noise sample is held [s] (the Noise Generator's sample time); default the
        sample time, or 0.01 s in continuous time.
    r_max, v_max, omega_max : float, default 100.0
        The bounded region [m, m/s, rad/s]: when ``|r|``, ``|v|`` or ``|ω|`` leaves it, or the
        state is not finite, the run stops with ``status="diverged"``.
    max_steps : int, default 200000
        The most solver steps before giving up with ``status="diverged"``; a guarantee that a
        run never hangs.
    method : str, default "RK45"
        A ``scipy.integrate`` solver: "RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA".
    rtol, atol : float, default 1e-6 and 1e-9
        The solver's tolerances.

    Returns
    -------
    Simulation
        ``t``, ``x``, ``u`` (applied), ``y`` (measured), ``xhat``, ``status``, ``message``.

    Raises
    ------
    ValueError
        For input of the wrong shape or range, with what was expected.
    TypeError
        If `controller` is not callable or `p` is not parameters.
    ControllerError
        If the controller raises.

    Examples
    --------
    >>> import control, numpy as np, pendlab
    >>> sys = pendlab.linearize("A")
    >>> K, _, _ = control.lqr(sys.A, sys.B, np.eye(4), 1)
    >>> sim = pendlab.simulate("A", [0, 0, 0.2, 0], 10.0, K=K)
    >>> sim.status, bool(abs(sim.x[2, -1]) < 1e-3)
    ('ok', True)
    """
    require_available("simulate")
    p = as_params(p)
    x0 = state0(x0)
    t_final = positive("t_final", t_final, unit=" (the end time in s)")
    law = ControlLaw.from_arguments(K, controller)
    u_max = check_u_max(u_max)
    sample_time = positive("sample_time", sample_time, allow_none=True, unit=" (Ts in s)")
    s_std = standard_deviation("sensor_noise", sensor_noise, 2)
    a_std = standard_deviation("actuator_noise", actuator_noise, 1)
    noise_period = positive("noise_period", noise_period, allow_none=True, unit=" (in s)")
    bounded = Stops(
        fall=False,
        r_max=positive("r_max", r_max),
        v_max=positive("v_max", v_max),
        omega_max=positive("omega_max", omega_max),
    )
    engine = Engine(
        _solver(method),
        positive("rtol", rtol),
        positive("atol", atol),
        bounded,
        _output_times(t_eval, t_final),
        max_steps=int(positive("max_steps", max_steps)),
    )
    observer_object = None
    if observer is not None:
        observer_object = as_observer(observer, p)
        xhat0 = np.zeros(4) if xhat0 is None else state0(xhat0, "xhat0")
    elif xhat0 is not None:
        raise ValueError("xhat0 is the observer's initial estimate: give an observer too")
    noisy = s_std is not None or a_std is not None
    if noisy and noise_period is None:
        noise_period = sample_time if sample_time is not None else 0.01
    rng = np.random.default_rng(seed)
    run = Run(p, law, u_max, observer_object, s_std, a_std, rng, engine)
    if sample_time is not None:
        run.sampled(x0, xhat0, t_final, sample_time, noise_period if noisy else None)
    else:
        run.continuous(x0, xhat0, t_final, noise_period if noisy else None)
    return run.result(t_final, sample_time)


def _solver(method):
    if isinstance(method, str):
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
        return METHODS[method]
    if isinstance(method, type) and issubclass(method, integrate.OdeSolver):
        return method
    raise ValueError(f"method must be a solver name or an OdeSolver class, got {method!r}")


def _output_times(t_eval, t_final: float):
    if t_eval is None:
        return None
    t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
    if t_eval.size == 0 or np.any(np.diff(t_eval) <= 0) or not np.all(np.isfinite(t_eval)):
        raise ValueError("t_eval must be a non-empty, strictly increasing array of times")
    if t_eval[0] < 0 or t_eval[-1] > t_final * (1 + 1e-12):
        raise ValueError(f"t_eval must lie within [0, t_final] = [0, {t_final}]")
    t_eval[-1] = min(t_eval[-1], t_final)
    return t_eval
