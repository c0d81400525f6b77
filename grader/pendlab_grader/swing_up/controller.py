"""The swing-up controller: energy control from hanging, then a balancing gain near upright.

The strategy of Åström and Furuta (2000) for the lecture's cart and uniform rod:

1. **Pump energy into the rod.** The rod's energy relative to the pivot,
   E = (2/3) m l² ω² + m g l cos φ (:func:`rod_energy`), is m g l upright at rest
   (:func:`upright_energy`) and −m g l hanging. The second equation of motion (10) gives
   dE/dt = −m l a ω cos φ, where a = v̇ is the acceleration of the cart, which carries the
   pivot: the cart changes the rod's energy only through a, and most where ω cos φ is large.
   The pivot acceleration a = n g sat(k Ê ω cos φ / ω₀), with Ê = (E − E_up)/(m g l),
   ω₀² = 3g/(4l) and sat clipping to [−1, 1], gives dÊ/dt = −(n k/ω₀) (ω cos φ)² Ê where it
   does not saturate, and moves Ê towards 0 where it does: the energy error never grows, and
   dies out while the rod moves (:func:`pumping_acceleration`).
2. **Keep the cart near the origin**: −k_r r − k_v v is added to that acceleration, and the
   force that produces the sum is found from (1)/(11), where v̇ is affine in u
   (:func:`swing_up_force`).
3. **Balance near upright**: in the :class:`SwitchingRegion`, within 0.5 rad of upright where
   its command stays within the limit, the discrete-time LQR gain of the upright linearisation
   (2)/(14) takes over (:func:`balancing_gain`).

:func:`reference_controller` assembles the course's reference design;
:mod:`pendlab.swing_up.requirement` (the course package) runs a controller as a computer
does and decides exercise 8's requirement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pendlab import kernel
from pendlab.design import BALANCING_WEIGHTS
from pendlab.feedback import as_gain
from pendlab.model import dynamics, equilibrium, linear_matrices
from pendlab.params import Params, as_params
from pendlab.simulation.validation import positive
from pendlab.swing_up.states import SAMPLE_TIME, U_MAX, _limit, _one_state, _states, wrap_angle
from pendlab.withholding import require_available

__all__ = [
    "SwingUpController",
    "SwingUpDesign",
    "SwitchingRegion",
    "balancing_gain",
    "pumping_acceleration",
    "reference_controller",
    "rod_energy",
    "swing_up_force",
    "switching_region",
    "upright_energy",
]


def rod_energy(x: ArrayLike, p: Params | str) -> NDArray[np.float64] | float:
    """The rod's energy relative to the pivot, E = (2/3) m l² ω² + m g l cos φ [J].

    The kinetic energy of the uniform rod turning about the pivot (moment of inertia
    (4/3) m l²) and its potential energy, zero at the pivot's height: the total energy of
    :func:`pendlab.model.energy` with the cart at rest, v = 0, computed by the same generated
    kernel.
    It leaves out what the cart's motion adds, the part the cart's force changes directly;
    along a motion dE/dt = −m l v̇ ω cos φ, from (10).

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
        State (r, v, φ, ω), or states as columns; r and v do not enter.
    p : Params or str
        Parameters, or a preset name.

    Returns
    -------
    float or ndarray of shape (N,)

    Examples
    --------
    >>> round(rod_energy([0.0, 0.0, np.pi, 0.0], "A"), 12)  # hanging at rest: −m g l
    -1.96
    """
    require_available("swing_up.rod_energy")
    return _rod_energy(_states(x), as_params(p))


def _rod_energy(x: NDArray[np.float64], p: Params) -> NDArray[np.float64] | float:
    # The generated kernel's energy, not pendlab.energy: that one is withheld while a student's
    # rod_energy is graded, and the grader's own stands in beside it.
    at_rest = kernel.energy(p.M, p.m, p.l, p.g, 0.0, x[2], x[3], np.cos)
    return float(at_rest) if np.ndim(at_rest) == 0 else np.asarray(at_rest, dtype=float)


def upright_energy(p: Params | str) -> float:
    """E_up = m g l, the rod's energy upright at rest (:func:`rod_energy` at x = 0) [J]."""
    return rod_energy(equilibrium("upright"), as_params(p))


