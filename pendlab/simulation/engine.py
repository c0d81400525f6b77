"""The adaptive integrator: segments with a held input, the stop condition checked after each
step (and, where asked, located inside the step), output at requested times."""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate, optimize

from .stops import Stops

__all__ = ["METHODS", "Engine", "segment_grid"]

#: The adaptive solvers of ``scipy.integrate`` by name, as ``simulate(method=...)`` takes them.
METHODS = {
    "RK45": integrate.RK45,
    "RK23": integrate.RK23,
    "DOP853": integrate.DOP853,
    "Radau": integrate.Radau,
    "BDF": integrate.BDF,
    "LSODA": integrate.LSODA,
}


class Engine:
    """Integrates segment by segment, recording output points and checking the stop condition.

    After each solver step the state is held to `stops`; with `locate`, the time where it
    stops is found inside the step (where :meth:`~pendlab.simulation.stops.Stops.margin`
    crosses zero on the step's dense output, as ``solve_ivp`` locates a terminal event) and
    the output ends there. `max_steps` solver steps in all end any run.
    """

    def __init__(
        self, solver_cls, rtol, atol, stops: Stops, t_eval, max_steps: int, locate: bool = False
    ):
        self.solver_cls = solver_cls
        self.rtol = rtol
        self.atol = atol
        self.stops = stops
        self.max_steps = max_steps
        self.locate = locate
        self.stopped: str | None = None
        self.t_eval = t_eval
        self.steps = 0
        self.first_step = None
        self.failure: str | None = None
        self.next_eval = 0

    def run(self, rhs, t0, t1, z0, last: bool):
        """Integrate rhs over [t0, t1]; return (times, states (n, k), z(t1)) with the segment's
        output points — t0 included, t1 only if `last` — or stop at a bound violation."""
        ts: list[float] = []
        zs: list = []
        te = self.t_eval
        if te is None:
            ts.append(t0)
            zs.append(z0)
        else:
            # Each output time belongs to exactly one segment: those before t1 (up to t1 in
            # the last) that no earlier segment took; the ones at t0 are z0 itself.
            eps = 1e-12 * max(1.0, abs(t1))
            lo = self.next_eval
            hi = te.size if last else int(np.searchsorted(te, t1 - eps, side="left"))
            hi = max(hi, lo)
            self.next_eval = hi
            pending = te[lo:hi]
            at_start = int(np.searchsorted(pending, t0 + eps, side="right"))
            for t_out in pending[:at_start]:
                ts.append(float(t_out))
                zs.append(z0)
            pending = pending[at_start:]
        kwargs = {}
        if self.first_step is not None:
            kwargs["first_step"] = min(self.first_step, t1 - t0)
        solver = self.solver_cls(rhs, t0, z0, t1, rtol=self.rtol, atol=self.atol, **kwargs)
        stops = self.stops
        while solver.status == "running":
            message = solver.step()
            self.steps += 1
            if solver.status == "failed":
                self.failure = f"the solver failed at t = {solver.t:.6g} s: {message}"
                break
            y, t_now, interp = solver.y, solver.t, None
            state = y.tolist()
            # One test a step; the message only once, where the run stops.
            self.stopped = stops.reached(state)
            bad = None if self.stopped is None else stops.violation(state)
            if bad is not None and self.locate:
                interp = solver.dense_output()
                t_now = self._stop_time(interp, solver.t_old, solver.t)
                y = interp(t_now)
            if te is None:
                if bad is not None or last or solver.status == "running":
                    ts.append(t_now)
                    zs.append(y.copy())
            elif pending.size:
                n = np.searchsorted(pending, t_now, side="right")
                if n:
                    if interp is None:
                        interp = solver.dense_output()
                    ts.extend(pending[:n].tolist())
                    zs.extend(interp(pending[:n]).T)
                    pending = pending[n:]
            if bad is not None:
                self.failure = f"diverged at t = {t_now:.6g} s: {bad}"
                break
            if self.steps >= self.max_steps:
                self.stopped = "diverged"
                self.failure = (
                    f"stopped at t = {solver.t:.6g} s after max_steps = {self.max_steps} "
                    "solver steps"
                )
                break
        # The next segment starts with the step the solver would have taken next (the
        # Runge–Kutta solvers keep it as h_abs); the last step taken was cut at t1.
        proposed = getattr(solver, "h_abs", None)
        if not (isinstance(proposed, float) and math.isfinite(proposed) and proposed > 0):
            proposed = solver.step_size
        if proposed is not None and proposed > 0:
            self.first_step = proposed
        return ts, zs, solver.y

    def _stop_time(self, interp, t_old: float, t: float) -> float:
        """Where within the step from t_old to t the run reached its stop condition: the zero
        of :meth:`~pendlab.simulation.stops.Stops.margin` on the step's dense output (t itself
        if none is bracketed)."""
        margin = self.stops.margin

        def room(time):
            return margin(interp(time).tolist())

        if room(t_old) > 0 and room(t) <= 0:
            eps = 4 * np.finfo(float).eps
            return float(optimize.brentq(room, t_old, t, xtol=eps, rtol=eps))
        return t


def segment_grid(t_final, sample_time, noise_period):
    """Segment boundaries in [0, t_final) and which are sample and noise instants."""

    def grid(period):
        n = math.ceil(t_final / period - 1e-9)
        return np.arange(n) * period

    times = {}
    if sample_time is not None:
        for t in grid(sample_time):
            times.setdefault(round(t, 12), [t, False, False])[1] = True
    if noise_period is not None:
        for t in grid(noise_period):
            times.setdefault(round(t, 12), [t, False, False])[2] = True
    times.setdefault(0.0, [0.0, False, False])
    rows = sorted(times.values())
    return [row[0] for row in rows], [row[1] for row in rows], [row[2] for row in rows]
