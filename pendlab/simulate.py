"""Nonlinear simulation of the cart–pendulum under feedback: the lecture's Simulink diagrams.

One function, :func:`simulate`, replaces the lab's block diagrams: the plant ẋ = f(x) + g(x)u of
(1)/(11) integrated from x0 (the "Integrator" with its initial value), a state-feedback "Gain"
u = −K x or any control law, the "Saturation" block, a state observer, the "Gaussian Noise
Generator" on the input and the outputs, a sampled (computer-controlled) loop with a zero-order
hold, and the "Scope"/"To Workspace" record as a :class:`Simulation`. The plant is always the
**nonlinear** model of :mod:`pendlab.model`.

:func:`simulate_many` and :func:`region_of_attraction` integrate a batch of initial states at
once, vectorised across the columns, for maps of which starts a controller can catch.

The signal path, block by block::

    u_cmd = −K x̂  (or controller(t, x̂); x̂ = x without an observer)
    u     = saturate(u_cmd + actuator noise, u_max)   → the plant, recorded as Simulation.u
    y     = C x + sensor noise                         → the observer, recorded as Simulation.y
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import integrate

from . import criteria, model
from .feedback import as_gain, check_u_max
from .observer import LuenbergerObserver, as_observer
from .params import Params, as_params

__all__ = [
    "ControllerError",
    "Simulation",
    "SimulationBatch",
    "SimulationWithheld",
    "region_of_attraction",
    "simulate",
    "simulate_many",
    "withheld",
]

_METHODS = {
    "RK45": integrate.RK45,
    "RK23": integrate.RK23,
    "DOP853": integrate.DOP853,
    "Radau": integrate.Radau,
    "BDF": integrate.BDF,
    "LSODA": integrate.LSODA,
}
_C = model.OUTPUT_MATRIX


class SimulationWithheld(RuntimeError):
    """pendlab's simulation functions are withheld: an exercise asks for the loop to be built."""


_withheld: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "pendlab_simulation_withheld", default=None
)


@contextlib.contextmanager
def withheld(message: str | None) -> Iterator[None]:
    """Withhold :func:`simulate`, :func:`simulate_many` and :func:`region_of_attraction` for the
    duration of the block: each raises :class:`SimulationWithheld` with `message`.

    The exercises' checks use it while they call a function that the exercise asks the student
    to build with python-control or ``solve_ivp``. ``None`` withholds nothing.
    """
    token = _withheld.set(message if message is not None else _withheld.get())
    try:
        yield
    finally:
        _withheld.reset(token)


def _available(name: str) -> None:
    message = _withheld.get()
    if message is not None:
        raise SimulationWithheld(f"pendlab.simulate.{name} is not available here: {message}")


class ControllerError(RuntimeError):
    """An exception raised inside a user's controller, with the simulated time it happened at.

    The original exception is chained as ``__cause__``; the attribute ``t`` holds the time [s].
    """

    def __init__(self, message: str, t: float):
        super().__init__(message)
        self.t = t


@dataclass(frozen=True, eq=False)
class Simulation:
    """The record of one simulation, as Simulink's Scope and "To Workspace" blocks keep it.

    Its fields (all arrays are numpy arrays, time along the last axis):

    ``t``, shape (T,)
        Times [s], increasing, from 0 to t_final (or to the time of divergence).
    ``x``, shape (4, T)
        The state (r, v, φ, ω) of the nonlinear plant at each time.
    ``u``, shape (T,)
        The force actually applied to the cart [N], after actuator noise and saturation.
        Piecewise constant with a sample time or noise: u[i] is the value held from t[i] on.
    ``y``, shape (2, T)
        The measured outputs (r, φ) = C x, with sensor noise when there is any.
    ``xhat``, shape (4, T), or None
        The observer's estimate x̂, or None without an observer.
    ``status``
        ``"ok"``, or ``"diverged"`` if the run stopped early (see `message`).
    ``message``
        What happened, in words.
    ``params``
        The plant's :class:`~pendlab.params.Params`.
    ``u_max``
        The saturation limit used [N], or None.
    ``sample_time``
        The controller's sample time [s], or None for a continuous-time loop.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    xhat: NDArray[np.float64] | None
    status: str
    message: str
    params: Params
    u_max: float | None = None
    sample_time: float | None = None

    @property
    def diverged(self) -> bool:
        """True if the run left the bounded region and stopped early."""
        return self.status == "diverged"

    def __repr__(self) -> str:
        return (
            f"Simulation(status={self.status!r}, T={self.t.size}, "
            f"t_final={self.t[-1]:.4g}, message={self.message!r})"
        )


@dataclass(frozen=True, eq=False)
class SimulationBatch:
    """The record of a batch of N simulations from :func:`simulate_many`.

    Arrays follow python-control's layout for several traces: state × trace × time. Its fields:

    ``t``, shape (T,)
        The common output times [s].
    ``x``, shape (4, N, T)
        States; after a trace diverges its entries are NaN.
    ``u``, shape (N, T)
        The applied forces [N] (NaN after divergence).
    ``status``, shape (N,)
        ``"ok"`` or ``"diverged"`` per trace.
    ``t_diverged``, shape (N,)
        The time each trace left the bounded region [s]; NaN for those that did not.
    ``x_final``, shape (4, N)
        Each trace's last state (at t_final, or where it diverged).
    ``peak``, shape (4, N)
        Each trace's largest ``|r|``, ``|v|``, ``|φ|``, ``|ω|`` over the run (up to where it
        diverged).
    ``params``, ``u_max``, ``message``
        The parameters, the saturation limit [N] or None, and a summary in words.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    status: NDArray[np.str_]
    t_diverged: NDArray[np.float64]
    x_final: NDArray[np.float64]
    peak: NDArray[np.float64]
    params: Params
    u_max: float | None = None
    message: str = field(default="")

    @property
    def diverged(self) -> NDArray[np.bool_]:
        """Per trace, whether it left the bounded region."""
        return self.status == "diverged"

    def outcomes(self, track: float | None = None) -> NDArray[np.str_]:
        """Per trace, how it ended: :func:`pendlab.criteria.catch_outcome`'s outcomes."""
        return criteria.outcomes(
            self.peak[2],
            self.peak[0],
            self.x_final[2],
            self.x_final[3],
            diverged=self.diverged,
            track=track,
        )

    def caught(self, track: float | None = None) -> NDArray[np.bool_]:
        """Per trace, whether it caught the rod, in the sense of :mod:`pendlab.criteria`."""
        return self.outcomes(track) == "caught"