@dataclass(frozen=True)
class SwingUpDesign:
    """The tuning of the reference swing-up; its defaults (the signature) are the course's.

    Attributes
    ----------
    energy_gain : float
        k of the pumping law a = n g sat(k Ê ω cos φ / ω₀).
    acceleration_limit : float
        n: the pumping acceleration is at most n g.
    rate_floor : float
        Where ``|ω cos φ| / ω₀`` is smaller, it is replaced by this value with its sign (+ at 0),
        so that the rod at rest hanging, an equilibrium of the pure law, is pushed off it.
    centering : float
        The cart-centering terms −k_r r − k_v v are a damped spring of natural frequency
        centering · ω₀: k_r = (centering ω₀)², k_v = 2 damping centering ω₀.
    damping : float
        The spring's damping ratio.
    weights : tuple
        The diagonal of the balancing gain's LQR weight Q on (r, v, φ, ω); R = 1.
    switch_angle : float
        The switching region's bound on ``|φ|`` [rad].
    """

    energy_gain: float = 2.0
    acceleration_limit: float = 0.5
    rate_floor: float = 0.05
    centering: float = 0.3
    damping: float = 1.0
    weights: tuple[float, ...] = BALANCING_WEIGHTS
    switch_angle: float = 0.5

    def __post_init__(self) -> None:
        for name in ("energy_gain", "acceleration_limit", "rate_floor"):
            positive(name, getattr(self, name))
        positive("switch_angle", self.switch_angle, unit=" (in rad)")
        for name in ("centering", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        weights = np.asarray(self.weights, dtype=float)
        if weights.shape != (4,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
            raise ValueError(f"weights must be 4 positive numbers, got {self.weights!r}")


def _rod_rate(p: Params) -> float:
    """ω₀ = √(3g/(4l)) [rad/s], of the rod's small swings about a fixed pivot:
    ω₀² = m g l / J with J = (4/3) m l²."""
    return math.sqrt(3.0 * p.g / (4.0 * p.l))


def pumping_acceleration(
    x: ArrayLike, p: Params | str, design: SwingUpDesign = SwingUpDesign()
) -> NDArray[np.float64] | float:
    """The pivot acceleration that pumps the rod's energy towards E_up [m/s²].

    a = n g sat(k Ê σ), Ê = (E − E_up)/(m g l), σ = ω cos φ / ω₀ (with the design's floor on
    ``|σ|``), sat clipping to [−1, 1]. Since dE/dt = −m l a ω cos φ, a σ has the sign of −Ê:
    the energy rises while it is short of E_up and falls while it exceeds it.

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
    p : Params or str
    design : SwingUpDesign, optional

    Returns
    -------
    float or ndarray of shape (N,)
    """
    if not isinstance(design, SwingUpDesign):
        raise TypeError(f"design must be a SwingUpDesign, got {type(design).__name__}")
    require_available("swing_up.pumping_acceleration")
    x, p = _states(x), as_params(p)
    if x.ndim == 1:
        return _pumping(x, p, design)
    return np.array([_pumping(column, p, design) for column in x.T])


def _pumping(x: NDArray[np.float64], p: Params, design: SwingUpDesign) -> float:
    """The law for one state, in plain floats (the controller calls it at every sample)."""
    mgl = p.m * p.g * p.l  # E_up
    e = (_rod_energy(x, p) - mgl) / mgl
    sigma = float(x[3]) * math.cos(float(x[2])) / _rod_rate(p)
    floor = design.rate_floor
    if abs(sigma) < floor:
        sigma = -floor if sigma < 0 else floor
    return design.acceleration_limit * p.g * min(max(design.energy_gain * e * sigma, -1.0), 1.0)


def swing_up_force(
    x: ArrayLike, p: Params | str, u_max: float, design: SwingUpDesign = SwingUpDesign()
) -> float:
    """The force of the swing-up phase: energy pumping plus cart centering, clipped [N].

    The cart is asked for a = :func:`pumping_acceleration` − k_r r − k_v v; by (1)/(11)
    v̇ = f_v(x) + g_v(x) u is affine in u, so u = (a − v̇(u=0)) / (v̇(u=1) − v̇(u=0)), evaluated
    with :func:`pendlab.model.dynamics`. It is then clipped to ``|u|`` ≤ u_max.

    Parameters
    ----------
    x : array_like, shape (4,)
    p : Params or str
    u_max : float
        The force limit [N].
    design : SwingUpDesign, optional

    Returns
    -------
    float
    """
    if not isinstance(design, SwingUpDesign):
        raise TypeError(f"design must be a SwingUpDesign, got {type(design).__name__}")
    require_available("swing_up.swing_up_force")
    return _swing_up_force(_one_state(x), as_params(p), _limit(u_max), design)


def _swing_up_force(x: NDArray[np.float64], p: Params, u_max: float, design: SwingUpDesign):
    w_c = design.centering * _rod_rate(p)
    a = _pumping(x, p, design) - w_c * w_c * x[0] - 2 * design.damping * w_c * x[1]
    free = dynamics(x, 0.0, p)[1]
    per_newton = dynamics(x, 1.0, p)[1] - free
    return float(min(max((a - free) / per_newton, -u_max), u_max))


def balancing_gain(
    p: Params | str,
    sample_time: float = SAMPLE_TIME,
    weights: ArrayLike = BALANCING_WEIGHTS,
) -> NDArray[np.float64]:
    """The balancing gain K of u_k = −K x_k: discrete LQR on the sampled upright model.

    The upright linearisation (2)/(14) is sampled with a zero-order hold
    (``control.c2d``), and ``control.dlqr`` minimises Σ x_kᵀ Q x_k + u_k² with
    Q = diag(weights).

    Parameters
    ----------
    p : Params or str
    sample_time : float, default :data:`SAMPLE_TIME`
        Ts [s].
    weights : array_like, shape (4,), default (10, 1, 10, 1)
        The diagonal of Q.

    Returns
    -------
    ndarray, shape (1, 4)
    """
    require_available("swing_up.balancing_gain")
    p = as_params(p)
    sample_time = positive("sample_time", sample_time, unit=" (the sample time in s)")
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (4,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise ValueError(f"weights must be 4 positive numbers, got {weights.tolist()!r}")
    return _balancing_gain(p, sample_time, weights)


def _balancing_gain(p: Params, sample_time: float, weights) -> NDArray[np.float64]:
    A, B = linear_matrices(p)
    sampled = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 1))), sample_time, "zoh")
    K, _, _ = control.dlqr(sampled.A, sampled.B, np.diag(weights), 1.0)
    return np.asarray(K, dtype=float).reshape(1, 4)


