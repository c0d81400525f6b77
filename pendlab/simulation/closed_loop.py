"""The bookkeeping of one :func:`pendlab.simulate` run: segments, noise draws, samples, record.

The right-hand side is always the :class:`~pendlab.simulation.loop.Loop` of the run's law,
saturation and observer; between noise draws and samples it is integrated by the adaptive
:class:`~pendlab.simulation.engine.Engine`, segment by segment.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import OUTPUT_MATRIX, coefficients
from ..params import Params
from .engine import Engine, segment_grid
from .laws import ControlLaw, ZeroOrderHold, clip
from .loop import Loop
from .records import Simulation

__all__ = ["Run"]


class Run:
    """The bookkeeping of one :func:`pendlab.simulate` call, its arguments already checked."""

    def __init__(self, p: Params, law: ControlLaw, u_max, observer, s_std, a_std, rng, engine):
        self.p = p
        self.law = law
        self.u_max = u_max
        self.limit = math.inf if u_max is None else u_max
        self.observer = observer
        self.loop = Loop(coefficients(p), law, self.limit, observer)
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
        return self.loop.scalar(n_a=self.n_a, n_s=self.n_s)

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
        hold = ZeroOrderHold(0, self.limit)
        for j in range(len(bounds) - 1):
            t0, t1 = bounds[j], bounds[j + 1]
            if noise_flags[j]:
                self.draw_noise()
            if sample_flags[j]:
                y_k = OUTPUT_MATRIX @ x + self.n_s
                u_cmd = self.law(t0, x if observer is None else xhat)
            u = hold.apply(u_cmd, self.n_a)
            ts, zs, x_next = self.engine.run(
                self.loop.scalar(held=u), t0, t1, x, j == len(bounds) - 2
            )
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
