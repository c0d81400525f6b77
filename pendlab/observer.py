"""State observers for the cart–pendulum: Luenberger and Kalman gains, and observer objects.

Only (r, φ) is measured (y = C x), so the feedback of exercise 6 runs on an estimate x̂. A gain L
of shape (4, 2) makes the error e = x − x̂ of the linear model follow ė = (A − LC) e (exercise 5).
python-control designs L by duality (``control.place`` on (Aᵀ, Cᵀ)) or as a Kalman filter
(``control.lqe``); this module wraps those two calls in the course's shapes and provides the
observer objects :func:`pendlab.simulate` runs.

**The observer protocol.** :func:`~pendlab.simulate` accepts any object with

- ``derivative(t, xhat, u, y) -> dxhat/dt`` (shape (4,)) for a continuous-time loop, and
- for a sampled loop with sample time Ts, either ``discretize(Ts)`` returning a discrete
  observer, or ``update(xhat, u, y) -> xhat_next`` and an attribute ``sample_time`` equal to Ts.

Here u is the force the controller commands after saturation (a float) and y the measured
(r, φ) (shape (2,)). :class:`LuenbergerObserver` and :class:`DiscreteLuenbergerObserver`
implement it.
"""

from __future__ import annotations

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from . import model
from .params import as_params
from .withholding import require_available

__all__ = [
    "DiscreteLuenbergerObserver",
    "LuenbergerObserver",
    "as_observer",
    "kalman_gain",
    "luenberger_gain",
]


def _matrix(name: str, value, shape: tuple[int, int]) -> NDArray[np.float64]:
    try:
        arr = np.array(np.asarray(value), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a numeric array of shape {shape}, got {value!r}"
        ) from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def luenberger_gain(A: ArrayLike, C: ArrayLike, poles: ArrayLike) -> NDArray[np.float64]:
    """An observer gain L placing the eigenvalues of A − LC, by duality with state feedback.

    The eigenvalues of A − LC are those of (A − LC)ᵀ = Aᵀ − Cᵀ Lᵀ, so Lᵀ is the state-feedback
    gain that ``control.place`` finds for the pair (Aᵀ, Cᵀ).

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    poles : array_like, shape (n,)
        The desired observer poles; a pole may repeat at most p times (p = 2 outputs here).

    Returns
    -------
    ndarray, shape (n, p)
        L, such that eig(A − LC) = poles.

    Raises
    ------
    ValueError
        If the shapes do not fit, if (A, C) is not observable (the rank of the observability
        matrix [C; CA; …; CAⁿ⁻¹] is below n, so some poles of A − LC cannot move), or if the
        poles cannot be placed otherwise (python-control's reason).
    """
    require_available("observer.luenberger_gain", helper=True)
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    n = A.shape[0]
    C = np.asarray(C, dtype=float)
    if C.ndim != 2 or C.shape[1] != n:
        raise ValueError(f"C must have shape (p, {n}), got shape {C.shape}")
    poles = np.asarray(poles).reshape(-1)
    if poles.size != n:
        raise ValueError(f"give {n} observer poles, got {poles.size}")
    # By duality python-control would blame "the controllability matrix" of (Aᵀ, Cᵀ); the
    # student's question is whether y = C x reveals the whole state.
    rank = np.linalg.matrix_rank(control.obsv(A, C))
    if rank < n:
        raise ValueError(
            f"(A, C) is not observable: the observability matrix [C; CA; …; CA^{n - 1}] has rank "
            f"{rank}, it needs rank {n} for the poles of A − LC to be placed; measure more of the "
            "state (more rows in C)"
        )
    return np.asarray(control.place(A.T, C.T, poles), dtype=float).T


