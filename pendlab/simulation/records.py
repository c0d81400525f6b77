"""The records of simulations: one run (:class:`Simulation`), a batch (:class:`SimulationBatch`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .. import criteria
from ..params import Params

__all__ = ["Simulation", "SimulationBatch"]


@dataclass(frozen=True, eq=False)
class Simulation:
    """The record of one simulation, as Simulink's Scope and "To Workspace" blocks keep it.

    Its fields (all arrays are numpy arrays, time along the last axis):

    ``t``, shape (T,)
        Times [s], increasing, from 0 to t_final (or to the time of divergence).
    ``x``, shape (4, T)
        The state (r, v, φ, ω) of the nonlinear plant at each time.
    ``u``, shape (T,)
        The force actually applied to the cart [N], after actuator noise and saturation.
        Piecewise constant with a sample time or noise: u[i] is the value held from t[i] on.
    ``y``, shape (2, T)
        The measured outputs (r, φ) = C x, with sensor noise when there is any.
    ``xhat``, shape (4, T), or None
        The observer's estimate x̂, or None without an observer.
    ``status``
        ``"ok"``, or ``"diverged"`` if the run stopped early (see `message`).
    ``message``
        What happened, in words.
    ``params``
        The plant's :class:`~pendlab.params.Params`.
    ``u_max``
        The saturation limit used [N], or None.
    ``sample_time``
        The controller's sample time [s], or None for a continuous-time loop.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    xhat: NDArray[np.float64] | None
    status: str
    message: str
    params: Params
    u_max: float | None = None
    sample_time: float | None = None

    @property
    def diverged(self) -> bool:
        """True if the run left the bounded region and stopped early."""
        return self.status == "diverged"

    def __repr__(self) -> str:
        return (
            f"Simulation(status={self.status!r}, T={self.t.size}, "
            f"t_final={self.t[-1]:.4g}, message={self.message!r})"
        )


@dataclass(frozen=True, eq=False)
class SimulationBatch:
    """The record of a batch of N simulations from :func:`simulate_many`.

    Arrays follow python-control's layout for several traces: state × trace × time. Its fields:

    ``t``, shape (T,)
        The common output times [s].
    ``x``, shape (4, N, T)
        States; after a trace diverges its entries are NaN.
    ``u``, shape (N, T)
        The applied forces [N] (NaN after divergence).
    ``status``, shape (N,)
        ``"ok"`` or ``"diverged"`` per trace.
    ``t_diverged``, shape (N,)
        The time each trace left the bounded region [s]; NaN for those that did not.
    ``x_final``, shape (4, N)
        Each trace's last state (at t_final, or where it diverged).
    ``peak``, shape (4, N)
        Each trace's largest ``|r|``, ``|v|``, ``|φ|``, ``|ω|`` over the run (up to where it
        diverged).
    ``params``, ``u_max``, ``message``
        The parameters, the saturation limit [N] or None, and a summary in words.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    status: NDArray[np.str_]
    t_diverged: NDArray[np.float64]
    x_final: NDArray[np.float64]
    peak: NDArray[np.float64]
    params: Params
    u_max: float | None = None
    message: str = field(default="")

    @property
    def diverged(self) -> NDArray[np.bool_]:
        """Per trace, whether it left the bounded region."""
        return self.status == "diverged"

    def outcomes(self, track: float | None = None) -> NDArray[np.str_]:
        """Per trace, how it ended: :func:`pendlab.criteria.catch_outcome`'s outcomes."""
        return criteria.outcomes(
            self.peak[2],
            self.peak[0],
            self.x_final[2],
            self.x_final[3],
            diverged=self.diverged,
            track=track,
        )

    def caught(self, track: float | None = None) -> NDArray[np.bool_]:
        """Per trace, whether it caught the rod, in the sense of :mod:`pendlab.criteria`."""
        return self.outcomes(track) == "caught"
