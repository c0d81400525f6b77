"""What the grader's own versions of the graded functions share, in every assignment's slice.

Each slice's ``answers`` module defines the grader's version of its graded functions with
:func:`answer`: called as it is, a version refuses; the grader runs the undecorated function
(``__wrapped__``) for a check's call (:func:`pendlab_grader.reference.served`), and a run served
for a call of the student's ends at that call's deadline (:class:`OutOfTime`). The loops here
stop as the course's loops stop (:data:`STOPS`).
"""

from __future__ import annotations

import contextvars
import dataclasses
import functools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from pendlab.model import OUTPUT_MATRIX, linear_matrices
from pendlab.params import as_params
from pendlab.simulation.reference import FOLLOW_SWINGS, Stops, reference_run

__all__ = [
    "STOPS",
    "SWINGS",
    "OutOfTime",
    "ReferenceUnavailable",
    "answer",
    "as_gain",
    "as_state",
    "until_fall",
    "upright",
]

#: The ``time.monotonic()`` by which the call that asked for a run must end
#: (:func:`pendlab_grader.reference.served`).
_deadline: contextvars.ContextVar[float] = contextvars.ContextVar(
    "pendlab_reference_deadline", default=math.inf
)


class ReferenceUnavailable(RuntimeError):
    """The grader's version of a function was called as it is, not run for a check's call."""


def answer(name: str) -> Callable[[Callable], Callable]:
    """Mark the decorated function as the grader's version of the graded function `name`.

    Called, it refuses with :class:`ReferenceUnavailable`, so that it cannot stand in for an
    answer: the grader itself calls the undecorated function, ``__wrapped__``.
    """

    def wrap(function: Callable) -> Callable:
        @functools.wraps(function)
        def guarded(*args: Any, **kwargs: Any) -> Any:
            raise ReferenceUnavailable(
                f"this is the grader's version of `{name}`, used only while another of "
                "your functions is graded — write your own"
            )

        return guarded

    return wrap


class OutOfTime(TimeoutError):
    """A run of the grader's version outlasted the call of the student's that asked for it."""


@dataclasses.dataclass(frozen=True)
class _TimedStops(Stops):
    """:class:`~pendlab.simulation.stops.Stops` that also end a run served for a call, at
    that call's deadline: the student chooses the horizon and the gain, which may make a run
    arbitrarily long."""

    def reached(self, x):
        _in_time()
        return super().reached(x)


def _in_time() -> None:
    if time.monotonic() >= _deadline.get():
        raise OutOfTime("the grader's version ran out of the time of the call that asked for it")


#: When the grader's loops stop: the rod falls, or the run diverges (or a served run is out of
#: time).
STOPS = _TimedStops()
#: The open-loop rod followed through its swings (or until a served run is out of time).
SWINGS = _TimedStops(fall=FOLLOW_SWINGS.fall, r_max=FOLLOW_SWINGS.r_max)


def upright(p):
    """(A, B, C) of the upright linearisation of parameters `p`."""
    A, B = linear_matrices(as_params(p), "upright")
    return A, B, OUTPUT_MATRIX.copy()


def as_gain(K) -> np.ndarray:
    """A gain as the (1, 4) row the loops use."""
    return np.asarray(K, dtype=float).reshape(1, 4)


def until_fall(p, K, x0, t, *, u_max=None, atol):
    """The grader's loop u = sat(−K x) at the times t (RK45, rtol = 1e-8), stopped where the rod
    falls: a lost rod is not followed, so fewer columns come back."""
    run = reference_run(
        p, x0, t, K=K, u_max=u_max, stops=STOPS, method="RK45", rtol=1e-8, atol=atol
    )
    return run.x, run.u


def as_state(x) -> np.ndarray:
    """A state as four floats."""
    return np.array(x, dtype=float).reshape(4)
