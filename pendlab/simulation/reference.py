"""The grader's reference runs: the nonlinear loop u = sat(−K x) with explicit stop conditions.

Every grading check that needs the true behaviour of a loop runs it here, so that "the rod fell",
"the run diverged" and "caught" mean one thing everywhere: a run stops early when a
:class:`Stops` condition is reached, and otherwise ends in the outcome of
:func:`pendlab.criteria.outcomes` (caught when upright and still at the end). Like
:func:`pendlab.simulate`, a reference run is withheld from a student's function that the
exercise asks to build a loop (:mod:`pendlab.withholding`); the grader's own versions of the
students' loops, which use it, run outside those rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from .. import criteria, kernel
from ..model import coefficients
from ..params import Params, as_params
from ..withholding import require_available
from .laws import ControlLaw, clip

__all__ = ["ReferenceRun", "Stops", "reference_run"]


@dataclass(frozen=True)
class Stops:
    """When a run stops before its last time.

    ``fall`` (default True)
        Stop when the rod falls, ``|φ|`` = :data:`pendlab.criteria.FALL_ANGLE`: outcome "fell".
    ``r_max`` (default 100.0)
        Stop when the cart runs beyond ``|r|`` = r_max [m], or the state is not finite: outcome
        "diverged", as :func:`pendlab.simulate`'s bounded region.
    """

    fall: bool = True
    r_max: float = 100.0

    def reached(self, x: NDArray[np.float64]) -> str | None:
        """The condition a state x (r, v, φ, ω, …) has reached: "fell", "diverged" or None."""
        # Plain floats: the fixed-step loops test every step.
        if not all(map(math.isfinite, x)) or abs(x[0]) >= self.r_max:
            return "diverged"
        if self.fall and abs(x[2]) >= criteria.FALL_ANGLE:
            return "fell"
        return None

    def events(self):
        """The conditions as terminal events of ``solve_ivp``, in the order fall, diverged."""

        def falls(_t, x):
            return criteria.FALL_ANGLE - abs(x[2])

        def runs_away(_t, x):
            return self.r_max - abs(x[0])

        falls.terminal = runs_away.terminal = True
        return (falls, runs_away) if self.fall else (runs_away,)


#: Follow the open-loop rod through its swings: only running away stops it.
FOLLOW_SWINGS = Stops(fall=False)


@dataclass(frozen=True, eq=False)
class ReferenceRun:
    """One reference run at the requested times, up to where it stopped. Its fields:

    ``t``, shape (n,)
        The requested times the run reached (all of them unless it stopped).
    ``x``, shape (4, n)
        The state at those times.
    ``u``, shape (n,)
        The applied (saturated) force.
    ``stopped``
        "fell" or "diverged" if a :class:`Stops` condition ended the run early, else None.
    ``requested``
        How many times were asked for.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    stopped: str | None
    requested: int

    @property
    def outcome(self) -> str:
        """How the run ended: "fell", "diverged", or :func:`pendlab.criteria.outcomes` of its
        last state ("caught" when upright and still)."""
        if self.stopped is not None:
            return self.stopped
        if self.x.shape[1] == 0:
            return "diverged"
        return str(criteria.outcomes(0.0, 0.0, self.x[2, -1], self.x[3, -1]))

    @property
    def caught(self) -> bool:
        """Whether the run caught the rod in the course's one sense."""
        return self.outcome == "caught"

    def padded(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(x, u) at every requested time, NaN after the run stopped."""
        x = np.full((4, self.requested), np.nan)
        u = np.full(self.requested, np.nan)
        x[:, : self.t.size] = self.x
        u[: self.t.size] = self.u
        return x, u


def reference_run(
    p: Params | str,
    x0: ArrayLike,
    t: ArrayLike,
    *,
    K: ArrayLike | None = None,
    u_max: float | None = None,
    stops: Stops = Stops(),
    method: str = "DOP853",
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> ReferenceRun:
    """The nonlinear loop u = sat(−K x) (no force without K) from x0, at the times `t`.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    x0 : array_like, shape (4,)
        The initial state.
    t : array_like, shape (T,)
        Increasing times [s]; the run goes from t[0] to t[-1].
    K : array_like, optional
        The gain; without it the force is zero.
    u_max : float, optional
        The saturation limit [N].
    stops : Stops, default Stops()
        When to stop early.
    method, rtol, atol
        The ``solve_ivp`` solver and its tolerances.

    Returns
    -------
    ReferenceRun

    Examples
    --------
    >>> import control, numpy as np, pendlab
    >>> sys = pendlab.linearize("A")
    >>> K, _, _ = control.lqr(sys.A, sys.B, np.eye(4), 1)
    >>> t = np.linspace(0.0, 15.0, 151)
    >>> run = reference_run("A", [0, 0, 0.1, 0], t, K=K)
    >>> run.outcome, run.stopped, run.x.shape
    ('caught', None, (4, 151))
    >>> lost = reference_run("A", [0, 0, 0.1, 0], t, K=-K)  # pushing the wrong way
    >>> lost.outcome, lost.x.shape[1] < t.size
    ('fell', True)
    """
    require_available("simulation.reference_run")
    p = as_params(p)
    t = np.asarray(t, dtype=float).reshape(-1)
    law = ControlLaw.from_arguments(K, None)
    k0, k1, k2, k3 = law.gain.tolist()
    limit = math.inf if u_max is None else float(u_max)
    c = coefficients(p)

    def rhs(_t, x):
        r, v, phi, w = x.tolist()
        return kernel.rates(c, v, phi, w, clip(-(k0 * r + k1 * v + k2 * phi + k3 * w), limit))

    solution = solve_ivp(
        rhs,
        (t[0], t[-1]),
        np.asarray(x0, dtype=float),
        method=method,
        t_eval=t,
        rtol=rtol,
        atol=atol,
        events=stops.events(),
    )
    stopped = None
    if solution.status == 1:
        hit = [events.size > 0 for events in solution.t_events]
        stopped = "fell" if stops.fall and hit[0] else "diverged"
    elif solution.status != 0:
        stopped = "diverged"
    x = solution.y
    return ReferenceRun(solution.t, x, clip(law.along(solution.t, x), limit), stopped, t.size)
