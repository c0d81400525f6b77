"""Exercise 8's unseen parameter sets: where the course's reference swing-up meets the
requirement of :mod:`pendlab.swing_up.requirement`."""

from __future__ import annotations

import numpy as np

from pendlab.params import Params

__all__ = ["PARAMETER_RANGE", "draw_params"]

#: The ranges of the unseen parameter sets (M, m [kg], l [m], b [kg/s]; g = 9.8 m/s²) on which
#: the reference design meets the requirement; presets A and B lie inside, C (m = 10 kg) not.
PARAMETER_RANGE = {"M": (0.3, 1.0), "m": (0.1, 0.5), "l": (0.5, 1.5), "b": (0.0, 10.0)}


def draw_params(rng: np.random.Generator | int | None, n: int) -> list[Params]:
    """`n` parameter sets drawn uniformly from :data:`PARAMETER_RANGE`, g = 9.8 m/s².

    Parameters
    ----------
    rng : numpy.random.Generator or int or None
        A generator, or a seed for ``numpy.random.default_rng``.
    n : int
        How many, >= 0.

    Returns
    -------
    list of Params
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"n must be an integer >= 0, got {n!r}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    return [
        Params(**{name: float(rng.uniform(*bounds)) for name, bounds in PARAMETER_RANGE.items()})
        for _ in range(int(n))
    ]
