"""The course's design constants: what the lecture's exercises and the book design with.

The lecture's exercise 2 places the closed-loop poles at {−1, −2, −3, −4} and minimises
J = ∫ (xᵀQx + uᵀRu) dt with Q = I₄, R = 1; the observers of exercises 5 and 6 are placed at
{−5, −6, −7, −8}, faster than the controller; exercise 8 balances with Q = diag(10, 1, 10, 1).
The chapters, the notebooks' tasks and the grader all speak of these; they are defined here, once.

Examples
--------
>>> CONTROLLER_POLES, OBSERVER_POLES
((-1.0, -2.0, -3.0, -4.0), (-5.0, -6.0, -7.0, -8.0))
>>> lqr_weights()
(array([[1., 0., 0., 0.],
       [0., 1., 0., 0.],
       [0., 0., 1., 0.],
       [0., 0., 0., 1.]]), 1.0)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BALANCING_WEIGHTS",
    "CONTROLLER_POLES",
    "LQR_INPUT_WEIGHT",
    "OBSERVER_POLES",
    "lqr_weights",
]

#: The closed-loop poles of exercise 2(a), eig(A − BK).
CONTROLLER_POLES: tuple[float, ...] = (-1.0, -2.0, -3.0, -4.0)
#: The observer poles of exercises 5 and 6, eig(A − LC): to the left of every controller pole.
OBSERVER_POLES: tuple[float, ...] = (-5.0, -6.0, -7.0, -8.0)
#: R of exercise 2(b), a number: the input u is a scalar.
LQR_INPUT_WEIGHT = 1.0
#: The diagonal of Q of exercise 8's balancing gain, discrete LQR at 100 Hz with R = 1.
BALANCING_WEIGHTS: tuple[float, ...] = (10.0, 1.0, 10.0, 1.0)


def lqr_weights() -> tuple[NDArray[np.float64], float]:
    """Q = I₄ and R = 1 of exercise 2(b), the LQR weights: a new array each call."""
    return np.eye(4), LQR_INPUT_WEIGHT
