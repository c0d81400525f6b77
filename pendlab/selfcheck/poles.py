"""Poles as a check compares them: equal sets up to order, stability, an observer faster than
its controller, and the closed-loop matrices whose poles a design places.

None of it needs an answer: a gain is judged by the poles it gives A − BK (A, B from
:func:`pendlab.linearize`), an observer gain by those of A − LC.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

__all__ = [
    "CLOSED_LOOPS",
    "FASTER_RULE",
    "closed_loop_poles",
    "observer_is_faster",
    "poles_match",
]

#: When an observer is "faster than the controller", in the words of exercises 5 and 6.
FASTER_RULE = (
    "every observer pole lies to the left of every controller pole: the largest real part of "
    "the observer poles is smaller than the smallest real part of the controller poles"
)


def observer_is_faster(observer_poles: Any, controller_poles: Any) -> bool:
    """Whether the observer is faster than the controller, :data:`FASTER_RULE`:
    max Re(observer poles) < min Re(controller poles)."""
    observer = np.asarray(observer_poles, dtype=complex).ravel()
    controller = np.asarray(controller_poles, dtype=complex).ravel()
    return bool(np.max(observer.real) < np.min(controller.real))


def _poly_close(a: NDArray, b: NDArray, rtol: float) -> bool:
    pa, pb = np.real_if_close(np.poly(a)), np.real_if_close(np.poly(b))
    scale = np.maximum(np.abs(pb), np.max(np.abs(pb)) * 1e-6)
    return bool(np.all(np.abs(pa - pb) <= rtol * scale))


def poles_match(actual: Any, expected: Any, rtol: float = 1e-3) -> bool:
    """Whether two pole sets are equal up to order, each pole within a relative tolerance.

    Poles that repeat (or nearly) are sensitive to rounding in K, so sets with repeated poles
    are compared through their characteristic polynomials instead.

    Examples
    --------
    >>> poles_match([-4.0, -1.0, -3.0, -2.0], [-1.0, -2.0, -3.0, -4.0])
    True
    >>> poles_match([-1.0, -2.0, -3.0, -4.1], [-1.0, -2.0, -3.0, -4.0])
    False
    """
    actual = np.asarray(actual, dtype=complex).ravel()
    expected = np.asarray(expected, dtype=complex).ravel()
    if actual.shape != expected.shape or not np.all(np.isfinite(actual)):
        return False
    gaps = np.abs(expected[:, None] - expected[None, :])
    np.fill_diagonal(gaps, np.inf)
    if expected.size > 1 and np.min(gaps) <= 1e-6 * max(1.0, np.max(np.abs(expected))):
        return _poly_close(actual, expected, rtol)
    distance = np.abs(expected[:, None] - actual[None, :])
    rows, cols = linear_sum_assignment(distance)
    tolerance = rtol * np.maximum(np.abs(expected[rows]), 1e-3)
    return bool(np.all(distance[rows, cols] <= tolerance))


#: The closed-loop matrices a check looks at, by the name its data gives them: from the model's
#: A, B, C (or the sampled Φ, Γ) and the student's gain K or observer gain L.
CLOSED_LOOPS: dict[str, Callable[[Mapping[str, NDArray]], NDArray]] = {
    "A - B K": lambda m: m["A"] - m["B"] @ m["K"],
    "A + B K": lambda m: m["A"] + m["B"] @ m["K"],
    "A - L C": lambda m: m["A"] - m["L"] @ m["C"],
    "A + L C": lambda m: m["A"] + m["L"] @ m["C"],
    "A - Cᵀ Lᵀ": lambda m: m["A"] - m["C"].T @ m["L"].T,
    "Phi - Gamma K": lambda m: m["Phi"] - m["Gamma"] @ m["K"],
    "Phi + Gamma K": lambda m: m["Phi"] + m["Gamma"] @ m["K"],
}


def closed_loop_poles(name: str, matrices: Mapping[str, NDArray]) -> NDArray:
    """The eigenvalues of the closed-loop matrix `name` (a key of :data:`CLOSED_LOOPS`).

    Raises
    ------
    ValueError
        For a name that is not one of them.
    """
    try:
        matrix = CLOSED_LOOPS[name]
    except KeyError:
        raise ValueError(
            f"unknown closed loop {name!r}; expected one of {list(CLOSED_LOOPS)}"
        ) from None
    return np.linalg.eigvals(matrix(matrices))
