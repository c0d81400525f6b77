"""What the child is held to, and how long the parent waits for it.

:class:`ResourceLimits` are set on the child before it runs anything (``setrlimit`` and the size
of its ``/tmp``); a child started ahead of time serves a sandbox only if it was started with the
same ones. :class:`Timeouts` are the parent's alone: wall-clock seconds it waits for an answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from numbers import Integral, Real

__all__ = ["ResourceLimits", "Timeouts"]


@dataclass(frozen=True)
class ResourceLimits:
    """The resources the child may use; every field is a positive whole number.

    Parameters
    ----------
    cpu_seconds : int, default 300
        CPU time of the child's process, in seconds (``RLIMIT_CPU``).
    memory_bytes : int, default 3 GiB
        Address space of each of its processes, in bytes (``RLIMIT_AS``); and, confined where
        a memory cgroup can be had, all the memory the child holds together — its processes
        and the files in its ``/tmp`` and ``/dev/shm`` — with the template it was forked from,
        if any (:mod:`pendlab_grader.sandbox.cgroup`).
    file_bytes : int, default 32 MiB
        Size of any file it writes, in bytes (``RLIMIT_FSIZE``).
    processes : int, default 64
        Processes it may run at once (``RLIMIT_NPROC``, inside its own user namespace or as a
        uid of its own; not applied unconfined).
    open_files : int, default 256
        Files it may hold open (``RLIMIT_NOFILE``).
    tmpfs_bytes : int, default 256 MiB
        Size of its private ``/tmp``, in bytes (confined only).

    Raises
    ------
    ValueError
        If a field is not a positive whole number; the message names the field and the value.
    """

    cpu_seconds: int = 300
    memory_bytes: int = 3 * 1024**3
    file_bytes: int = 32 * 1024**2
    processes: int = 64
    open_files: int = 256
    tmpfs_bytes: int = 256 * 1024**2

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, Integral) or value <= 0:
                raise ValueError(
                    f"ResourceLimits.{field.name} must be a positive whole number, got {value!r}"
                )
            object.__setattr__(self, field.name, int(value))


@dataclass(frozen=True)
class Timeouts:
    """How long the parent waits for the child, in seconds; every field is positive and finite.

    Parameters
    ----------
    startup_timeout : float, default 60
        For a new child to report that it is ready.
    cell_timeout : float, default 60
        For one answer cell to run.
    call_timeout : float, default 30
        For one call of a student's function.
    check_timeout : float, default 120
        For all the calls of one check together; a call never waits beyond what is left of it.
    notebook_timeout : float, default 300
        For everything one notebook asks of its children together, from its first cell on: its
        cells, the cells run again after a crash and every check's calls. A cell or call is
        stopped when it is used up, and nothing after it runs. The course's solutions take
        under 20 s of it each, on a busy machine; the default bounds what a submission whose
        cells crash and sleep in turn costs a batch worker.

    Raises
    ------
    ValueError
        If a field is not a positive, finite number; the message names the field and the value.
    """

    startup_timeout: float = 60.0
    cell_timeout: float = 60.0
    call_timeout: float = 30.0
    check_timeout: float = 120.0
    notebook_timeout: float = 300.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, Real):
                raise ValueError(
                    f"Timeouts.{field.name} must be a number of seconds, got {value!r}"
                )
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"Timeouts.{field.name} must be positive and finite, got {value!r}"
                )
            # Store plain floats so that ints and numpy scalars compare and print alike.
            object.__setattr__(self, field.name, float(value))
