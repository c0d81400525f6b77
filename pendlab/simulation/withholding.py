"""Withholding pendlab's simulation while a check grades a loop the student must build."""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator

__all__ = ["SimulationWithheld", "require_available", "withheld"]


class SimulationWithheld(RuntimeError):
    """pendlab's simulation functions are withheld: an exercise asks for the loop to be built."""


_withheld: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "pendlab_simulation_withheld", default=None
)


@contextlib.contextmanager
def withheld(message: str | None) -> Iterator[None]:
    """Withhold :func:`pendlab.simulate`, :func:`pendlab.simulate_many` and
    :func:`pendlab.region_of_attraction` for the duration of the block: each raises
    :class:`SimulationWithheld` with `message`.

    The exercises' checks use it while they call a function that the exercise asks the student
    to build with python-control or ``solve_ivp``. ``None`` withholds nothing. The grader's own
    runs (:mod:`pendlab.simulation.reference`) are never withheld.
    """
    token = _withheld.set(message if message is not None else _withheld.get())
    try:
        yield
    finally:
        _withheld.reset(token)


def require_available(name: str) -> None:
    """Raise :class:`SimulationWithheld` if `name` is withheld here."""
    message = _withheld.get()
    if message is not None:
        raise SimulationWithheld(f"pendlab.{name} is not available here: {message}")
