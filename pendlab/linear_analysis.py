"""Linear analysis of the state-feedback loop: margins, limits and choices of weights.

The loop is the one of the book's chapters 5 and 8: the linearised plant ẋ = A x + B u of
(9)/(14) (or its sampled twin x_{k+1} = Φ x_k + Γ u_k) under state feedback u = −K x. Broken at
the plant input, it has the loop transfer function H(s) = K (sI − A)⁻¹ B (the course keeps L
for the observer gain), and the closed loop is stable when 1 + H never vanishes in the right
half-plane (outside the unit circle). This module computes what a control engineer reads off
that loop — gain and phase margins, the smallest return difference ``min |1 + H|`` (the
inverse of the sensitivity peak Ms), the limit a right-half-plane zero sets on Ms — and two
design helpers of the same chapters: Bryson's rule for LQR weights and the reference
feedforward gain N̄.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq, minimize_scalar

from .feedback import as_gain

__all__ = [
    "LoopMargins",
    "brysons_rule",
    "delayed_closed_loop",
    "loop_margins",
    "loop_transfer",
    "position_zero",
    "reference_gain",
    "sensitivity_peak_bound",
]


def _matrices(A: ArrayLike, B: ArrayLike, K: ArrayLike):
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A must be a square matrix, got shape {A.shape}")
    n = A.shape[0]
    B = B.reshape(n, -1) if B.size == n else B
    if B.shape != (n, 1):
        raise ValueError(f"B must have shape ({n}, 1) (one input, the force), got {B.shape}")
    K = as_gain(K, n)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(K))):
        raise ValueError("A, B and K must be finite")
    return A, B, K


def _sample_time(dt) -> float:
    if dt is None or dt == 0:
        return 0.0
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
        raise TypeError(f"dt must be a number (the sample time in s) or None, got {dt!r}")
    if not np.isfinite(dt) or dt < 0:
        raise ValueError(f"dt must be a positive sample time in s, or 0/None, got {dt!r}")
    return float(dt)


def loop_transfer(A: ArrayLike, B: ArrayLike, K: ArrayLike, dt: float | None = None):
    """The loop transfer function at the plant input, H = K (sI − A)⁻¹ B.

    Cutting the loop u = −K x at the plant input and injecting a signal there, the signal comes
    back as −H times itself. For the linearised pendulum (14) and a gain of chapter 5 the
    closed loop A − B K is stable exactly when the Nyquist curve of H encircles −1 once
    counter-clockwise (A has one eigenvalue in the right half-plane).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of ẋ = A x + B u (or Φ of x_{k+1} = Φ x_k + Γ u_k).
    B : array_like, shape (n, 1)
        Input matrix (or Γ).
    K : array_like
        Gain of u = −K x, shape (1, n) or anything :func:`pendlab.feedback.as_gain` accepts.
    dt : float, optional
        Sample time [s] of a discrete-time model; None or 0 for continuous time.

    Returns
    -------
    control.StateSpace
        H with the input "u_in" (the injected force) and the output "u_out" (what K returns).

    Raises
    ------
    ValueError
        For matrices of the wrong shape or a negative sample time.
    """
    import control

    A, B, K = _matrices(A, B, K)
    dt = _sample_time(dt)
    return control.ss(A, B, K, 0.0, dt, inputs=["u_in"], outputs=["u_out"], name="H")


def _frequency_response(A, B, K, dt, w):
    """H at s = jω (continuous) or z = e^{jωdt} (discrete), for an array of ω."""
    points = np.exp(1j * w * dt) if dt else 1j * w
    n = A.shape[0]
    return np.array([(K @ np.linalg.solve(s * np.eye(n) - A, B))[0, 0] for s in points])


def _grid(A, dt, points):
    if dt:
        return np.linspace(np.pi / dt * 1e-5, np.pi / dt, points)
    scale = np.abs(np.linalg.eigvals(A)).max() + 1.0
    return np.logspace(np.log10(scale) - 5, np.log10(scale) + 4, points)


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of the loop H = K(sI − A)⁻¹B, see :func:`loop_margins`.

    Attributes
    ----------
    gain_lower, gain_upper : float
        The closed loop A − k B K is stable for gain_lower < k < gain_upper (the loop gain
        scaled by k); gain_upper is ``inf`` when no increase destabilises it.
    phase_margin : float
        The smallest phase lag [deg] that, inserted at a gain crossover ``|H| = 1``, destabilises
        the loop; ``inf`` when ``|H|`` never equals 1.
    crossover : float
        The gain-crossover frequency of that phase margin [rad/s]; ``nan`` without one.
    return_difference : float
        ``min |1 + H|`` over frequency, the distance of the Nyquist curve from −1.
    sensitivity_peak : float
        Ms = 1 / return_difference, the peak of ``|S| = |1/(1 + H)|``.
    """

    gain_lower: float
    gain_upper: float
    phase_margin: float
    crossover: float
    return_difference: float
    sensitivity_peak: float


