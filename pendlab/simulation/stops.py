"""When a run stops before its last time: the one stop condition of every simulation."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import criteria

__all__ = ["FOLLOW_SWINGS", "Stops"]


@dataclass(frozen=True)
class Stops:
    """When a run stops before its last time.

    ``fall`` (default True)
        Stop when the rod falls, ``|φ|`` = :data:`pendlab.criteria.FALL_ANGLE`: outcome "fell".
    ``r_max`` (default 100.0), ``v_max`` and ``omega_max`` (default no limit)
        Stop when the state leaves the bounded region ``|r|`` < r_max [m], ``|v|`` < v_max
        [m/s], ``|ω|`` < omega_max [rad/s], or is not finite: outcome "diverged".
        :func:`pendlab.simulate`'s bounded region is ``Stops(fall=False, r_max=…, v_max=…,
        omega_max=…)``.

    A state is given as its rows (r, v, φ, ω, …): plain floats for one run, or arrays for a
    batch of runs as columns, for which :meth:`kept` answers column by column.
    """

    fall: bool = True
    r_max: float = 100.0
    v_max: float = math.inf
    omega_max: float = math.inf

    def kept(self, x):
        """(inside, standing): whether x is in the bounded region and finite, and whether the
        rod has not fallen (always True without ``fall``); bools, or masks for array rows."""
        r, v, phi, w = x[0], x[1], x[2], x[3]
        # NaN compares False, so a state that is not finite is outside.
        inside = (
            (abs(r) < self.r_max)
            & (abs(v) < self.v_max)
            & (abs(phi) < math.inf)
            & (abs(w) < self.omega_max)
        )
        if not self.fall:
            return inside, True
        return inside, abs(phi) < criteria.FALL_ANGLE

    def reached(self, x) -> str | None:
        """The condition one state x (floats r, v, φ, ω, …) has reached: "fell", "diverged" or
        None."""
        inside, standing = self.kept(x)
        if not inside:
            return "diverged"
        if not standing:
            return "fell"
        return None

    def margin(self, x) -> float:
        """A quantity that is positive while x is inside and standing and crosses zero where it
        stops (how far to the nearer limit of ``|r|`` and, with ``fall``, of ``|φ|``): a run
        locates its stop at the zero."""
        room = self.r_max - abs(x[0])
        if self.fall:
            room = min(room, criteria.FALL_ANGLE - abs(x[2]))
        return room

    def violation(self, x) -> str | None:
        """What is wrong with x in words, or None while the run may go on."""
        condition = self.reached(x)
        if condition is None:
            return None
        if condition == "fell":
            return f"the rod fell: |phi| = {abs(x[2]):.4g} rad"
        for name, value, limit, unit in (
            ("r", x[0], self.r_max, "m"),
            ("v", x[1], self.v_max, "m/s"),
            ("phi", x[2], math.inf, "rad"),
            ("omega", x[3], self.omega_max, "rad/s"),
        ):
            if not math.isfinite(value):
                return f"{name} = {value} is not finite"
            if abs(value) >= limit:
                return f"|{name}| = {abs(value):.4g} {unit} exceeds {name}_max = {limit:.4g}"
        return "the state is not finite"  # pragma: no cover - one of the above holds


#: Follow the open-loop rod through its swings: only running away stops it.
FOLLOW_SWINGS = Stops(fall=False)
