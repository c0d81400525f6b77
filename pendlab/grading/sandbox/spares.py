"""Children started ahead of time, so that a sandbox does not wait for an interpreter to start."""

from __future__ import annotations

import atexit
import contextlib

from .confine import confinement_requested
from .errors import SandboxUnavailable
from .limits import ResourceLimits
from .process import ChildProcess

__all__ = ["prelaunch"]

#: Children started ahead of time, by (limits, confine); each serves one sandbox.
_SPARES: dict[tuple[ResourceLimits, bool], ChildProcess] = {}


def prelaunch(limits: ResourceLimits | None = None, confine: bool | None = None) -> None:
    """Start a child interpreter now, for the next :class:`Sandbox` with these limits.

    An interpreter takes a second or two to start; starting it while the grader does other
    work hides that time. The spare is confined exactly as any child, holds no student code
    until a sandbox takes it, and is stopped when this process exits.
    """
    limits = limits or ResourceLimits()
    confine = confinement_requested(confine)
    key = (limits, confine)
    spare = _SPARES.get(key)
    if spare is not None and spare.process.poll() is None:
        return
    # If it cannot start, the sandbox that needs it will say why.
    with contextlib.suppress(SandboxUnavailable):
        _SPARES[key] = ChildProcess.launch(limits, confine)


def _take_spare(limits: ResourceLimits, confine: bool) -> ChildProcess | None:
    spare = _SPARES.pop((limits, confine), None)
    if spare is not None and spare.process.poll() is not None:
        spare.close()
        return None
    return spare


@atexit.register
def _close_spares() -> None:
    while _SPARES:
        _, spare = _SPARES.popitem()
        spare.close()