def loop_margins(
    A: ArrayLike, B: ArrayLike, K: ArrayLike, dt: float | None = None, *, points: int = 4000
) -> LoopMargins:
    """Gain and phase margins and ``min |1 + H|`` of the state-feedback loop at the plant input.

    The margins are those of H = K(sI − A)⁻¹B (:func:`loop_transfer`), found on a frequency grid
    and refined by root finding: the gain margins from the phase crossovers (Im H = 0, where
    1 + k H = 0 for the real k = −1/H), the phase margin from the gain crossovers (``|H| = 1``),
    and the return difference by minimising ``|1 + H|``. Unlike ``control.margin``, both gain
    margins are returned: a loop around an unstable plant such as the upright pendulum has a
    lower one, and may have an upper one too.

    Parameters
    ----------
    A, B, K : array_like
        As in :func:`loop_transfer`; A − B K must be stable (Schur stable for a sampled model).
    dt : float, optional
        Sample time [s] of a sampled model (Φ, Γ); None or 0 for continuous time. The grid then
        runs up to the Nyquist frequency π/dt.
    points : int, default 4000
        Size of the frequency grid.

    Returns
    -------
    LoopMargins
        The margins, with named fields.

    Raises
    ------
    ValueError
        For matrices of the wrong shape, or if the closed loop A − B K is not stable.
    """
    A, B, K = _matrices(A, B, K)
    dt = _sample_time(dt)
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 100:
        raise ValueError(f"points must be an integer >= 100, got {points!r}")
    poles = np.linalg.eigvals(A - B @ K)
    if (np.abs(poles).max() >= 1.0) if dt else (poles.real.max() >= 0.0):
        raise ValueError("the closed loop A − B K is not stable: its margins are not defined")
    w = _grid(A, dt, points)
    L = _frequency_response(A, B, K, dt, w)

    def at(frequency):
        return _frequency_response(A, B, K, dt, np.array([frequency]))[0]

    # Phase crossovers: Im L changes sign; there 1 + k L = 0 for k = −1/L if L < 0.
    gains = []
    for i in np.flatnonzero(np.sign(L.imag[:-1]) * np.sign(L.imag[1:]) < 0):
        w_pc = brentq(lambda f: at(f).imag, w[i], w[i + 1], xtol=1e-14)
        value = at(w_pc).real
        if value < 0:
            gains.append(-1.0 / value)
    if dt and L[-1].real < 0 and abs(L[-1].imag) < 1e-9 * max(1.0, abs(L[-1])):
        gains.append(-1.0 / L[-1].real)  # the Nyquist frequency, where L is real
    gains = np.array(gains)
    gain_lower = float(gains[gains < 1].max()) if np.any(gains < 1) else 0.0
    gain_upper = float(gains[gains > 1].min()) if np.any(gains > 1) else np.inf

    magnitude = np.abs(L) - 1.0
    phase_margin, crossover = np.inf, np.nan
    for i in np.flatnonzero(np.sign(magnitude[:-1]) * np.sign(magnitude[1:]) < 0):
        w_gc = brentq(lambda f: abs(at(f)) - 1.0, w[i], w[i + 1], xtol=1e-14)
        margin = abs(np.degrees(np.angle(-at(w_gc))))
        if margin < phase_margin:
            phase_margin, crossover = float(margin), float(w_gc)

    distance = np.abs(1.0 + L)
    i = int(distance.argmin())
    low, high = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    best = float(distance[i])
    if high > low:
        refined = minimize_scalar(
            lambda f: abs(1.0 + at(f)),
            bounds=(low, high),
            method="bounded",
            options={"xatol": 1e-12},
        )
        best = min(best, float(refined.fun))
    return LoopMargins(gain_lower, gain_upper, phase_margin, crossover, best, 1.0 / best)


