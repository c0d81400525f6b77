"""The loops :func:`pendlab.simulate` integrates: right-hand sides and the run's bookkeeping.

Every right-hand side here is the kernel's ẋ = f(x) + g(x)u (:func:`pendlab.kernel.rates`)
with the force of one loop: a gain (the fast path, plain floats), any control law, a force held
over a sampling interval, or a loop closed through an observer.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernel
from ..model import OUTPUT_MATRIX, coefficients
from ..observer import LuenbergerObserver
from ..params import Params
from .engine import Engine, segment_grid
from .laws import ControlLaw, clip
from .records import Simulation

__all__ = ["Run"]

_rates = kernel.rates


def _feedback_rhs(c, law: ControlLaw, limit: float, bias: float):
    """ẋ for u = sat(law(t, x) + bias)."""
    if law.gain is None:

        def rhs(t, y):
            _, v, phi, w = y.tolist()
            return _rates(c, v, phi, w, clip(law(t, y) + bias, limit))

        return rhs
    k0, k1, k2, k3 = law.gain.tolist()
    if limit == math.inf:  # the commonest loop, without a Saturation block: no clip to call

        def rhs(t, y, rates=_rates):
            r, v, phi, w = y.tolist()
            return rates(c, v, phi, w, bias - (k0 * r + k1 * v + k2 * phi + k3 * w))

        return rhs

    def rhs(t, y, rates=_rates):
        r, v, phi, w = y.tolist()
        return rates(c, v, phi, w, clip(bias - (k0 * r + k1 * v + k2 * phi + k3 * w), limit))

    return rhs


def _held_rhs(c, u: float):
    """ẋ with the force u held constant: the plant between two samples."""

    def rhs(t, y):
        _, v, phi, w = y.tolist()
        return _rates(c, v, phi, w, u)

    return rhs


def _luenberger_rhs(c, observer: LuenbergerObserver, law: ControlLaw, limit, n_a, n_s):
    """ż for z = (x, x̂) with a Luenberger observer, in plain floats; u from the estimate."""
    F, b, L = observer.linear_parts()
    (f00, f01, f02, f03), (f10, f11, f12, f13), (f20, f21, f22, f23), (f30, f31, f32, f33) = (
        F.tolist()
    )
    g0, g1, g2, g3 = b.tolist()
    (l00, l01), (l10, l11), (l20, l21), (l30, l31) = L.tolist()
    s0, s1 = (float(value) for value in n_s)
    # A gain is applied in plain floats, as the unobserved loop does: no array per evaluation.
    k0, k1, k2, k3 = law.gain.tolist() if law.gain is not None else (0.0,) * 4
    function = law if law.gain is None else None

    def rhs(t, z):
        r, v, phi, w, h0, h1, h2, h3 = z.tolist()
        gained = -(k0 * h0 + k1 * h1 + k2 * h2 + k3 * h3)
        u_cmd = gained if function is None else function(t, z[4:])
        u_obs = clip(u_cmd, limit)
        y0 = r + s0
        y1 = phi + s1
        return [
            *_rates(c, v, phi, w, clip(u_cmd + n_a, limit)),
            f00 * h0 + f01 * h1 + f02 * h2 + f03 * h3 + g0 * u_obs + l00 * y0 + l01 * y1,
            f10 * h0 + f11 * h1 + f12 * h2 + f13 * h3 + g1 * u_obs + l10 * y0 + l11 * y1,
            f20 * h0 + f21 * h1 + f22 * h2 + f23 * h3 + g2 * u_obs + l20 * y0 + l21 * y1,
            f30 * h0 + f31 * h1 + f32 * h2 + f33 * h3 + g3 * u_obs + l30 * y0 + l31 * y1,
        ]

    return rhs


def _observed_rhs(c, observer, law: ControlLaw, limit, n_a, n_s):
    """ż for z = (x, x̂) with any continuous-time observer object (``derivative``)."""

    def rhs(t, z):
        x, xhat = z[:4], z[4:]
        u_cmd = law(t, xhat)
        _, v, phi, w = x.tolist()
        plant = _rates(c, v, phi, w, clip(u_cmd + n_a, limit))
        y = OUTPUT_MATRIX @ x + n_s
        return np.concatenate([plant, observer.derivative(t, xhat, clip(u_cmd, limit), y)])

    return rhs


class Run:
    """The bookkeeping of one :func:`pendlab.simulate` call, its arguments already checked."""

    def __init__(self, p: Params, law: ControlLaw, u_max, observer, s_std, a_std, rng, engine):
        self.p = p
        self.c = coefficients(p)
        self.law = law
        self.u_max = u_max
        self.limit = math.inf if u_max is None else u_max
        self.observer = observer
        self.s_std = s_std
        self.a_std = a_std
        self.rng = rng
        self.engine: Engine = engine
        self.t: list = []
        self.x: list = []
        self.u: list = []
        self.y: list = []
        self.xhat: list = []
        self.n_s = np.zeros(2)
        self.n_a = 0.0

    def draw_noise(self) -> None:
        # Both draws always happen, in a fixed order, so that a seed fixes the whole run.
        n_s = self.rng.standard_normal(2)
        n_a = self.rng.standard_normal()
        self.n_s = n_s * self.s_std if self.s_std is not None else np.zeros(2)
        self.n_a = float(n_a * self.a_std[0]) if self.a_std is not None else 0.0

    def _continuous_rhs(self):
        args = (self.c, self.observer, self.law, self.limit, self.n_a, self.n_s)
        if isinstance(self.observer, LuenbergerObserver):
            return _luenberger_rhs(*args)
        if self.observer is not None:
            return _observed_rhs(*args)
        return _feedback_rhs(self.c, self.law, self.limit, self.n_a)

    def continuous(self, x0, xhat0, t_final, noise_period) -> None:
        if noise_period is None:
            bounds, noise_flags = [0.0], [False]
        else:
            bounds, _, noise_flags = segment_grid(t_final, None, noise_period)
        bounds = [*bounds, t_final]
        z = x0 if self.observer is None else np.concatenate([x0, xhat0])
        for j in range(len(bounds) - 1):
            if noise_flags[j]:
                self.draw_noise()
            last = j == len(bounds) - 2
            ts, zs, z = self.engine.run(self._continuous_rhs(), bounds[j], bounds[j + 1], z, last)
            self._record_continuous(ts, zs)
            if self.engine.failure:
                return

    def _record_continuous(self, ts, zs) -> None:
        if not ts:
            return
        Z = np.array(zs).T
        X = Z[:4]
        times = np.asarray(ts, dtype=float)
        u_cmd = self.law.along(times, X if self.observer is None else Z[4:])
        self.t.append(times)
        self.x.append(X)
        self.u.append(clip(u_cmd + self.n_a, self.limit))
        self.y.append(OUTPUT_MATRIX @ X + self.n_s[:, None])
        if self.observer is not None:
            self.xhat.append(Z[4:])

    def sampled(self, x0, xhat0, t_final, Ts, noise_period) -> None:
        bounds, sample_flags, noise_flags = segment_grid(t_final, Ts, noise_period)
        bounds = [*bounds, t_final]
        observer = None
        if self.observer is not None:
            observer = self.observer
            if hasattr(observer, "discretize"):
                observer = observer.discretize(Ts)
            if not math.isclose(getattr(observer, "sample_time", Ts), Ts, rel_tol=1e-9):
                raise ValueError(
                    f"the observer runs with sample time {observer.sample_time}, the loop with {Ts}"
                )
        x = x0
        xhat = xhat0
        u_cmd = 0.0
        for j in range(len(bounds) - 1):
            t0, t1 = bounds[j], bounds[j + 1]
            if noise_flags[j]:
                self.draw_noise()
            if sample_flags[j]:
                y_k = OUTPUT_MATRIX @ x + self.n_s
                u_cmd = self.law(t0, x if observer is None else xhat)
            u = clip(u_cmd + self.n_a, self.limit)
            ts, zs, x_next = self.engine.run(_held_rhs(self.c, u), t0, t1, x, j == len(bounds) - 2)
            if ts:
                X = np.array(zs).T
                self.t.append(np.asarray(ts, dtype=float))
                self.x.append(X)
                self.u.append(np.full(len(ts), u))
                # Between samples the sensor keeps its held noise sample.
                self.y.append(OUTPUT_MATRIX @ X + self.n_s[:, None])
                if observer is not None:
                    self.xhat.append(np.repeat(xhat[:, None], len(ts), axis=1))
            if self.engine.failure:
                return
            if observer is not None and sample_flags[j]:
                update = observer.update(xhat, clip(u_cmd, self.limit), y_k)
                xhat = np.asarray(update, dtype=float).reshape(4)
            x = x_next

    def result(self, t_final, sample_time) -> Simulation:
        failure = self.engine.failure
        if self.t:
            t = np.concatenate(self.t)
            x = np.concatenate(self.x, axis=1)
            u = np.concatenate(self.u)
            y = np.concatenate(self.y, axis=1)
            xhat = np.concatenate(self.xhat, axis=1) if self.observer is not None else None
        else:
            t, x, u, y = np.zeros(0), np.zeros((4, 0)), np.zeros(0), np.zeros((2, 0))
            xhat = np.zeros((4, 0)) if self.observer is not None else None
        if failure:
            status, message = "diverged", failure
        else:
            status, message = "ok", f"reached t_final = {t_final:.6g} s"
        return Simulation(t, x, u, y, xhat, status, message, self.p, self.u_max, sample_time)
