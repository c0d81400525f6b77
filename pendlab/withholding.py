"""Withholding parts of pendlab while a check grades what the student must write themselves.

An exercise that asks for a loop to be built withholds pendlab's simulation while that function
is graded; one that asks for a quantity pendlab also computes (an observer gain, the rod's
energy) withholds that helper. The grader's own runs (:mod:`pendlab.simulation.reference`) are
never withheld.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Mapping

__all__ = ["SIMULATION", "SimulationWithheld", "Withheld", "require_available", "withheld"]


class Withheld(RuntimeError):
    """A part of pendlab is withheld here: the exercise asks for it to be written."""


class SimulationWithheld(Withheld):
    """pendlab's simulation functions are withheld: an exercise asks for the loop to be built."""


_withheld: contextvars.ContextVar[str | Mapping[str, str] | None] = contextvars.ContextVar(
    "pendlab_withheld", default=None
)


#: The key of a rules mapping that withholds pendlab's simulation (every function that calls
#: :func:`require_available` without ``helper``).
SIMULATION = "simulation"


@contextlib.contextmanager
def withheld(rules: str | Mapping[str, str] | None) -> Iterator[None]:
    """Withhold parts of pendlab for the duration of the block.

    Parameters
    ----------
    rules : str or mapping of str to str or None
        A message: :func:`pendlab.simulate`, :func:`pendlab.simulate_many`,
        :func:`pendlab.region_of_attraction` (and the grader's reference swing-up) each raise
        :class:`SimulationWithheld` with it. A mapping: the key :data:`SIMULATION` withholds the
        simulation so, and each helper's public name (``"observer.luenberger_gain"``,
        ``"energy"``) withholds that helper, which raises :class:`Withheld` with its message;
        an empty mapping withholds nothing, whatever an outer block withholds (the grader's
        own versions run so). ``None`` withholds nothing new.

    Raises
    ------
    TypeError
        If `rules` is none of these.
    """
    if rules is not None and not isinstance(rules, str | Mapping):
        raise TypeError(
            f"rules must be a message, a mapping of names to messages or None, got {rules!r}"
        )
    if isinstance(rules, Mapping) and not all(
        isinstance(k, str) and isinstance(v, str) for k, v in rules.items()
    ):
        raise TypeError(f"rules must map public names to messages, got {dict(rules)!r}")
    token = _withheld.set(rules if rules is not None else _withheld.get())
    try:
        yield
    finally:
        _withheld.reset(token)


def require_available(name: str, *, helper: bool = False) -> None:
    """Raise if `name`, a function's public name without ``pendlab.``, is withheld here.

    A simulation function (the default) raises :class:`SimulationWithheld` while the simulation
    is withheld; a `helper` raises :class:`Withheld` only where the rules name it.
    """
    rules = _withheld.get()
    if rules is None:
        return
    if isinstance(rules, str):
        rules = {SIMULATION: rules}
    message = rules.get(name if helper else SIMULATION)
    if message is None:
        return
    error = Withheld if helper else SimulationWithheld
    raise error(f"pendlab.{name} is not available here: {message}")