def sensitivity_peak_bound(pole: float, zero: float) -> float:
    """The least sensitivity peak Ms of any stabilising controller, ``(p + z)/|p − z|``.

    A plant with a real unstable pole p > 0 and a real zero z > 0 in the right half-plane
    (both measured by the same output) forces, for every controller that stabilises it,
    ``max |S(jω)| >= (p + z)/|p − z|``: the interpolation S(z) = 1 together with the maximum
    modulus principle (Åström and Murray, *Feedback Systems*, ch. 14). Near p = z the bound
    grows without limit: the loop is then hardly controllable at all from that output.

    Parameters
    ----------
    pole, zero : float
        The unstable pole p and the right-half-plane zero z [1/s], both > 0, p ≠ z.

    Returns
    -------
    float
        The lower bound on Ms.

    Raises
    ------
    ValueError
        If p or z is not a positive finite number, or p = z.
    """
    values = []
    for name, value in (("pole", pole), ("zero", zero)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise TypeError(f"{name} must be a real number, got {value!r}")
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive real number in 1/s, got {value!r}")
        values.append(float(value))
    p, z = values
    if p == z:
        raise ValueError("the pole and the zero coincide: the plant cannot be stabilised")
    return (p + z) / abs(p - z)


def position_zero(p) -> float:
    """The right-half-plane zero of the transfer function F → r of the upright model (14).

    From (14), the numerator of r(s)/F(s) is proportional to s² − 3g/(4l), so the zero is
    z = √(3g/(4l)), the swing frequency of the rod with its pivot held still — independent of
    the masses and of the friction.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.

    Returns
    -------
    float
        z [1/s].
    """
    from .params import as_params

    p = as_params(p)
    return float(np.sqrt(3.0 * p.g / (4.0 * p.l)))


def brysons_rule(max_state: ArrayLike, max_input: float) -> tuple[NDArray[np.float64], float]:
    """LQR weights by Bryson's rule: Q = diag(1/x_i,max²), R = 1/u_max².

    Each term of the cost xᵀQx + uᵀRu is then one when its variable reaches the largest value
    the designer accepts, which makes the weights free of units: a metre of cart travel and a
    radian of tilt are no longer compared as if they were the same thing.

    Parameters
    ----------
    max_state : array_like, shape (n,)
        The largest acceptable value of each state, in its own unit, > 0 (``inf`` leaves a
        state unweighted).
    max_input : float
        The largest acceptable force [N], > 0.

    Returns
    -------
    Q : ndarray, shape (n, n)
    R : float
        A number, as the course passes R for its one input (``control.lqr`` takes it so).

    Raises
    ------
    ValueError
        If a value is not positive.
    """
    x = np.asarray(max_state, dtype=float).reshape(-1)
    if x.size == 0 or np.any(np.isnan(x)) or np.any(x <= 0):
        raise ValueError(f"max_state must hold positive values (inf allowed), got {max_state!r}")
    if isinstance(max_input, bool) or not np.isfinite(float(max_input)) or float(max_input) <= 0:
        raise ValueError(f"max_input must be a positive finite force in N, got {max_input!r}")
    return np.diag(1.0 / x**2), 1.0 / float(max_input) ** 2


def reference_gain(
    A: ArrayLike, B: ArrayLike, K: ArrayLike, C_ref: ArrayLike | None = None
) -> float:
    """The feedforward gain N̄ of u = −K x + N̄ r_ref that makes the output settle at r_ref.

    The closed loop ẋ = (A − BK) x + B N̄ r_ref settles at x_ss = −(A − BK)⁻¹ B N̄ r_ref; asking
    C_ref x_ss = r_ref gives N̄ = −1 / (C_ref (A − BK)⁻¹ B). It works for the nominal model only:
    a constant disturbance or a wrong model leaves an offset, which integral action removes.

    Parameters
    ----------
    A, B, K : array_like
        As in :func:`loop_transfer`, with A − B K stable.
    C_ref : array_like, shape (1, n), optional
        The output that should follow the reference; default the cart position (1, 0, 0, 0).

    Returns
    -------
    float
        N̄.

    Raises
    ------
    ValueError
        If the closed loop is not stable, or the output has no static gain from the input.
    """
    A, B, K = _matrices(A, B, K)
    n = A.shape[0]
    C_ref = np.eye(1, n) if C_ref is None else np.asarray(C_ref, dtype=float).reshape(1, -1)
    if C_ref.shape != (1, n):
        raise ValueError(f"C_ref must have shape (1, {n}), got {C_ref.shape}")
    closed = A - B @ K
    if np.linalg.eigvals(closed).real.max() >= 0:
        raise ValueError("the closed loop A − B K is not stable: it has no steady state")
    static = float((C_ref @ np.linalg.solve(closed, B))[0, 0])
    if abs(static) < 1e-12:
        raise ValueError("the output has no static gain from the input; N̄ does not exist")
    return -1.0 / static


def delayed_closed_loop(
    Phi: ArrayLike, Gamma: ArrayLike, K: ArrayLike, delay: int = 1
) -> NDArray[np.float64]:
    """The sampled closed loop when the force computed from x_k is applied `delay` samples late.

    With u_k = −K x_{k−d} (the computer needs a whole period to compute the force) the loop is
    x_{k+1} = Φ x_k + Γ u_k with d stored past forces; the returned matrix acts on the state
    (x_k, u_k, …, u_{k+d−1}). Its spectral radius decides stability.

    Parameters
    ----------
    Phi, Gamma : array_like
        The sampled model, shapes (n, n) and (n, 1).
    K : array_like
        Gain of u = −K x.
    delay : int, default 1
        The delay d in samples, >= 0.

    Returns
    -------
    ndarray, shape (n + d, n + d)
    """
    Phi, Gamma, K = _matrices(Phi, Gamma, K)
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ValueError(f"delay must be an integer number of samples >= 0, got {delay!r}")
    n, d = Phi.shape[0], int(delay)
    if d == 0:
        return Phi - Gamma @ K
    M = np.zeros((n + d, n + d))
    M[:n, :n] = Phi
    M[:n, n : n + 1] = Gamma  # the oldest stored force is applied now
    for i in range(d - 1):
        M[n + i, n + i + 1] = 1.0  # the stored forces shift by one
    M[n + d - 1, :n] = -K[0]  # the force computed now is applied d samples later
    return M