@dataclass(frozen=True, eq=False)
class SwitchingRegion:
    """Where the balancing gain takes over: near upright, where it does not saturate.

    A state x belongs to it when ``|φ|`` < `angle` (φ wrapped to (−π, π]) and the gain's
    command is within the limit, ``|K x|`` < u_max: the linear region of the saturated loop
    u = sat(−K x), the strip inside which chapter 6 finds its Lyapunov level sets. With the
    cart at rest it is, in the (φ, ω) plane, the parallelogram ``|φ|`` < angle,
    ``|k_φ φ + k_ω ω|`` < u_max, a strip along the band of starts the gain catches. Build it
    with :func:`switching_region`.

    Attributes
    ----------
    angle : float
        The bound on ``|φ|`` [rad].
    K : numpy.ndarray
        The balancing gain of u = −K x, shape (1, 4).
    u_max : float
        The force limit [N].
    """

    angle: float
    K: NDArray[np.float64]
    u_max: float

    def contains(self, x: ArrayLike) -> NDArray[np.bool_] | bool:
        """Whether the state x (4,), or each column of x (4, N), lies in the region."""
        require_available("swing_up.SwitchingRegion.contains")
        return self._contains(_states(x))

    def _contains(self, x: NDArray[np.float64]) -> NDArray[np.bool_] | bool:
        x = x.copy()
        x[2] = wrap_angle(x[2])
        inside = (np.abs(x[2]) < self.angle) & (np.abs(self.K[0] @ x) < self.u_max)
        return bool(inside) if inside.ndim == 0 else inside


