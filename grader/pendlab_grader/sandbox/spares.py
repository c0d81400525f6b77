"""Children started ahead of time, so that a sandbox does not wait for an interpreter to start.

An interpreter takes a second or two to start (mostly importing ``control``); starting it while
the grader does other work hides that time. :class:`Spares` holds such children for whoever
grades, who closes it when done: a spare is confined exactly as any child and holds no student
code until a :class:`~pendlab_grader.sandbox.parent.Sandbox` takes it.
"""

from __future__ import annotations

import contextlib

from .confine import confinement_requested
from .errors import SandboxUnavailable
from .limits import ResourceLimits
from .process import ChildProcess

__all__ = ["Spares"]


class Spares:
    """At most one child started ahead of time for each (resource limits, confinement).

    Each spare serves one sandbox: :meth:`take` hands it over, and the sandbox closes it with
    itself. What is still held when :meth:`close` is called (or the ``with`` block ends) is
    stopped then; the object can start new spares afterwards.

    Examples
    --------
    >>> with Spares() as spares:   # doctest: +SKIP
    ...     spares.prelaunch()
    ...     with Sandbox(["x = 1"], spares=spares) as box:
    ...         box.namespace()["x"]
    1
    """

    def __init__(self) -> None:
        self._children: dict[tuple[ResourceLimits, bool], ChildProcess] = {}

    def __enter__(self) -> Spares:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __len__(self) -> int:
        return len(self._children)

    def prelaunch(self, limits: ResourceLimits | None = None, confine: bool | None = None) -> None:
        """Start a child now for the next sandbox with these `limits` and confinement.

        Nothing happens if a live one is held already. If the child cannot start, nothing is
        held: the sandbox that needs a child will start its own and say why it cannot.
        """
        limits = limits or ResourceLimits()
        key = (limits, confinement_requested(confine))
        spare = self._children.get(key)
        if spare is not None:
            if spare.alive():
                return
            del self._children[key]
            spare.close()
        with contextlib.suppress(SandboxUnavailable):
            self._children[key] = ChildProcess.launch(*key)

    def peek(self, limits: ResourceLimits, confine: bool) -> ChildProcess | None:
        """The spare held for `limits` and `confine`, left in place; None if there is none."""
        return self._children.get((limits, confine))

    def take(self, limits: ResourceLimits, confine: bool) -> ChildProcess | None:
        """Hand over the live spare started with `limits` and `confine`, or None.

        The caller owns what it receives, and closes it. A spare that has died meanwhile is
        closed here and not handed over.
        """
        spare = self._children.pop((limits, confine), None)
        if spare is not None and not spare.alive():
            spare.close()
            return None
        return spare

    def done(self) -> None:
        """One notebook is graded: a spare still held was started for other limits, and no one
        will take it, so it is stopped (:meth:`close`)."""
        self.close()

    def close(self) -> None:
        """Stop every spare still held, and remove its files."""
        while self._children:
            _, spare = self._children.popitem()
            spare.close()
