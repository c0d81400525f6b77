"""Gaussian noise as sample sequences on a time grid, the lab's Gaussian Noise Generator blocks.

A noisy simulation that takes its noise as given sequences can be repeated exactly by anyone
with the same sequences, whichever way the loop is built. The convention of the course: the
noise takes its sampled values at the grid points and is **linearly interpolated** between them
— exactly what ``control.input_output_response`` does with inputs given on its time grid, and
what ``numpy.interp`` does in a hand-written right-hand side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["NoiseSequences", "noise_sequences"]


@dataclass(frozen=True, eq=False)
class NoiseSequences:
    """Actuator and sensor noise sampled on a uniform time grid.

    Its fields:

    ``t`` (ndarray, shape (N,))
        The grid [s].
    ``w`` (ndarray, shape (N,))
        Actuator noise [N], added to the force: u = −K x̂ + w.
    ``eta`` (ndarray, shape (2, N))
        Sensor noise on (r, φ) [m, rad], added to the outputs: y = C x + η.
    actuator, sensor
        The standard deviations the samples were drawn with.
    """

    t: NDArray[np.float64]
    w: NDArray[np.float64]
    eta: NDArray[np.float64]
    actuator: float
    sensor: tuple[float, float]

    @property
    def dt(self) -> float:
        """The grid's spacing [s]."""
        return float(self.t[1] - self.t[0])

    def at(self, t: float) -> tuple[float, NDArray[np.float64]]:
        """(w(t), η(t)), linearly interpolated between the grid points."""
        w = float(np.interp(t, self.t, self.w))
        eta = np.array([np.interp(t, self.t, self.eta[0]), np.interp(t, self.t, self.eta[1])])
        return w, eta

    def intensities(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The noise intensities (Q_N, R_N) of the sequences, for ``control.lqe``.

        A linearly interpolated sequence of independent samples of variance σ² with spacing Δt
        has, at frequencies well below 1/Δt, the spectrum of white noise of intensity σ² Δt:
        𝔼 w(t) w(s) ≈ σ² Δt δ(t − s). So Q_N = σ_w² Δt (1 × 1) and R_N = diag(σ_r², σ_φ²) Δt.
        """
        QN = np.array([[self.actuator**2 * self.dt]])
        RN = np.diag(np.square(self.sensor)) * self.dt
        return QN, RN


def _std(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a standard deviation (a number >= 0), got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite standard deviation >= 0, got {value!r}")
    return value


def noise_sequences(
    t: ArrayLike,
    *,
    actuator: float = 0.0,
    sensor: ArrayLike = (0.0, 0.0),
    seed: int | None = None,
) -> NoiseSequences:
    """Draw Gaussian actuator and sensor noise on the time grid `t`.

    Parameters
    ----------
    t : array_like, shape (N,)
        A uniform, increasing time grid [s] with at least two points.
    actuator : float, default 0.0
        Standard deviation σ_w of the force noise [N].
    sensor : (float, float), default (0.0, 0.0)
        Standard deviations (σ_r, σ_φ) of the noise on the measured r [m] and φ [rad].
    seed : int, optional
        Seed of ``numpy.random.default_rng``: the same seed gives the same sequences.

    Returns
    -------
    NoiseSequences
        ``w`` of shape (N,) and ``eta`` of shape (2, N).

    Examples
    --------
    >>> import numpy as np
    >>> noise = noise_sequences(np.linspace(0, 1, 101), actuator=0.1, sensor=(1e-3, 1e-3), seed=1)
    >>> noise.w.shape, noise.eta.shape
    ((101,), (2, 101))
    """
    try:
        t = np.array(t, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("t must be an array of times in s") from None
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"t must be a finite 1-D grid of at least two times; got shape {t.shape}")
    steps = np.diff(t)
    if np.any(steps <= 0) or not np.allclose(steps, steps[0], rtol=1e-6, atol=0):
        raise ValueError("t must be uniform and increasing (the noise is sampled at fixed steps)")
    actuator = _std("actuator", actuator)
    if not isinstance(sensor, list | tuple | np.ndarray) or len(sensor) != 2:
        raise ValueError(f"sensor must be two standard deviations (σ_r, σ_φ), got {sensor!r}")
    sensor = (_std("sensor[0]", sensor[0]), _std("sensor[1]", sensor[1]))
    rng = np.random.default_rng(seed)
    w = actuator * rng.standard_normal(t.size)
    eta = np.array(sensor)[:, None] * rng.standard_normal((2, t.size))
    return NoiseSequences(t, w, eta, actuator, sensor)