# --------------------------------------------------------------------------------------------
# validation


def _positive(name: str, value, *, allow_none: bool = False, unit: str = "") -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number > 0{unit}, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0{unit}, got {value!r}")
    return float(value)


def _state0(x0, name: str = "x0") -> NDArray[np.float64]:
    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 4 numbers (r, v, phi, omega), got {x0!r}") from None
    if arr.shape != (4,):
        raise ValueError(f"{name} must have 4 entries (r, v, phi, omega), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _std(name: str, value, size: int) -> NDArray[np.float64] | None:
    if value is None:
        return None
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a standard deviation >= 0, got {value!r}") from None
    if arr.size == 1:
        arr = np.full(size, arr.item())
    if arr.shape != (size,):
        what = "one standard deviation" if size == 1 else f"1 or {size} standard deviations"
        raise ValueError(f"{name} must be {what}, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0 (a standard deviation), got {value!r}")
    return None if not np.any(arr) else arr


def _law(K, controller):
    """The control law as ("gain", K row) or ("callable", controller) or ("zero", None)."""
    if K is not None and controller is not None:
        raise ValueError("give either K (u = -K x) or controller(t, x) -> u, not both")
    if K is not None:
        return "gain", as_gain(K).ravel()
    if controller is not None:
        if not callable(controller):
            raise TypeError(
                f"controller must be callable as controller(t, x) -> u, got "
                f"{type(controller).__name__}"
            )
        return "callable", controller
    return "zero", None


def _call_controller(controller, t: float, x: NDArray[np.float64]) -> float:
    """controller(t, x) as a float; its exceptions surface as ControllerError with the time."""
    try:
        u = controller(t, x.copy())
    except Exception as err:
        raise ControllerError(
            f"the controller raised {type(err).__name__} at t = {t:.6g} s: {err}", t
        ) from err
    if type(u) is not float:
        arr = np.asarray(u, dtype=float) if not isinstance(u, str) else np.array([np.nan, 0])
        if arr.size != 1:
            raise ValueError(
                f"controller(t, x) must return one force (a number), got {u!r} at t = {t:.6g} s"
            )
        u = arr.item()
    if not math.isfinite(u):
        raise ValueError(f"controller(t, x) returned the non-finite force {u!r} at t = {t:.6g} s")
    return u


# --------------------------------------------------------------------------------------------
# the plant in plain floats: one state per call is the fast path of an adaptive solver


def _constants(p: Params) -> tuple[float, ...]:
    Mm = p.M + p.m
    return (
        4.0 * Mm,  # q = 4(M+m) − 3m cos²φ
        3.0 * p.m,
        4.0 * p.m * p.l,  # cart: 4 m l sinφ ω² − 3 m g sinφ cosφ − 4 b v + 4 u
        3.0 * p.m * p.g,
        4.0 * p.b,
        3.0 / p.l,  # rod: (3/(l q)) (−m l sinφ cosφ ω² + (M+m) g sinφ + b cosφ v − cosφ u)
        p.m * p.l,
        Mm * p.g,
        p.b,
    )


def _rhs_gain(c, k, u_max, bias):
    """ẋ for u = sat(−k·x + bias): the closed loop with a gain, in plain floats."""
    q0, q1, a1, a2, a3, b0, b1, b2, b3 = c
    k0, k1, k2, k3 = (float(value) for value in k)
    lim = math.inf if u_max is None else u_max
    sin, cos = math.sin, math.cos

    def rhs(t, y):
        r, v, phi, w = y.tolist()
        u = bias - (k0 * r + k1 * v + k2 * phi + k3 * w)
        if u > lim:
            u = lim
        elif u < -lim:
            u = -lim
        s = sin(phi)
        co = cos(phi)
        q = q0 - q1 * co * co
        return [
            v,
            (a1 * s * w * w - a2 * s * co - a3 * v + 4.0 * u) / q,
            w,
            b0 / q * (-b1 * s * co * w * w + b2 * s + b3 * co * v - co * u),
        ]

    return rhs


def _rhs_callable(c, controller, u_max, bias):
    """ẋ for u = sat(controller(t, x) + bias), in plain floats."""
    q0, q1, a1, a2, a3, b0, b1, b2, b3 = c
    lim = math.inf if u_max is None else u_max
    sin, cos = math.sin, math.cos

    def rhs(t, y):
        u = _call_controller(controller, t, y) + bias
        if u > lim:
            u = lim
        elif u < -lim:
            u = -lim
        _, v, phi, w = y.tolist()
        s = sin(phi)
        co = cos(phi)
        q = q0 - q1 * co * co
        return [
            v,
            (a1 * s * w * w - a2 * s * co - a3 * v + 4.0 * u) / q,
            w,
            b0 / q * (-b1 * s * co * w * w + b2 * s + b3 * co * v - co * u),
        ]

    return rhs


def _rhs_observed(p, obs, law, u_max, n_a, n_s):
    """ż for z = (x, x̂): the plant and a continuous-time observer, u from the estimate."""
    kind, gain = law

    def rhs(t, z):
        x = z[:4]
        xhat = z[4:]
        u_cmd = _command(kind, gain, t, xhat)
        u_obs = u_cmd if u_max is None else min(max(u_cmd, -u_max), u_max)
        u = u_cmd + n_a
        if u_max is not None:
            u = min(max(u, -u_max), u_max)
        y = _C @ x + n_s
        return np.concatenate([model.dynamics(x, u, p), obs.derivative(t, xhat, u_obs, y)])

    return rhs


def _rhs_luenberger(c, obs, law, u_max, n_a, n_s):
    """ż for z = (x, x̂) with a :class:`LuenbergerObserver`, in plain floats."""
    q0, q1, a1, a2, a3, b0, b1, b2, b3 = c
    kind, gain = law
    k0, k1, k2, k3 = (float(value) for value in gain) if kind == "gain" else (0.0,) * 4
    controller = gain if kind == "callable" else None
    (f00, f01, f02, f03), (f10, f11, f12, f13), (f20, f21, f22, f23), (f30, f31, f32, f33) = (
        obs._F.tolist()
    )
    g0, g1, g2, g3 = obs._b.tolist()
    (l00, l01), (l10, l11), (l20, l21), (l30, l31) = obs.L.tolist()
    s0, s1 = (float(value) for value in n_s)
    lim = math.inf if u_max is None else u_max
    sin, cos = math.sin, math.cos

    def rhs(t, z):
        r, v, phi, w, h0, h1, h2, h3 = z.tolist()
        if controller is None:
            u_cmd = -(k0 * h0 + k1 * h1 + k2 * h2 + k3 * h3)
        else:
            u_cmd = _call_controller(controller, t, z[4:])
        u_obs = min(max(u_cmd, -lim), lim)
        u = min(max(u_cmd + n_a, -lim), lim)
        y0 = r + s0
        y1 = phi + s1
        s = sin(phi)
        co = cos(phi)
        q = q0 - q1 * co * co
        return [
            v,
            (a1 * s * w * w - a2 * s * co - a3 * v + 4.0 * u) / q,
            w,
            b0 / q * (-b1 * s * co * w * w + b2 * s + b3 * co * v - co * u),
            f00 * h0 + f01 * h1 + f02 * h2 + f03 * h3 + g0 * u_obs + l00 * y0 + l01 * y1,
            f10 * h0 + f11 * h1 + f12 * h2 + f13 * h3 + g1 * u_obs + l10 * y0 + l11 * y1,
            f20 * h0 + f21 * h1 + f22 * h2 + f23 * h3 + g2 * u_obs + l20 * y0 + l21 * y1,
            f30 * h0 + f31 * h1 + f32 * h2 + f33 * h3 + g3 * u_obs + l30 * y0 + l31 * y1,
        ]

    return rhs


def _command(kind, gain, t, z) -> float:
    if kind == "gain":
        return -float(gain @ z)
    if kind == "callable":
        return _call_controller(gain, t, z)
    return 0.0


def _sat(u, u_max):
    return u if u_max is None else np.clip(u, -u_max, u_max)


# --------------------------------------------------------------------------------------------
# the integration engine: segments with a held input, bounds checked after every step


@dataclass
class _Limits:
    r_max: float
    v_max: float
    omega_max: float
    max_steps: int

    def violation(self, r, v, w) -> str | None:
        if abs(r) <= self.r_max and abs(v) <= self.v_max and abs(w) <= self.omega_max:
            return None
        for name, value, limit, unit in (
            ("r", r, self.r_max, "m"),
            ("v", v, self.v_max, "m/s"),
            ("omega", w, self.omega_max, "rad/s"),
        ):
            if not math.isfinite(value):
                return f"{name} = {value} is not finite"
            if abs(value) > limit:
                return f"|{name}| = {abs(value):.4g} {unit} exceeds {name}_max = {limit:.4g}"
        return "the state is not finite"  # pragma: no cover - one of the above holds


class _Engine:
    """Integrates segment by segment, recording output points and checking the bounds."""

    def __init__(self, solver_cls, rtol, atol, limits: _Limits, t_eval):
        self.solver_cls = solver_cls
        self.rtol = rtol
        self.atol = atol
        self.limits = limits
        self.t_eval = t_eval
        self.steps = 0
        self.first_step = None
        self.failure: str | None = None
        self.next_eval = 0

    def run(self, rhs, t0, t1, z0, last: bool):
        """Integrate rhs over [t0, t1]; return (times, states (n, k), z(t1)) with the segment's
        output points — t0 included, t1 only if `last` — or stop at a bound violation."""
        ts: list[float] = []
        zs: list = []
        te = self.t_eval
        if te is None:
            ts.append(t0)
            zs.append(z0)
        else:
            # Each output time belongs to exactly one segment: those before t1 (up to t1 in
            # the last) that no earlier segment took; the ones at t0 are z0 itself.
            eps = 1e-12 * max(1.0, abs(t1))
            lo = self.next_eval
            hi = te.size if last else int(np.searchsorted(te, t1 - eps, side="left"))
            hi = max(hi, lo)
            self.next_eval = hi
            pending = te[lo:hi]
            at_start = int(np.searchsorted(pending, t0 + eps, side="right"))
            for t_out in pending[:at_start]:
                ts.append(float(t_out))
                zs.append(z0)
            pending = pending[at_start:]
        kwargs = {}
        if self.first_step is not None:
            kwargs["first_step"] = min(self.first_step, t1 - t0)
        solver = self.solver_cls(rhs, t0, z0, t1, rtol=self.rtol, atol=self.atol, **kwargs)
        limits = self.limits
        while solver.status == "running":
            message = solver.step()
            self.steps += 1
            if solver.status == "failed":
                self.failure = f"the solver failed at t = {solver.t:.6g} s: {message}"
                break
            y = solver.y
            bad = limits.violation(y[0], y[1], y[3])
            if te is None:
                if bad is not None or last or solver.status == "running":
                    ts.append(solver.t)
                    zs.append(y.copy())
            elif pending.size:
                n = np.searchsorted(pending, solver.t, side="right")
                if n:
                    interp = solver.dense_output()
                    ts.extend(pending[:n].tolist())
                    zs.extend(interp(pending[:n]).T)
                    pending = pending[n:]
            if bad is not None:
                self.failure = f"diverged at t = {solver.t:.6g} s: {bad}"
                break
            if self.steps >= limits.max_steps:
                self.failure = (
                    f"stopped at t = {solver.t:.6g} s after max_steps = {limits.max_steps} "
                    "solver steps"
                )
                break
        # The next segment starts with the step the solver would have taken next (the
        # Runge–Kutta solvers keep it as h_abs); the last step taken was cut at t1.
        proposed = getattr(solver, "h_abs", None)
        if not (isinstance(proposed, float) and math.isfinite(proposed) and proposed > 0):
            proposed = solver.step_size
        if proposed is not None and proposed > 0:
            self.first_step = proposed
        return ts, zs, solver.y


def _noise_and_sample_grid(t_final, sample_time, noise_period):
    """Segment boundaries in [0, t_final) and which are sample and noise instants."""

    def grid(period):
        n = math.ceil(t_final / period - 1e-9)
        return np.arange(n) * period

    times = {}
    if sample_time is not None:
        for t in grid(sample_time):
            times.setdefault(round(t, 12), [t, False, False])[1] = True
    if noise_period is not None:
        for t in grid(noise_period):
            times.setdefault(round(t, 12), [t, False, False])[2] = True
    times.setdefault(0.0, [0.0, False, False])
    rows = sorted(times.values())
    return [row[0] for row in rows], [row[1] for row in rows], [row[2] for row in rows]


# --------------------------------------------------------------------------------------------
# the public functions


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
        :class:`ControllerError` naming the time.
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
    >>> from pendlab.simulate import simulate
    >>> sys = pendlab.linearize("A")
    >>> K, _, _ = control.lqr(sys.A, sys.B, np.eye(4), 1)
    >>> sim = simulate("A", [0, 0, 0.2, 0], 10.0, K=K)
    >>> sim.status, bool(abs(sim.x[2, -1]) < 1e-3)
    ('ok', True)
    """
    _available("simulate")
    p = as_params(p)
    x0 = _state0(x0)
    t_final = _positive("t_final", t_final, unit=" (the end time in s)")
    law = _law(K, controller)
    u_max = check_u_max(u_max)
    sample_time = _positive("sample_time", sample_time, allow_none=True, unit=" (Ts in s)")
    s_std = _std("sensor_noise", sensor_noise, 2)
    a_std = _std("actuator_noise", actuator_noise, 1)
    noise_period = _positive("noise_period", noise_period, allow_none=True, unit=" (in s)")
    limits = _Limits(
        _positive("r_max", r_max),
        _positive("v_max", v_max),
        _positive("omega_max", omega_max),
        int(_positive("max_steps", max_steps)),
    )
    rtol = _positive("rtol", rtol)
    atol = _positive("atol", atol)
    if isinstance(method, str):
        if method not in _METHODS:
            raise ValueError(f"unknown method {method!r}; expected one of {sorted(_METHODS)}")
        solver_cls = _METHODS[method]
    elif isinstance(method, type) and issubclass(method, integrate.OdeSolver):
        solver_cls = method
    else:
        raise ValueError(f"method must be a solver name or an OdeSolver class, got {method!r}")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
        if t_eval.size == 0 or np.any(np.diff(t_eval) <= 0) or not np.all(np.isfinite(t_eval)):
            raise ValueError("t_eval must be a non-empty, strictly increasing array of times")
        if t_eval[0] < 0 or t_eval[-1] > t_final * (1 + 1e-12):
            raise ValueError(f"t_eval must lie within [0, t_final] = [0, {t_final}]")
        t_eval[-1] = min(t_eval[-1], t_final)
    obs = None
    if observer is not None:
        obs = as_observer(observer, p)
        xhat0 = np.zeros(4) if xhat0 is None else _state0(xhat0, "xhat0")
    elif xhat0 is not None:
        raise ValueError("xhat0 is the observer's initial estimate: give an observer too")
    noisy = s_std is not None or a_std is not None
    if noisy and noise_period is None:
        noise_period = sample_time if sample_time is not None else 0.01
    rng = np.random.default_rng(seed)
    engine = _Engine(solver_cls, rtol, atol, limits, t_eval)
    run = _Run(p, law, u_max, obs, s_std, a_std, rng, engine)

    if sample_time is not None:
        run.sampled(x0, xhat0, t_final, sample_time, noise_period if noisy else None)
    else:
        run.continuous(x0, xhat0, t_final, noise_period if noisy else None)
    return run.result(t_final, sample_time)


class _Run:
    """The bookkeeping of one :func:`simulate` call."""

    def __init__(self, p, law, u_max, obs, s_std, a_std, rng, engine):
        self.p = p
        self.c = _constants(p)
        self.law = law
        self.u_max = u_max
        self.obs = obs
        self.s_std = s_std
        self.a_std = a_std
        self.rng = rng
        self.engine = engine
        self.t: list = []
        self.x: list = []
        self.u: list = []
        self.y: list = []
        self.xhat: list = []
        self.n_s = np.zeros(2)
        self.n_a = 0.0

    def draw_noise(self):
        # Both draws always happen, in a fixed order, so that a seed fixes the whole run.
        n_s = self.rng.standard_normal(2)
        n_a = self.rng.standard_normal()
        self.n_s = n_s * self.s_std if self.s_std is not None else np.zeros(2)
        self.n_a = float(n_a * self.a_std[0]) if self.a_std is not None else 0.0

    def continuous(self, x0, xhat0, t_final, noise_period):
        if noise_period is None:
            bounds, noise_flags = [0.0], [False]
        else:
            bounds, _, noise_flags = _noise_and_sample_grid(t_final, None, noise_period)
        bounds = [*bounds, t_final]
        kind, gain = self.law
        z = x0 if self.obs is None else np.concatenate([x0, xhat0])
        for j in range(len(bounds) - 1):
            t0, t1 = bounds[j], bounds[j + 1]
            last = j == len(bounds) - 2
            if noise_flags[j]:
                self.draw_noise()
            if isinstance(self.obs, LuenbergerObserver):
                rhs = _rhs_luenberger(self.c, self.obs, self.law, self.u_max, self.n_a, self.n_s)
            elif self.obs is not None:
                rhs = _rhs_observed(self.p, self.obs, self.law, self.u_max, self.n_a, self.n_s)
            elif kind == "gain":
                rhs = _rhs_gain(self.c, gain, self.u_max, self.n_a)
            elif kind == "callable":
                rhs = _rhs_callable(self.c, gain, self.u_max, self.n_a)
            else:
                rhs = _rhs_gain(self.c, np.zeros(4), self.u_max, self.n_a)
            ts, zs, z = self.engine.run(rhs, t0, t1, z, last)
            self.record_continuous(ts, zs)
            if self.engine.failure:
                return

    def record_continuous(self, ts, zs):
        if not ts:
            return
        Z = np.array(zs).T
        X = Z[:4]
        kind, gain = self.law
        Xc = X if self.obs is None else Z[4:]
        if kind == "gain":
            u_cmd = -(gain @ Xc)
        elif kind == "callable":
            u_cmd = np.array(
                [_call_controller(gain, t, xc) for t, xc in zip(ts, Xc.T, strict=True)]
            )
        else:
            u_cmd = np.zeros(len(ts))
        self.t.append(np.asarray(ts, dtype=float))
        self.x.append(X)
        self.u.append(_sat(u_cmd + self.n_a, self.u_max))
        self.y.append(_C @ X + self.n_s[:, None])
        if self.obs is not None:
            self.xhat.append(Z[4:])

    def sampled(self, x0, xhat0, t_final, Ts, noise_period):
        bounds, sample_flags, noise_flags = _noise_and_sample_grid(t_final, Ts, noise_period)
        bounds = [*bounds, t_final]
        kind, gain = self.law
        obs = None
        if self.obs is not None:
            obs = self.obs.discretize(Ts) if hasattr(self.obs, "discretize") else self.obs
            if not math.isclose(getattr(obs, "sample_time", Ts), Ts, rel_tol=1e-9):
                raise ValueError(
                    f"the observer runs with sample time {obs.sample_time}, the loop with {Ts}"
                )
        x = x0
        xhat = xhat0
        u_cmd = 0.0
        u_obs = 0.0
        for j in range(len(bounds) - 1):
            t0, t1 = bounds[j], bounds[j + 1]
            last = j == len(bounds) - 2
            if noise_flags[j]:
                self.draw_noise()
            if sample_flags[j]:
                y_k = _C @ x + self.n_s
                xc = x if obs is None else xhat
                u_cmd = _command(kind, gain, t0, xc)
                u_obs = u_cmd if self.u_max is None else min(max(u_cmd, -self.u_max), self.u_max)
            u = u_cmd + self.n_a
            if self.u_max is not None:
                u = min(max(u, -self.u_max), self.u_max)
            rhs = _rhs_gain(self.c, np.zeros(4), None, u)
            ts, zs, x_next = self.engine.run(rhs, t0, t1, x, last)
            if ts:
                X = np.array(zs).T
                self.t.append(np.asarray(ts, dtype=float))
                self.x.append(X)
                self.u.append(np.full(len(ts), u))
                # Between samples the sensor keeps its held noise sample.
                self.y.append(_C @ X + self.n_s[:, None])
                if obs is not None:
                    self.xhat.append(np.repeat(xhat[:, None], len(ts), axis=1))
            if self.engine.failure:
                return
            if obs is not None and sample_flags[j]:
                xhat = np.asarray(obs.update(xhat, u_obs, y_k), dtype=float).reshape(4)
            x = x_next

    def result(self, t_final, sample_time) -> Simulation:
        failure = self.engine.failure
        if self.t:
            t = np.concatenate(self.t)
            x = np.concatenate(self.x, axis=1)
            u = np.concatenate(self.u)
            y = np.concatenate(self.y, axis=1)
            xhat = np.concatenate(self.xhat, axis=1) if self.obs is not None else None
        else:
            t, x, u, y = np.zeros(0), np.zeros((4, 0)), np.zeros(0), np.zeros((2, 0))
            xhat = np.zeros((4, 0)) if self.obs is not None else None
        if failure:
            status, message = "diverged", failure
        else:
            status, message = "ok", f"reached t_final = {t_final:.6g} s"
        return Simulation(t, x, u, y, xhat, status, message, self.p, self.u_max, sample_time)


# --------------------------------------------------------------------------------------------
# batches: fixed-step RK4 across all columns at once


def _batch_rhs(c, X, u):
    q0, q1, a1, a2, a3, b0, b1, b2, b3 = c
    v = X[1]
    w = X[3]
    s = np.sin(X[2])
    co = np.cos(X[2])
    q = q0 - q1 * co * co
    sc = s * co
    ww = w * w
    dv = (a1 * s * ww - a2 * sc - a3 * v + 4.0 * u) / q
    dw = b0 / q * (-b1 * sc * ww + b2 * s + b3 * co * v - co * u)
    return np.stack([v, dv, w, dw])


def _batch_law(law, u_max):
    kind, gain = law
    if kind == "gain":
        k = gain

        def command(t, X):
            return -(k[0] * X[0] + k[1] * X[1] + k[2] * X[2] + k[3] * X[3])

    elif kind == "callable":

        def command(t, X):
            try:
                u = controller(t, X.copy())
            except Exception as err:
                raise ControllerError(
                    f"the controller raised {type(err).__name__} at t = {t:.6g} s: {err}", t
                ) from err
            u = np.asarray(u, dtype=float)
            if u.shape not in ((), (X.shape[1],)):
                raise ValueError(
                    f"for a batch, controller(t, X) with X of shape {X.shape} must return "
                    f"shape ({X.shape[1]},), got {u.shape}"
                )
            return np.broadcast_to(u, (X.shape[1],))

        controller = gain
    else:

        def command(t, X):
            return np.zeros(X.shape[1])

    if u_max is None:
        return command

    def saturated(t, X):
        return np.clip(command(t, X), -u_max, u_max)

    return saturated


def _batch(p, X0, t_final, law, u_max, dt, limits: _Limits, record_every: int | None):
    """Integrate all columns of X0 with RK4 of step dt; freeze each column when it diverges."""
    c = _constants(p)
    command = _batch_law(law, u_max)
    n_steps = max(1, math.ceil(t_final / dt - 1e-9))
    h = t_final / n_steps
    N = X0.shape[1]
    X = X0.copy()
    active = np.arange(N)
    x_final = X0.copy()
    peak = np.abs(X0)
    t_div = np.full(N, np.nan)
    lim = np.array([limits.r_max, limits.v_max, np.inf, limits.omega_max])[:, None]
    record = record_every is not None
    if record:
        steps_out = np.unique(np.r_[np.arange(0, n_steps + 1, record_every), n_steps])
        t_out = steps_out * h
        x_out = np.full((4, N, steps_out.size), np.nan)
        u_out = np.full((N, steps_out.size), np.nan)
        x_out[:, :, 0] = X0
        u_out[:, 0] = command(0.0, X0)
        i_out = 1
    bad0 = ~np.all(np.abs(X0) <= lim, axis=0)
    if np.any(bad0):
        t_div[bad0] = 0.0
        keep = ~bad0
        active, X = active[keep], X[:, keep]
    for i in range(n_steps):
        if active.size == 0:
            break
        t = i * h
        k1 = _batch_rhs(c, X, command(t, X))
        X2 = X + 0.5 * h * k1
        k2 = _batch_rhs(c, X2, command(t + 0.5 * h, X2))
        X3 = X + 0.5 * h * k2
        k3 = _batch_rhs(c, X3, command(t + 0.5 * h, X3))
        X4 = X + h * k3
        k4 = _batch_rhs(c, X4, command(t + h, X4))
        X = X + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        size = np.abs(X)
        ok = np.all(size <= lim, axis=0)  # False for NaN too
        peak[:, active[ok]] = np.maximum(peak[:, active[ok]], size[:, ok])
        if not ok.all():
            gone = ~ok
            t_div[active[gone]] = t + h
            x_final[:, active[gone]] = X[:, gone]
            active, X = active[ok], X[:, ok]
        if record and i + 1 == steps_out[i_out]:
            x_out[:, active, i_out] = X
            u_out[active, i_out] = command(t + h, X)
            i_out += 1
    x_final[:, active] = X
    if not record:
        t_out = x_out = u_out = None
    return t_out, x_out, u_out, x_final, peak, t_div


def _batch_states(X0) -> NDArray[np.float64]:
    try:
        X0 = np.array(X0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("X0 must be an array of shape (4, N), initial states as columns") from None
    if X0.ndim == 1 and X0.shape == (4,):
        X0 = X0[:, None]
    if X0.ndim != 2 or X0.shape[0] != 4 or X0.shape[1] == 0:
        raise ValueError(
            f"X0 must have shape (4, N) with initial states (r, v, phi, omega) as columns; "
            f"got shape {X0.shape}"
        )
    if not np.all(np.isfinite(X0)):
        raise ValueError("X0 must be finite")
    return X0


def simulate_many(
    p: Params | str,
    X0: ArrayLike,
    t_final: float = 10.0,
    *,
    K: ArrayLike | None = None,
    controller=None,
    u_max: float | None = None,
    dt: float = 0.01,
    record_every: int = 1,
    r_max: float = 100.0,
    v_max: float = 100.0,
    omega_max: float = 100.0,
) -> SimulationBatch:
    """Simulate N initial states at once, vectorised across the columns of X0.

    The nonlinear closed loop of :func:`simulate` (continuous time, state feedback, optional
    saturation) for a batch, integrated with the classical fourth-order Runge–Kutta method and a
    fixed step `dt` applied to all columns in one array operation per stage. A column that
    leaves the bounded region is marked diverged and frozen; the others carry on.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    X0 : array_like, shape (4, N)
        Initial states as columns.
    t_final : float, default 10.0
        End time [s], > 0.
    K : array_like, optional
        Gain of u = −K x, as in :func:`simulate`.
    controller : callable, optional
        A vectorised law ``controller(t, X) -> u`` taking X of shape (4, n) and returning n
        forces (n varies: diverged columns are dropped). Give `K` or `controller`, not both.
    u_max : float, optional
        Saturation ``|u| ≤ u_max`` [N].
    dt : float, default 0.01
        The Runge–Kutta step [s] (rounded down so that it divides t_final).
    record_every : int, default 1
        Record every this many steps (and the last); larger values save memory.
    r_max, v_max, omega_max : float, default 100.0
        The bounded region, as in :func:`simulate`.

    Returns
    -------
    SimulationBatch
        ``x`` of shape (4, N, T), ``u`` (N, T), per-trace ``status`` and ``t_diverged``.
    """
    _available("simulate_many")
    p = as_params(p)
    X0 = _batch_states(X0)
    t_final = _positive("t_final", t_final, unit=" (the end time in s)")
    law = _law(K, controller)
    u_max = check_u_max(u_max)
    dt = _positive("dt", dt, unit=" (the step in s)")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    limits = _Limits(
        _positive("r_max", r_max), _positive("v_max", v_max), _positive("omega_max", omega_max), 0
    )
    t, x, u, x_final, peak, t_div = _batch(p, X0, t_final, law, u_max, dt, limits, record_every)
    diverged = np.isfinite(t_div)
    status = np.where(diverged, "diverged", "ok")
    message = f"{int(diverged.sum())} of {diverged.size} traces diverged"
    return SimulationBatch(t, x, u, status, t_div, x_final, peak, p, u_max, message)


def region_of_attraction(
    p: Params | str,
    K: ArrayLike,
    phi0: ArrayLike,
    omega0: ArrayLike,
    u_max: float | None = None,
    t_final: float = criteria.CATCH_HORIZON,
    *,
    track: float | None = None,
    dt: float = 0.01,
    r_max: float = 100.0,
    v_max: float = 100.0,
    omega_max: float = 100.0,
) -> NDArray[np.bool_]:
    """Which starts (φ0, ω0), cart at rest at r = 0, the feedback u = −K x catches by t_final.

    A finite-horizon slice of the region of attraction at r0 = v0 = 0: a start counts when its
    nonlinear closed-loop run **catches** the rod in the one sense the course uses
    (:mod:`pendlab.criteria`): the rod never falls, the cart stays on the track (when `track` is
    given), and at `t_final` the rod is upright and still. All starts are integrated at once
    (:func:`simulate_many`: RK4, step `dt`); a run that leaves the bounded region is not caught.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    K : array_like
        The gain of u = −K x (anything :func:`~pendlab.feedback.as_gain` accepts).
    phi0 : array_like, shape (n,)
        Initial angles [rad].
    omega0 : array_like, shape (m,)
        Initial angular velocities [rad/s].
    u_max : float, optional
        Saturation ``|u| ≤ u_max`` [N].
    t_final : float, default :data:`pendlab.criteria.CATCH_HORIZON` (15 s)
        How long each start is simulated [s].
    track : float, optional
        The track's length [m]: the cart must stay within ±track/2.
    dt : float, default 0.01
        The Runge–Kutta step [s].
    r_max, v_max, omega_max : float, default 100.0
        The bounded region.

    Returns
    -------
    ndarray of bool, shape (n, m)
        ``roa[i, j]`` for the start (0, 0, phi0[i], omega0[j]): rows follow φ0, columns ω0
        (``numpy.meshgrid(..., indexing="ij")``).
    """
    _available("region_of_attraction")
    p = as_params(p)
    phi0 = np.asarray(phi0, dtype=float).reshape(-1)
    omega0 = np.asarray(omega0, dtype=float).reshape(-1)
    if phi0.size == 0 or omega0.size == 0:
        raise ValueError("phi0 and omega0 must each hold at least one value")
    law = ("gain", as_gain(K).ravel())
    u_max = check_u_max(u_max)
    t_final = _positive("t_final", t_final, unit=" (the end time in s)")
    dt = _positive("dt", dt, unit=" (the step in s)")
    limits = _Limits(
        _positive("r_max", r_max), _positive("v_max", v_max), _positive("omega_max", omega_max), 0
    )
    PHI, OMEGA = np.meshgrid(phi0, omega0, indexing="ij")
    X0 = np.zeros((4, PHI.size))
    X0[2] = PHI.ravel()
    X0[3] = OMEGA.ravel()
    X0 = _batch_states(X0)
    _, _, _, x_final, peak, t_div = _batch(p, X0, t_final, law, u_max, dt, limits, None)
    outcome = criteria.outcomes(
        peak[2], peak[0], x_final[2], x_final[3], diverged=np.isfinite(t_div), track=track
    )
    return (outcome == "caught").reshape(PHI.shape)