def switching_region(K: ArrayLike, u_max: float, angle: float = 0.5) -> SwitchingRegion:
    """The :class:`SwitchingRegion` of the gain K for the force limit u_max [N].

    Parameters
    ----------
    K : array_like
        The balancing gain (anything :func:`pendlab.feedback.as_gain` accepts).
    u_max : float
        [N], > 0.
    angle : float, default 0.5
        The bound on ``|φ|`` [rad], > 0.

    Returns
    -------
    SwitchingRegion
    """
    return SwitchingRegion(positive("angle", angle, unit=" (in rad)"), as_gain(K), _limit(u_max))


@dataclass(frozen=True, eq=False)
class SwingUpController:
    """The reference swing-up as a function ``controller(x) -> u`` (:func:`reference_controller`).

    Outside the switching region the force is :func:`swing_up_force`; inside it, the balancing
    law u = −K x̄ with x̄ = (r, v, φ wrapped, ω); either is clipped to ``|u|`` ≤ u_max. It keeps no
    memory: the mode follows from the state alone.

    Attributes
    ----------
    p : Params
        The parameters it was designed for.
    u_max : float
        The force limit [N].
    design : SwingUpDesign
        The tuning.
    K : numpy.ndarray
        The balancing gain, shape (1, 4).
    region : SwitchingRegion
        Where the balancing gain acts.
    """

    p: Params
    u_max: float
    design: SwingUpDesign
    K: NDArray[np.float64] = field(repr=False)
    region: SwitchingRegion = field(repr=False)

    def balancing(self, x: ArrayLike) -> bool:
        """Whether the balancing gain acts at the state x."""
        return self.region.contains(x)

    def __call__(self, x: ArrayLike) -> float:
        """The force [N] at the state x = (r, v, φ, ω)."""
        require_available("swing_up.SwingUpController")
        return self._force(_one_state(x))

    def _force(self, x: NDArray[np.float64]) -> float:
        if not self.region._contains(x):
            return _swing_up_force(x, self.p, self.u_max, self.design)
        x[2] = wrap_angle(x[2])
        return min(max(-float(self.K[0] @ x), -self.u_max), self.u_max)


def reference_controller(
    p: Params | str,
    u_max: float = U_MAX,
    design: SwingUpDesign = SwingUpDesign(),
    sample_time: float = SAMPLE_TIME,
) -> SwingUpController:
    """The course's reference swing-up for parameters `p` and force limit u_max.

    Parameters
    ----------
    p : Params or str
    u_max : float, default :data:`U_MAX`
        [N].
    design : SwingUpDesign, optional
    sample_time : float, default :data:`SAMPLE_TIME`
        The sample time the balancing gain is designed for [s].

    Returns
    -------
    SwingUpController

    Raises
    ------
    ValueError
        For parameters, a limit or a sample time out of range.
    TypeError
        For parameters or a design of the wrong type.

    Examples
    --------
    >>> controller = reference_controller("A")
    >>> round(controller([0.0, 0.0, np.pi, 0.0]), 3)  # hanging at rest: a push to start
    -0.539
    >>> controller.balancing([0.0, 0.0, 0.01, 0.0])
    True
    """
    require_available("swing_up.reference_controller")
    p = as_params(p)
    u_max = _limit(u_max)
    if not isinstance(design, SwingUpDesign):
        raise TypeError(f"design must be a SwingUpDesign, got {type(design).__name__}")
    K = balancing_gain(p, sample_time, design.weights)
    region = switching_region(K, u_max, design.switch_angle)
    return SwingUpController(p, u_max, design, K, region)
