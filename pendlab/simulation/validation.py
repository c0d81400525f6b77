"""Checks of the simulations' arguments, made once at the public functions."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
from numpy.typing import NDArray

__all__ = ["batch_states", "positive", "standard_deviation", "state0"]


def positive(name: str, value, *, allow_none: bool = False, unit: str = "") -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number > 0{unit}, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0{unit}, got {value!r}")
    return float(value)


def state0(x0, name: str = "x0") -> NDArray[np.float64]:
    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 4 numbers (r, v, phi, omega), got {x0!r}") from None
    if arr.shape != (4,):
        raise ValueError(f"{name} must have 4 entries (r, v, phi, omega), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def standard_deviation(name: str, value, size: int) -> NDArray[np.float64] | None:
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


def batch_states(X0) -> NDArray[np.float64]:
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
