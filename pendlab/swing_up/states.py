"""What every swing-up shares: the sample time, the force limit, a state read and checked, the
angle wrapped to (−π, π]."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..feedback import check_u_max

__all__ = ["SAMPLE_TIME", "U_MAX", "wrap_angle"]

#: The controller's sample time [s]: it runs at 100 Hz.
SAMPLE_TIME = 0.01
#: The force limit of exercise 8 [N].
U_MAX = 20.0


def _states(x: ArrayLike, name: str = "x") -> NDArray[np.float64]:
    """x as a finite float array of shape (4,) or (4, N), or a ValueError that says so."""
    if isinstance(x, str | bytes):
        raise TypeError(f"{name} must be a state (r, v, phi, omega), got {type(x).__name__}")
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric state (r, v, phi, omega), got {x!r}") from None
    if arr.ndim not in (1, 2) or arr.shape[0] != 4:
        raise ValueError(
            f"{name} must have shape (4,) or (4, N) with rows (r, v, phi, omega); "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def _one_state(x: ArrayLike) -> NDArray[np.float64]:
    x = _states(x)
    if x.ndim != 1:
        raise ValueError(f"x must be one state of shape (4,), got shape {x.shape}")
    return x


def _limit(u_max) -> float:
    """u_max as a float > 0; unlike a plain simulation, a swing-up always has a limit."""
    u_max = check_u_max(u_max)
    if u_max is None:
        raise ValueError("u_max must be a number > 0 (the force limit in N), got None")
    return u_max


def wrap_angle(phi: ArrayLike) -> NDArray[np.float64] | float:
    """The angle φ wrapped to (−π, π]: upright is 0, hanging is π.

    Examples
    --------
    >>> round(wrap_angle(2 * np.pi + 0.1), 12), wrap_angle(-np.pi)
    (0.1, 3.141592653589793)
    """
    wrapped = np.pi - np.mod(np.pi - np.asarray(phi, dtype=float), 2 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped
