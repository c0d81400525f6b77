"""The fixed-step integrator: classical Runge–Kutta on a loop's rows, one run or a batch.

:func:`rk4` is the one fixed step of the course: on plain floats it moves one run (the
digital loop of :mod:`~pendlab.simulation.held`, the grader's observed loop), on arrays a batch
of runs as columns at once (:func:`integrate_batch`, for :func:`pendlab.simulate_many` and the
maps of which starts a controller catches).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model import coefficients
from ..params import Params
from .laws import ControlLaw
from .loop import Loop
from .stops import Stops

__all__ = ["BatchResult", "integrate_batch", "rk4"]


def rk4(rates, t: float, z, h: float):
    """One classical Runge–Kutta step of h from the rows z at time t; ``rates(t, z)`` gives ż
    as rows (floats or arrays alike)."""
    hh = 0.5 * h
    sixth = h / 6.0
    if len(z) == 4:
        # The plant's four rows, written out: the digital loop takes some ten thousand steps
        # a run one state at a time, and the lists of the general case cost as much as (11).
        z0, z1, z2, z3 = z
        a0, a1, a2, a3 = rates(t, z)
        b0, b1, b2, b3 = rates(t + hh, (z0 + hh * a0, z1 + hh * a1, z2 + hh * a2, z3 + hh * a3))
        c0, c1, c2, c3 = rates(t + hh, (z0 + hh * b0, z1 + hh * b1, z2 + hh * b2, z3 + hh * b3))
        d0, d1, d2, d3 = rates(t + h, (z0 + h * c0, z1 + h * c1, z2 + h * c2, z3 + h * c3))
        return [
            z0 + sixth * (a0 + 2.0 * (b0 + c0) + d0),
            z1 + sixth * (a1 + 2.0 * (b1 + c1) + d1),
            z2 + sixth * (a2 + 2.0 * (b2 + c2) + d2),
            z3 + sixth * (a3 + 2.0 * (b3 + c3) + d3),
        ]
    k1 = rates(t, z)
    k2 = rates(t + hh, [a + hh * k for a, k in zip(z, k1, strict=True)])
    k3 = rates(t + hh, [a + hh * k for a, k in zip(z, k2, strict=True)])
    k4 = rates(t + h, [a + h * k for a, k in zip(z, k3, strict=True)])
    steps = zip(z, k1, k2, k3, k4, strict=True)
    return [a + sixth * (d1 + 2.0 * (d2 + d3) + d4) for a, d1, d2, d3, d4 in steps]


@dataclass(frozen=True)
class BatchResult:
    """What :func:`integrate_batch` returns; ``t``, ``x``, ``u`` are None unless recorded."""

    t: NDArray[np.float64] | None
    x: NDArray[np.float64] | None
    u: NDArray[np.float64] | None
    x_final: NDArray[np.float64]
    peak: NDArray[np.float64]
    t_diverged: NDArray[np.float64]


def integrate_batch(
    p: Params,
    X0: NDArray[np.float64],
    t_final: float,
    law: ControlLaw,
    u_max: float | None,
    dt: float,
    stops: Stops,
    record_every: int | None,
) -> BatchResult:
    """Integrate every column of X0 under u = sat(law) with RK4 of step about `dt` (rounded
    down to divide t_final); a column is frozen when it leaves the bounded region."""
    loop = Loop(coefficients(p), law, math.inf if u_max is None else u_max)
    rates = loop.rates
    n_steps = max(1, math.ceil(t_final / dt - 1e-9))
    h = t_final / n_steps
    N = X0.shape[1]
    X = X0.copy()
    active = np.arange(N)
    x_final = X0.copy()
    peak = np.abs(X0)
    t_div = np.full(N, np.nan)
    record = record_every is not None
    t_out = x_out = u_out = None
    if record:
        steps_out = np.unique(np.r_[np.arange(0, n_steps + 1, record_every), n_steps])
        t_out = steps_out * h
        x_out = np.full((4, N, steps_out.size), np.nan)
        u_out = np.full((N, steps_out.size), np.nan)
        x_out[:, :, 0] = X0
        u_out[:, 0] = loop.applied(0.0, X0)
        i_out = 1
    bad0 = ~_kept(stops, X0)
    if np.any(bad0):
        t_div[bad0] = 0.0
        keep = ~bad0
        active, X = active[keep], X[:, keep]
    for i in range(n_steps):
        if active.size == 0:
            break
        t = i * h
        X = np.array(rk4(rates, t, list(X), h))
        ok = _kept(stops, X)
        peak[:, active[ok]] = np.maximum(peak[:, active[ok]], np.abs(X[:, ok]))
        if not ok.all():
            gone = ~ok
            t_div[active[gone]] = t + h
            x_final[:, active[gone]] = X[:, gone]
            active, X = active[ok], X[:, ok]
        if record and i + 1 == steps_out[i_out]:
            x_out[:, active, i_out] = X
            u_out[active, i_out] = loop.applied(t + h, X)
            i_out += 1
    x_final[:, active] = X
    return BatchResult(t_out, x_out, u_out, x_final, peak, t_div)


def _kept(stops: Stops, X) -> NDArray[np.bool_]:
    inside, standing = stops.kept(X)
    return np.asarray(inside & standing, dtype=bool).reshape(X.shape[1])
