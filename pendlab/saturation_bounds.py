"""What a force limit allows: the bound set by the unstable mode, and a Lyapunov certificate.

Two sets of states for the saturated loop u = sat(−K x), ``|u|`` ≤ u_max, on the linearised model
ẋ = A x + B u (chapter 6):

- **The unstable mode's bound** (an outer limit, for every controller). Let λ > 0 be the one
  unstable eigenvalue of A and w its left eigenvector, wᵀA = λ wᵀ. The mode z = wᵀx obeys
  ż = λ z + wᵀB u whatever the other states do, so with ``|u|`` ≤ u_max it can only be brought back
  while ``|z|`` < ``|wᵀB|`` u_max / λ. Outside that slab no admissible force stops z from growing.
  :func:`unstable_mode_bound` returns it as an :class:`UnstableModeBound`.
- **A Lyapunov level set** (an inner set, for one gain). With P from the Lyapunov equation
  (A − BK)ᵀ P + P (A − BK) = −Q, the ellipsoid xᵀ P x ≤ c with c = u_max² / (K P⁻¹ Kᵀ) is the
  largest level set on which ``|K x|`` ≤ u_max: there the saturation is inactive, V = xᵀ P x
  decreases along the linear loop, so every start in it stays in it and converges.
  :func:`lyapunov_level_set` returns it as a :class:`LyapunovLevelSet`.

Both statements are about the linearised model; the book checks them against the nonlinear
simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "LyapunovLevelSet",
    "UnstableModeBound",
    "lyapunov_level_set",
    "unstable_mode_bound",
]


def _matrix(name: str, value, shape: tuple[int | None, int | None]) -> NDArray[np.float64]:
    """`value` as a finite float matrix of `shape` (None: any size), or a ValueError."""
    if isinstance(value, str | bytes):
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array, got {value!r}") from None
    if arr.ndim != 2 or any(
        s is not None and s != n for s, n in zip(shape, arr.shape, strict=False)
    ):
        wanted = " × ".join("n" if s is None else str(s) for s in shape)
        raise ValueError(f"{name} must be a matrix of shape ({wanted}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _system(A, B) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    A = _matrix("A", A, (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, got shape {A.shape}")
    B = np.array(B, dtype=float) if not isinstance(B, str | bytes) else B
    if isinstance(B, np.ndarray) and B.ndim == 1:
        B = B.reshape(-1, 1)
    B = _matrix("B", B, (n, 1))
    return A, B


def _u_max(u_max) -> float:
    if isinstance(u_max, bool) or not isinstance(u_max, Real):
        raise TypeError(f"u_max must be a number (the force limit in N), got {u_max!r}")
    value = float(u_max)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"u_max must be a finite number > 0 (the force limit in N), got {u_max!r}")
    return value


def _states(x, n: int) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[0] != n:
        raise ValueError(
            f"x must have shape ({n},) or ({n}, N), with the states along the first axis; "
            f"got shape {arr.shape}"
        )
    return arr


@dataclass(frozen=True, eq=False)
class UnstableModeBound:
    """The slab ``|wᵀx|`` < ``|wᵀB|`` u_max / λ outside which no force ``|u|`` ≤ u_max can save
    the loop.

    Its fields:

    ``eigenvalue`` (float)
        λ, the unstable (real, positive) eigenvalue of A [1/s].
    ``w`` (ndarray, shape (n,))
        Its left eigenvector, wᵀA = λ wᵀ, scaled so that its last entry is 1 (for the pendulum
        z = wᵀx = w_v v + λ φ + ω); unit length instead if the last entry is zero.
    ``input_gain`` (float)
        wᵀB, how the force drives the mode.
    ``u_max`` (float)
        The force limit [N].
    """

    eigenvalue: float
    w: NDArray[np.float64]
    input_gain: float
    u_max: float

    @property
    def level(self) -> float:
        """``|wᵀB|`` u_max / λ, the largest ``|wᵀx|`` from which the mode can still be turned
        back."""
        return abs(self.input_gain) * self.u_max / self.eigenvalue

    def mode(self, x: ArrayLike) -> NDArray[np.float64] | float:
        """z = wᵀx for a state (n,) or for states as columns (n, N)."""
        z = self.w @ _states(x, self.w.size)
        return float(z) if np.ndim(z) == 0 else z

    def contains(self, x: ArrayLike) -> NDArray[np.bool_] | bool:
        """Whether ``|wᵀx|`` < level: True where a force within the limit can still turn z back."""
        inside = np.abs(self.mode(x)) < self.level
        return bool(inside) if np.ndim(inside) == 0 else inside

    def limit_along(self, direction: ArrayLike) -> float:
        """The largest s such that s · direction lies inside the slab (inf if it never leaves).

        With ``direction = (0, 0, 1, 0)`` this is the bound on the angle of a rod released at
        rest with the cart at rest.
        """
        d = _states(direction, self.w.size)
        if d.ndim != 1:
            raise ValueError(f"direction must have shape ({self.w.size},), got shape {d.shape}")
        wd = abs(float(self.w @ d))
        return np.inf if wd == 0.0 else self.level / wd


def unstable_mode_bound(A: ArrayLike, B: ArrayLike, u_max: float) -> UnstableModeBound:
    """The bound the unstable mode of ẋ = A x + B u sets on the states a limited force can catch.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The linearised system matrix; it must have exactly one eigenvalue with positive real
        part, and that eigenvalue must be real (as at the pendulum's upright equilibrium).
    B : array_like, shape (n, 1) or (n,)
        The input matrix.
    u_max : float
        The force limit [N], > 0.

    Returns
    -------
    UnstableModeBound
        λ, w, wᵀB and the level ``|wᵀB|`` u_max / λ.

    Raises
    ------
    ValueError
        If the shapes do not fit, A has no or several unstable eigenvalues or a complex one,
        the mode is not driven by the input (wᵀB = 0), or u_max is not > 0.
    TypeError
        If an argument is not numeric.

    Examples
    --------
    >>> import pendlab
    >>> from pendlab.saturation_bounds import unstable_mode_bound
    >>> lin = pendlab.linearize("A")
    >>> bound = unstable_mode_bound(lin.A, lin.B, 2.0)
    >>> round(bound.limit_along([0, 0, 1, 0]), 4)  # u_max / ((M + m) g) without friction
    0.2915
    """
    A, B = _system(A, B)
    u_max = _u_max(u_max)
    eigenvalues, left = scipy.linalg.eig(A, left=True, right=False)
    scale = max(1.0, float(np.abs(eigenvalues).max()))
    unstable = np.flatnonzero(eigenvalues.real > 1e-9 * scale)
    if unstable.size != 1:
        raise ValueError(
            f"A must have exactly one eigenvalue with positive real part, it has {unstable.size}: "
            f"{np.round(eigenvalues, 6)}"
        )
    i = unstable[0]
    if abs(eigenvalues[i].imag) > 1e-9 * scale:
        raise ValueError(f"the unstable eigenvalue of A must be real, got {eigenvalues[i]:.6g}")
    lam = float(eigenvalues[i].real)
    w = np.real_if_close(left[:, i], tol=1e6).real.astype(float)
    w = w / w[-1] if abs(w[-1]) > 1e-12 * np.abs(w).max() else w / np.linalg.norm(w)
    input_gain = float((w @ B).item())
    if abs(input_gain) <= 1e-12 * np.linalg.norm(w) * np.linalg.norm(B):
        raise ValueError(
            "the input does not drive the unstable mode (wᵀB = 0): (A, B) is not stabilisable"
        )
    return UnstableModeBound(lam, w, input_gain, u_max)


@dataclass(frozen=True, eq=False)
class LyapunovLevelSet:
    """The ellipsoid xᵀ P x ≤ c inside the linear region ``|K x|`` ≤ u_max of u = sat(−K x).

    Its fields:

    ``P`` (ndarray, shape (n, n))
        The solution of (A − BK)ᵀ P + P (A − BK) = −Q, symmetric positive definite.
    ``level`` (float)
        c = u_max² / (K P⁻¹ Kᵀ), the largest level whose set stays inside ``|K x|`` ≤ u_max.
    ``K`` (ndarray, shape (1, n))
        The gain of u = −K x.
    ``Q`` (ndarray, shape (n, n))
        The right-hand side used for P.
    ``u_max`` (float)
        The force limit [N].
    """

    P: NDArray[np.float64]
    level: float
    K: NDArray[np.float64]
    Q: NDArray[np.float64]
    u_max: float

    def value(self, x: ArrayLike) -> NDArray[np.float64] | float:
        """V(x) = xᵀ P x for a state (n,) or for states as columns (n, N)."""
        x = _states(x, self.P.shape[0])
        v = np.einsum("i...,ij,j...->...", x, self.P, x)
        return float(v) if np.ndim(v) == 0 else v

    def contains(self, x: ArrayLike) -> NDArray[np.bool_] | bool:
        """Whether xᵀ P x ≤ c."""
        inside = np.asarray(self.value(x)) <= self.level
        return bool(inside) if inside.ndim == 0 else inside

    def touching_point(self) -> NDArray[np.float64]:
        """The state on the boundary xᵀ P x = c where −K x = u_max: the set touches the limit."""
        direction = np.linalg.solve(self.P, self.K.ravel())
        x = direction * np.sqrt(self.level / float(self.K.ravel() @ direction))
        return -x if float(self.K.ravel() @ x) > 0 else x

    def slice_boundary(self, i: int, j: int, n: int = 200) -> NDArray[np.float64]:
        """The boundary of the set in the plane of states i and j (the others zero), (2, n).

        For the pendulum, ``slice_boundary(2, 3)`` is the ellipse in the (φ0, ω0) plane of a
        region-of-attraction map with r0 = v0 = 0.
        """
        size = self.P.shape[0]
        for name, k in (("i", i), ("j", j)):
            if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < size:
                raise ValueError(f"{name} must be a state index in 0..{size - 1}, got {k!r}")
        if i == j:
            raise ValueError("i and j must be two different states")
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 3:
            raise ValueError(f"n must be an integer >= 3, got {n!r}")
        sub = self.P[np.ix_([i, j], [i, j])]
        theta = np.linspace(0.0, 2.0 * np.pi, n)
        circle = np.vstack([np.cos(theta), np.sin(theta)])
        # sub = R Rᵀ (Cholesky); points s with sᵀ sub s = c are s = √c R⁻ᵀ (unit circle).
        R = np.linalg.cholesky(sub)
        return np.sqrt(self.level) * scipy.linalg.solve_triangular(R.T, circle, lower=False)


def lyapunov_level_set(
    A: ArrayLike, B: ArrayLike, K: ArrayLike, u_max: float, Q: ArrayLike | None = None
) -> LyapunovLevelSet:
    """The largest Lyapunov level set of the loop A − BK on which u = −K x is not saturated.

    Within it the saturated linear loop is the linear loop, V = xᵀ P x decreases along it
    (V̇ = −xᵀ Q x), so the set is invariant and every start in it converges to 0: a certified
    (inner) estimate of the region of attraction of the saturated **linearised** loop.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, 1) or (n,)
    K : array_like, shape (1, n) or (n,)
        The gain of u = −K x; A − BK must be stable (Hurwitz).
    u_max : float
        The force limit [N], > 0.
    Q : array_like, shape (n, n), optional
        Symmetric positive definite; default the identity.

    Returns
    -------
    LyapunovLevelSet
        P, the level c, and helpers to test states and draw slices.

    Raises
    ------
    ValueError
        If the shapes do not fit, A − BK is not stable, Q is not symmetric positive definite,
        or u_max is not > 0.
    TypeError
        If an argument is not numeric.
    """
    A, B = _system(A, B)
    n = A.shape[0]
    if not isinstance(K, str | bytes) and np.ndim(K) == 1:
        K = np.reshape(K, (1, -1))
    K = _matrix("K", K, (1, n))
    u_max = _u_max(u_max)
    Q = np.eye(n) if Q is None else _matrix("Q", Q, (n, n))
    if not np.allclose(Q, Q.T, rtol=1e-10, atol=1e-12):
        raise ValueError("Q must be symmetric")
    if np.linalg.eigvalsh(Q).min() <= 0:
        raise ValueError("Q must be positive definite")
    closed = A - B @ K
    poles = np.linalg.eigvals(closed)
    if poles.real.max() >= 0:
        raise ValueError(
            f"A − BK must be stable (every eigenvalue in the left half-plane); its eigenvalues "
            f"are {np.round(poles, 4)}"
        )
    # (A − BK)ᵀ P + P (A − BK) + Q = 0
    P = scipy.linalg.solve_continuous_lyapunov(closed.T, -Q)
    P = (P + P.T) / 2
    level = u_max**2 / (K @ np.linalg.solve(P, K.T)).item()
    return LyapunovLevelSet(P, level, K, Q, u_max)
