"""The fixed-step batch integrator: classical Runge–Kutta across all columns at once."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import kernel
from ..model import coefficients
from ..params import Params
from .engine import Bounds
from .laws import ControlLaw, clip

__all__ = ["BatchResult", "integrate_batch"]


@dataclass(frozen=True)
class BatchResult:
    """What :func:`integrate_batch` returns; ``t``, ``x``, ``u`` are None unless recorded."""

    t: NDArray[np.float64] | None
    x: NDArray[np.float64] | None
    u: NDArray[np.float64] | None
    x_final: NDArray[np.float64]
    peak: NDArray[np.float64]
    t_diverged: NDArray[np.float64]


def _rates(c, X, u):
    return np.stack(kernel.rates(c, X[1], X[2], X[3], u, np.sin, np.cos))


def integrate_batch(
    p: Params,
    X0: NDArray[np.float64],
    t_final: float,
    law: ControlLaw,
    u_max: float | None,
    dt: float,
    bounds: Bounds,
    record_every: int | None,
) -> BatchResult:
    """Integrate every column of X0 under u = sat(law) with RK4 of step about `dt` (rounded
    down to divide t_final); a column is frozen when it leaves the bounded region."""
    c = coefficients(p)
    limit = math.inf if u_max is None else u_max

    def command(t, X):
        return clip(law.batch(t, X), limit)

    n_steps = max(1, math.ceil(t_final / dt - 1e-9))
    h = t_final / n_steps
    N = X0.shape[1]
    X = X0.copy()
    active = np.arange(N)
    x_final = X0.copy()
    peak = np.abs(X0)
    t_div = np.full(N, np.nan)
    lim = np.array([bounds.r_max, bounds.v_max, np.inf, bounds.omega_max])[:, None]
    record = record_every is not None
    t_out = x_out = u_out = None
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
        k1 = _rates(c, X, command(t, X))
        X2 = X + 0.5 * h * k1
        k2 = _rates(c, X2, command(t + 0.5 * h, X2))
        X3 = X + 0.5 * h * k2
        k3 = _rates(c, X3, command(t + 0.5 * h, X3))
        X4 = X + h * k3
        k4 = _rates(c, X4, command(t + h, X4))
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
    return BatchResult(t_out, x_out, u_out, x_final, peak, t_div)
