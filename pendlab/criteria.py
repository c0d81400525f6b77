"""What "caught" means: one definition for the book, the region maps and every exercise.

A run **catches** the rod when

1. the rod never falls: ``|φ(t)|`` < π/2 over the whole run;
2. the cart stays on its track: ``|r(t)|`` ≤ track/2 over the whole run, when a track length is
   given (without one, only a run that diverges counts as leaving);
3. at the end the rod is upright and still: ``|φ(t_end)|`` < 0.01 rad and
   ``|ω(t_end)|`` < 0.05 rad/s.

The cart need not be back at r = 0 or at rest at the end: LQR with Q = I, R = 1 on presets B
and C has a cart mode near −0.1 1/s, so the rod is upright within seconds while the cart creeps
home for tens of seconds. Every stabilising design the exercises allow meets this criterion
within :data:`CATCH_HORIZON`; a loop that only keeps the rod from falling does not.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CATCH_HORIZON",
    "FALL_ANGLE",
    "OUTCOMES",
    "STILL_RATE",
    "UPRIGHT_ANGLE",
    "catch_outcome",
    "caught",
    "outcomes",
]

#: ``|φ|`` at which the rod has fallen [rad].
FALL_ANGLE = math.pi / 2
#: ``|φ|`` below which the rod is upright at the end of a run [rad].
UPRIGHT_ANGLE = 0.01
#: ``|ω|`` below which the rod is still at the end of a run [rad/s].
STILL_RATE = 0.05
#: How long the book and the exercises simulate before deciding [s].
CATCH_HORIZON = 15.0
#: The outcomes :func:`catch_outcome` reports.
OUTCOMES = ("caught", "fell", "off the track", "unsettled", "diverged")


def _track(track: Any) -> float | None:
    if track is None:
        return None
    if isinstance(track, bool) or not isinstance(track, int | float | np.number):
        raise TypeError(f"track must be a length in m or None, got {type(track).__name__}")
    track = float(track)
    if not math.isfinite(track) or track <= 0:
        raise ValueError(f"track must be a positive, finite length in m, got {track!r}")
    return track


def _trajectories(x: ArrayLike) -> NDArray[np.float64]:
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("x must be an array of states (4, T) or (4, N, T)") from None
    if x.ndim not in (2, 3) or x.shape[0] != 4 or x.shape[-1] < 1:
        raise ValueError(
            f"x must have shape (4, T) (one run) or (4, N, T) (a batch): the states "
            f"(r, v, phi, omega) by time; got shape {x.shape}"
        )
    return x


def outcomes(
    phi_peak: ArrayLike,
    r_peak: ArrayLike,
    phi_end: ArrayLike,
    omega_end: ArrayLike,
    *,
    diverged: ArrayLike = False,
    track: float | None = None,
) -> NDArray[np.str_]:
    """The outcome of each run from its summary: peaks over the run and the final angle, rate.

    The form for integrators that keep only a summary (:func:`pendlab.simulate_many`).

    Parameters
    ----------
    phi_peak, r_peak : array_like
        max ``|φ|`` [rad] and max ``|r|`` [m] over each run.
    phi_end, omega_end : array_like
        φ [rad] and ω [rad/s] at the end of each run.
    diverged : array_like of bool, default False
        Runs that stopped early because the state left the simulated region.
    track : float, optional
        The track's length [m]; the cart must stay within ±track/2.

    Returns
    -------
    ndarray of str
        One of :data:`OUTCOMES` per run, in the order of precedence: "diverged", "fell",
        "off the track", "unsettled", "caught".
    """
    track = _track(track)
    phi_peak, r_peak, phi_end, omega_end, diverged = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (phi_peak, r_peak, phi_end, omega_end)),
        np.asarray(diverged, dtype=bool),
    )
    settled = (np.abs(phi_end) < UPRIGHT_ANGLE) & (np.abs(omega_end) < STILL_RATE)
    off_track = np.zeros(settled.shape, bool) if track is None else r_peak > track / 2
    result = np.full(settled.shape, "unsettled", dtype=object)
    result[settled] = "caught"
    result[off_track] = "off the track"
    result[~(phi_peak < FALL_ANGLE)] = "fell"  # NaN counts as fallen
    result[diverged] = "diverged"
    return result.astype(str)


def catch_outcome(x: ArrayLike, *, track: float | None = None) -> str | NDArray[np.str_]:
    """How a run ended: "caught", "fell", "off the track", "unsettled" or "diverged".

    Parameters
    ----------
    x : array_like, shape (4, T) or (4, N, T)
        The states (r, v, φ, ω) of one run by time, or of N runs. NaN entries (a run that
        stopped early) make the run "diverged".
    track : float, optional
        The track's length [m]; the cart must stay within ±track/2.

    Returns
    -------
    str, or ndarray of str with shape (N,)
        See the module's definition of "caught".

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> x = np.zeros((4, t.size))
    >>> catch_outcome(x)
    'caught'
    >>> x[2, 5] = 2.0   # the rod passed π/2 on the way
    >>> catch_outcome(x)
    'fell'
    """
    x = _trajectories(x)
    diverged = np.any(~np.isfinite(x), axis=(0, -1))
    with np.errstate(invalid="ignore"):
        phi_peak = np.nanmax(np.abs(np.where(np.isfinite(x[2]), x[2], 0.0)), axis=-1)
        r_peak = np.max(np.abs(np.where(np.isfinite(x[0]), x[0], 0.0)), axis=-1)
    result = outcomes(
        phi_peak, r_peak, x[2][..., -1], x[3][..., -1], diverged=diverged, track=track
    )
    return str(result) if x.ndim == 2 else result


def caught(x: ArrayLike, *, track: float | None = None) -> bool | NDArray[np.bool_]:
    """Whether a run caught the rod (:func:`catch_outcome` is "caught").

    Parameters
    ----------
    x : array_like, shape (4, T) or (4, N, T)
        The states of one run by time, or of N runs.
    track : float, optional
        The track's length [m]; the cart must stay within ±track/2.

    Returns
    -------
    bool, or ndarray of bool with shape (N,)
    """
    result = np.asarray(catch_outcome(x, track=track)) == "caught"
    return bool(result) if result.ndim == 0 else result
