"""Physical parameters of the cart–pendulum and the lecture's three presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from numbers import Real

__all__ = ["GRAVITY", "PRESETS", "Params", "as_params"]

#: The gravitational acceleration of every preset and parameter set the course uses [m/s²].
GRAVITY = 9.8


@dataclass(frozen=True)
class Params:
    """Parameters of the cart–pendulum, in SI units.

    Parameters
    ----------
    M : float
        Mass of the cart [kg], > 0.
    m : float
        Mass of the pendulum rod [kg], > 0.
    l : float
        Distance from the pivot to the rod's centre of mass [m], > 0; the rod is 2l long.
    g : float, default 9.8
        Gravitational acceleration [m/s²], > 0.
    b : float, default 0.0
        Viscous friction coefficient of the cart [kg/s], >= 0.

    Raises
    ------
    ValueError
        If a field is not a real number, not finite, or out of its range; the message names the
        field and the value.

    Examples
    --------
    >>> Params(M=0.5, m=0.2, l=1.0)
    Params(M=0.5, m=0.2, l=1.0, g=9.8, b=0.0)
    """

    M: float
    m: float
    l: float
    g: float = GRAVITY
    b: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, Real):
                raise ValueError(
                    f"Params.{field.name} must be a real number, got {value!r} "
                    f"of type {type(value).__name__}"
                )
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"Params.{field.name} must be finite, got {value!r}")
            if field.name == "b":
                if value < 0:
                    raise ValueError(f"Params.b (friction) must be >= 0, got {value!r}")
            elif value <= 0:
                raise ValueError(f"Params.{field.name} must be > 0, got {value!r}")
            # Store plain floats so that numpy scalars and ints compare and print alike.
            object.__setattr__(self, field.name, value)


#: The lecture's parameter configurations: A without friction, B with friction, C with
#: friction and a heavy rod. Any of them may be used for each exercise.
PRESETS: dict[str, Params] = {
    "A": Params(M=0.5, m=0.2, l=1.0, g=GRAVITY, b=0.0),
    "B": Params(M=0.5, m=0.2, l=1.0, g=GRAVITY, b=10.0),
    "C": Params(M=0.5, m=10.0, l=1.0, g=GRAVITY, b=10.0),
}


def as_params(p: Params | str) -> Params:
    """Return `p` as a :class:`Params`, looking a preset name ("A", "B", "C") up in `PRESETS`.

    Raises
    ------
    ValueError
        For an unknown preset name.
    TypeError
        For anything that is neither a `Params` nor a string.
    """
    if isinstance(p, Params):
        return p
    if isinstance(p, str):
        try:
            return PRESETS[p.upper()]
        except KeyError:
            names = ", ".join(repr(name) for name in PRESETS)
            raise ValueError(f"unknown preset {p!r}; expected one of {names}") from None
    raise TypeError(
        f"expected a pendlab.Params or a preset name ('A', 'B', 'C'), got {type(p).__name__}"
    )
