"""The grader's reference runs: the nonlinear loop u = sat(−K x) with explicit stop conditions.

Every grading check that needs the true behaviour of a loop runs it here, so that "the rod fell",
"the run diverged" and "caught" mean one thing everywhere: a run stops early when a
:class:`~pendlab.simulation.stops.Stops` condition is reached, and otherwise ends in the outcome of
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

from .. import criteria
from ..model import coefficients
from ..params import Params, as_params
from ..withholding import require_available
from .engine import METHODS, Engine
from .laws import ControlLaw
from .loop import Loop
from .stops import FOLLOW_SWINGS, Stops

__all__ = ["FOLLOW_SWINGS", "ReferenceRun", "Stops", "reference_run"]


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
        "fell" or "diverged" if a :class:`~pendlab.simulation.stops.Stops` condition ended
        the run early, else None.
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
        The adaptive solver (a name of :data:`~pendlab.simulation.engine.METHODS`) and its
        tolerances.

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
    loop = Loop(coefficients(p), law, math.inf if u_max is None else float(u_max))
    # Unbounded steps: a reference run ends at its last time or where it stops.
    engine = Engine(METHODS[method], rtol, atol, stops, t, max_steps=math.inf, locate=True)
    times, states, _ = engine.run(loop.scalar(), t[0], t[-1], np.asarray(x0, dtype=float), True)
    times = np.asarray(times, dtype=float)
    x = np.array(states).T if states else np.zeros((4, 0))
    return ReferenceRun(times, x, loop.applied(times, x), engine.stopped, t.size)
