"""The control law u = law(t, x) and the Saturation block, as the simulations use them."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..feedback import as_gain

__all__ = ["ControlLaw", "ControllerError", "ZeroOrderHold", "clip", "one_force"]


class ControllerError(RuntimeError):
    """An exception raised inside a user's controller, with the simulated time it happened at.

    The original exception is chained as ``__cause__``; the attribute ``t`` holds the time [s].
    """

    def __init__(self, message: str, t: float):
        super().__init__(message)
        self.t = t


def one_force(value, where: str, who: str = "the controller") -> float:
    """A controller's answer as one finite float, or a :class:`ValueError` that says what
    `who` returned `where` (e.g. ``"at t = 0.2 s"``) and what was expected.

    Examples
    --------
    >>> one_force([1.5], "at t = 0 s")
    1.5
    """
    if type(value) is float and math.isfinite(value):
        return value
    if value is None:
        raise ValueError(f"{who} returned None {where} — did it forget a `return`?")
    try:
        if isinstance(value, str | bytes):
            raise TypeError
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{who} must return one force (a number), got the {type(value).__name__} "
            f"{value!r:.60} {where}"
        ) from None
    if array.size != 1:
        raise ValueError(
            f"{who} must return one force (a number), got an array of shape {array.shape} {where}"
        )
    force = array.item()
    if not math.isfinite(force):
        raise ValueError(f"{who} returned the non-finite force {force!r} {where}")
    return force


def clip(u, limit: float):
    """The Saturation block: u clipped to [−limit, limit] (``math.inf`` for none).

    A float stays a float, for the right-hand sides' plain-float path; an array is clipped
    elementwise.
    """
    if type(u) is not float:
        return np.clip(u, -limit, limit)
    if u > limit:
        return limit
    if u < -limit:
        return -limit
    return u


@dataclass(frozen=True, eq=False)
class ControlLaw:
    """u = law(t, x): state feedback u = −K x, or any function of time and state.

    Build it with :meth:`from_arguments`. ``gain`` is the row K of u = −K x (zeros for no
    force), or None for a function. ``force(t, x)`` is the commanded force for the state (or
    estimate) given as its rows x = (r, v, φ, ω): plain floats give one float, arrays (a batch
    as columns) an array, as the right-hand sides of :mod:`~pendlab.simulation.loop` use it.

    Examples
    --------
    >>> import numpy as np
    >>> law = ControlLaw.from_arguments([1.0, 2.0, 30.0, 4.0], None)
    >>> law(0.0, np.array([0.0, 0.0, 0.1, 0.0]))
    -3.0
    >>> ControlLaw.from_arguments(None, lambda t, x: 0.5 * t)(2.0, np.zeros(4))
    1.0
    """

    gain: NDArray[np.float64] | None
    function: Callable | None = None

    @classmethod
    def from_arguments(cls, K: ArrayLike | None, controller: Callable | None) -> ControlLaw:
        """The law of :func:`pendlab.simulate`'s ``K`` or ``controller`` (neither: no force).

        Raises
        ------
        ValueError
            If both are given, or K is not a gain.
        TypeError
            If `controller` is not callable.
        """
        if K is not None and controller is not None:
            raise ValueError("give either K (u = -K x) or controller(t, x) -> u, not both")
        if K is not None:
            return cls(gain=as_gain(K).ravel())
        if controller is not None:
            if not callable(controller):
                raise TypeError(
                    f"controller must be callable as controller(t, x) -> u, got "
                    f"{type(controller).__name__}"
                )
            return cls(gain=None, function=controller)
        return cls(gain=np.zeros(4))

    def __post_init__(self):
        object.__setattr__(self, "force", self._gained() if self.gain is not None else self._asked)

    def _gained(self):
        # The gain's entries as plain floats, or as per-column arrays for a batch whose runs
        # have gains of their own; bound once, since the right-hand sides call this the most.
        k0, k1, k2, k3 = self.gain.tolist() if self.gain.ndim == 1 else list(self.gain)

        def force(t, x):
            """u = −K x for the rows x = (r, v, φ, ω): the one place it is written."""
            return -(k0 * x[0] + k1 * x[1] + k2 * x[2] + k3 * x[3])

        return force

    def _asked(self, t, x):
        if type(x[0]) is float:
            return one_force(
                self._function_at(t, np.array(x)), f"at t = {t:.6g} s", "controller(t, x)"
            )
        return self.batch(t, np.array(x))

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        """The commanded force at time t and state (or estimate) x, one float."""
        return self.force(t, np.asarray(x, dtype=float).tolist())

    def along(self, t: NDArray[np.float64], X: NDArray[np.float64]) -> NDArray[np.float64]:
        """The commanded forces along a recorded run: X of shape (4, T) at the times t."""
        if self.gain is not None:
            return self.force(t, X)
        return np.array([self(time, x) for time, x in zip(t, X.T, strict=True)])

    def batch(self, t: float, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """The forces for a batch of states as columns of X, (4, n): a vectorised function
        ``controller(t, X)`` returns n forces (or one for all)."""
        if self.gain is not None:
            return self.force(t, X)
        u = np.asarray(self._function_at(t, X), dtype=float)
        if u.shape not in ((), (X.shape[1],)):
            raise ValueError(
                f"for a batch, controller(t, X) with X of shape {X.shape} must return "
                f"shape ({X.shape[1]},), got {u.shape}"
            )
        return np.broadcast_to(u, (X.shape[1],))

    def _function_at(self, t: float, x: NDArray[np.float64]):
        """The function's answer at (t, x), on a copy of x; its exceptions as ControllerError."""
        try:
            return self.function(t, x.copy())
        except Exception as err:
            raise ControllerError(
                f"the controller raised {type(err).__name__} at t = {t:.6g} s: {err}", t
            ) from err


class ZeroOrderHold:
    """The digital loop's hold: each force asked at a sample is applied over one sample period,
    `delay` samples late (a force from before the first sample is 0), plus any actuator noise,
    through the Saturation block.

    Examples
    --------
    >>> hold = ZeroOrderHold(delay=1, limit=2.0)
    >>> [hold.apply(force) for force in (5.0, -1.0, 0.5)]
    [0.0, 2.0, -1.0]
    """

    def __init__(self, delay: int = 0, limit: float = math.inf):
        self.pending = [0.0] * int(delay)
        self.limit = limit

    def apply(self, asked: float, noise: float = 0.0) -> float:
        """The force held over the period that begins with the sample that asked `asked`."""
        self.pending.append(asked)
        return clip(self.pending.pop(0) + noise, self.limit)