def kalman_gain(
    A: ArrayLike, C: ArrayLike, QN: ArrayLike, RN: ArrayLike, G: ArrayLike | None = None
) -> NDArray[np.float64]:
    """The steady-state Kalman filter gain L for ẋ = Ax + Bu + Gw, y = Cx + η (``control.lqe``).

    Mind the order of the arguments: here ``kalman_gain(A, C, QN, RN, G)``, with the noise input
    G last and optional, while python-control's ``control.lqe(A, G, C, QN, RN)`` takes G second.
    ``kalman_gain(A, C, QN, RN, G=B)`` equals ``control.lqe(A, B, C, QN, RN)[0]``.

    The sensor noise is η, not v: v is the cart's velocity throughout the course. The filter is
    continuous-time, so w and η are white noise described by their *intensities* E[w(t) w(s)ᵀ] =
    QN δ(t − s) (power spectral densities, in unit² · s), not by variances. A Gaussian sample
    of standard deviation σ held constant for τ seconds, as :func:`pendlab.simulate`
    draws its noise (τ = ``noise_period``), has at low frequencies the intensity σ² τ.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    QN : array_like, shape (k, k) or scalar
        Intensity of the process noise w; for actuator noise of standard deviation σ held over
        τ: G = B, QN = σ² τ.
    RN : array_like, shape (p, p) or scalar
        Intensity of the sensor noise η; for held sensor noise of standard deviations σᵢ per
        output, the diagonal matrix of σᵢ² τ.
    G : array_like, shape (n, k), optional
        How w enters; default the identity (k = n).

    Returns
    -------
    ndarray, shape (n, p)
        L of the observer x̂' = A x̂ + B u + L (y − C x̂).
    """
    require_available("observer.kalman_gain", helper=True)
    A = np.asarray(A, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    G = np.eye(n) if G is None else np.asarray(G, dtype=float).reshape(n, -1)
    QN = np.atleast_2d(np.asarray(QN, dtype=float))
    RN = np.atleast_2d(np.asarray(RN, dtype=float))
    if RN.shape == (1, 1) and C.shape[0] > 1:
        RN = RN.item() * np.eye(C.shape[0])
    if QN.shape == (1, 1) and G.shape[1] > 1:
        QN = QN.item() * np.eye(G.shape[1])
    L, _, _ = control.lqe(A, G, C, QN, RN)
    return np.asarray(L, dtype=float)


class LuenbergerObserver:
    """The continuous-time observer x̂' = A x̂ + B u + L (y − C x̂).

    Parameters
    ----------
    A : array_like, shape (4, 4)
    B : array_like, shape (4, 1)
    C : array_like, shape (2, 4)
    L : array_like, shape (4, 2)

    Notes
    -----
    On the nonlinear plant the model (A, B) is the upright linearisation, so x̂ is an estimate
    of the deviation from x* = 0 — which, upright, is the state itself.
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, L: ArrayLike):
        self.A = _matrix("A", A, (4, 4))
        self.B = _matrix("B", np.reshape(B, (-1, 1)) if np.size(B) == 4 else B, (4, 1))
        self.C = _matrix("C", C, (2, 4))
        self.L = _matrix("L", L, (4, 2))
        self._F = self.A - self.L @ self.C  # the error dynamics A − LC
        self._b = self.B[:, 0]

    @classmethod
    def for_params(cls, p, L: ArrayLike) -> LuenbergerObserver:
        """The observer with gain L on the upright linearisation of the parameters `p`."""
        A, B = model.linear_matrices(as_params(p), "upright")
        return cls(A, B, model.OUTPUT_MATRIX, L)

    @property
    def poles(self) -> NDArray[np.complex128]:
        """The eigenvalues of A − LC, sorted."""
        return np.sort_complex(np.linalg.eigvals(self._F).astype(complex))

    def linear_parts(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray]:
        """(A − LC, b, L) of dx̂/dt = (A − LC) x̂ + b u + L y, with b the column of B; copies."""
        return self._F.copy(), self._b.copy(), self.L.copy()

    def derivative(self, t: float, xhat: ArrayLike, u: float, y: ArrayLike) -> NDArray[np.float64]:
        """dx̂/dt = (A − LC) x̂ + B u + L y."""
        return self._F @ xhat + self._b * u + self.L @ y

    def discretize(self, sample_time: float) -> DiscreteLuenbergerObserver:
        """The sampled observer for a zero-order-hold loop of sample time Ts.

        The plant model is discretised exactly under a zero-order hold, Φ = e^{A Ts} and
        Γ = ∫₀^Ts e^{As} ds B (``c2d`` with "zoh"), and the discrete gain L_d places the poles
        of Φ − L_d C at e^{λᵢ Ts}, the images of the continuous observer's poles λᵢ of A − LC,
        so the error decays per sample as the continuous one does over Ts.

        Raises
        ------
        ValueError
            If Ts is not > 0 or the mapped poles cannot be placed.
        """
        Ts = float(sample_time)
        if not np.isfinite(Ts) or Ts <= 0:
            raise ValueError(f"sample_time must be > 0, got {sample_time!r}")
        block = np.zeros((5, 5))
        block[:4, :4] = self.A * Ts
        block[:4, 4:] = self.B * Ts
        E = expm(block)
        Phi, Gamma = E[:4, :4], E[:4, 4:]
        poles_d = np.exp(np.linalg.eigvals(self._F) * Ts)
        L_d = luenberger_gain(Phi, self.C, poles_d)
        return DiscreteLuenbergerObserver(Phi, Gamma, self.C, L_d, Ts)


class DiscreteLuenbergerObserver:
    """The sampled (prediction) observer x̂[k+1] = Φ x̂[k] + Γ u[k] + L (y[k] − C x̂[k]).

    Its error follows e[k+1] = (Φ − LC) e[k] on the linear model.

    Parameters
    ----------
    Phi : array_like, shape (4, 4)
    Gamma : array_like, shape (4, 1)
    C : array_like, shape (2, 4)
    L : array_like, shape (4, 2)
    sample_time : float
        Ts [s].
    """

    def __init__(self, Phi, Gamma, C, L, sample_time: float):
        self.Phi = _matrix("Phi", Phi, (4, 4))
        self.Gamma = _matrix(
            "Gamma", np.reshape(Gamma, (-1, 1)) if np.size(Gamma) == 4 else Gamma, (4, 1)
        )
        self.C = _matrix("C", C, (2, 4))
        self.L = _matrix("L", L, (4, 2))
        self.sample_time = float(sample_time)
        self._F = self.Phi - self.L @ self.C
        self._g = self.Gamma[:, 0]

    @property
    def poles(self) -> NDArray[np.complex128]:
        """The eigenvalues of Φ − LC (inside the unit circle for a stable observer), sorted."""
        return np.sort_complex(np.linalg.eigvals(self._F).astype(complex))

    def update(self, xhat: ArrayLike, u: float, y: ArrayLike) -> NDArray[np.float64]:
        """x̂[k+1] from x̂[k], the force u[k] and the measurement y[k]."""
        return self._F @ np.asarray(xhat, dtype=float) + self._g * u + self.L @ y


def as_observer(observer, p):
    """An observer object for :func:`~pendlab.simulate`: a gain L of shape (4, 2)
    becomes a :class:`LuenbergerObserver` on the upright linearisation of `p`; an object with
    ``derivative``, ``discretize`` or ``update`` is returned as it is."""
    if any(hasattr(observer, name) for name in ("derivative", "discretize", "update")):
        return observer
    try:
        L = np.asarray(observer, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            "observer must be a gain L of shape (4, 2) or an observer object with "
            f"derivative(t, xhat, u, y); got {type(observer).__name__}"
        ) from None
    if L.shape != (4, 2):
        raise ValueError(f"an observer gain L must have shape (4, 2), got shape {L.shape}")
    return LuenbergerObserver.for_params(p, L)
