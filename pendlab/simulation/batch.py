"""Batches of simulations: :func:`simulate_many` and :func:`region_of_attraction`.

Both integrate many initial states at once with the fixed-step integrator of
:mod:`pendlab.simulation.fixed_step`, vectorised across the columns, for maps of which starts a
controller can catch.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import criteria
from ..feedback import check_u_max
from ..params import Params, as_params
from ..withholding import require_available
from .fixed_step import integrate_batch
from .laws import ControlLaw
from .records import SimulationBatch
from .stops import Stops
from .validation import batch_states, positive

__all__ = ["region_of_attraction", "simulate_many"]


def simulate_many(
    p: Params | str,
    X0: ArrayLike,
    t_final: float = 10.0,
    *,
    K: ArrayLike | None = None,
    controller=None,
    u_max: float | None = None,
    dt: float = 0.01,
    record_every: int = 1,
    r_max: float = 100.0,
    v_max: float = 100.0,
    omega_max: float = 100.0,
) -> SimulationBatch:
    """Simulate N initial states at once, vectorised across the columns of X0.

    The nonlinear closed loop of :func:`simulate` (continuous time, state feedback, optional
    saturation) for a batch, integrated with the classical fourth-order Runge–Kutta method and a
    fixed step `dt` applied to all columns in one array operation per stage. A column that
    leaves the bounded region is marked diverged and frozen; the others carry on.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    X0 : array_like, shape (4, N)
        Initial states as columns.
    t_final : float, default 10.0
        End time [s], > 0.
    K : array_like, optional
        Gain of u = −K x, as in :func:`simulate`.
    controller : callable, optional
        A vectorised law ``controller(t, X) -> u`` taking X of shape (4, n) and returning n
        forces (n varies: diverged columns are dropped). Give `K` or `controller`, not both.
    u_max : float, optional
        Saturation ``|u| ≤ u_max`` [N].
    dt : float, default 0.01
        The Runge–Kutta step [s] (rounded down so that it divides t_final).
    record_every : int, default 1
        Record every this many steps (and the last); larger values save memory.
    r_max, v_max, omega_max : float, default 100.0
        The bounded region, as in :func:`simulate`.

    Returns
    -------
    SimulationBatch
        ``x`` of shape (4, N, T), ``u`` (N, T), per-trace ``status`` and ``t_diverged``.
    """
    require_available("simulate_many")
    p = as_params(p)
    X0 = batch_states(X0)
    t_final = positive("t_final", t_final, unit=" (the end time in s)")
    law = ControlLaw.from_arguments(K, controller)
    u_max = check_u_max(u_max)
    dt = positive("dt", dt, unit=" (the step in s)")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    bounds = _bounds(r_max, v_max, omega_max)
    run = integrate_batch(p, X0, t_final, law, u_max, dt, bounds, record_every)
    diverged = np.isfinite(run.t_diverged)
    status = np.where(diverged, "diverged", "ok")
    message = f"{int(diverged.sum())} of {diverged.size} traces diverged"
    return SimulationBatch(
        run.t, run.x, run.u, status, run.t_diverged, run.x_final, run.peak, p, u_max, message
    )


def _bounds(r_max, v_max, omega_max) -> Stops:
    return Stops(
        fall=False,
        r_max=positive("r_max", r_max),
        v_max=positive("v_max", v_max),
        omega_max=positive("omega_max", omega_max),
    )


def region_of_attraction(
    p: Params | str,
    K: ArrayLike,
    phi0: ArrayLike,
    omega0: ArrayLike,
    u_max: float | None = None,
    t_final: float = criteria.CATCH_HORIZON,
    *,
    track: float | None = None,
    dt: float = 0.01,
    r_max: float = 100.0,
    v_max: float = 100.0,
    omega_max: float = 100.0,
) -> NDArray[np.bool_]:
    """Which starts (φ0, ω0), cart at rest at r = 0, the feedback u = −K x catches by t_final.

    A finite-horizon slice of the region of attraction at r0 = v0 = 0: a start counts when its
    nonlinear closed-loop run **catches** the rod in the one sense the course uses
    (:mod:`pendlab.criteria`): the rod never falls, the cart stays on the track (when `track` is
    given), and at `t_final` the rod is upright and still. All starts are integrated at once
    (:func:`simulate_many`: RK4, step `dt`); a run that leaves the bounded region is not caught.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    K : array_like
        The gain of u = −K x (anything :func:`~pendlab.feedback.as_gain` accepts).
    phi0 : array_like, shape (n,)
        Initial angles [rad].
    omega0 : array_like, shape (m,)
        Initial angular velocities [rad/s].
    u_max : float, optional
        Saturation ``|u| ≤ u_max`` [N].
    t_final : float, default :data:`pendlab.criteria.CATCH_HORIZON` (15 s)
        How long each start is simulated [s].
    track : float, optional
        The track's length [m]: the cart must stay within ±track/2.
    dt : float, default 0.01
        The Runge–Kutta step [s].
    r_max, v_max, omega_max : float, default 100.0
        The bounded region.

    Returns
    -------
    ndarray of bool, shape (n, m)
        ``roa[i, j]`` for the start (0, 0, phi0[i], omega0[j]): rows follow φ0, columns ω0
        (``numpy.meshgrid(..., indexing="ij")``).
    """
    require_available("region_of_attraction")
    p = as_params(p)
    phi0 = np.asarray(phi0, dtype=float).reshape(-1)
    omega0 = np.asarray(omega0, dtype=float).reshape(-1)
    if phi0.size == 0 or omega0.size == 0:
        raise ValueError("phi0 and omega0 must each hold at least one value")
    law = ControlLaw.from_arguments(K, None)
    u_max = check_u_max(u_max)
    t_final = positive("t_final", t_final, unit=" (the end time in s)")
    dt = positive("dt", dt, unit=" (the step in s)")
    bounds = _bounds(r_max, v_max, omega_max)
    PHI, OMEGA = np.meshgrid(phi0, omega0, indexing="ij")
    X0 = np.zeros((4, PHI.size))
    X0[2] = PHI.ravel()
    X0[3] = OMEGA.ravel()
    run = integrate_batch(p, batch_states(X0), t_final, law, u_max, dt, bounds, None)
    outcome = criteria.outcomes(
        run.peak[2],
        run.peak[0],
        run.x_final[2],
        run.x_final[3],
        diverged=np.isfinite(run.t_diverged),
        track=track,
    )
    return (outcome == "caught").reshape(PHI.shape)
