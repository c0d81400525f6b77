"""A memory cgroup per confined interpreter, where the machine gives the grader one to make.

``RLIMIT_AS`` bounds each process's address space, but not what a sandbox holds beyond it: the
sum over its processes (64 of them may each use the limit), the files in its ``/tmp`` and
``/dev/shm`` (tmpfs pages), shared memory after it is detached. A memory cgroup counts all of
it. Where the grader may make one, every confined interpreter
(a child started on its own, or a template with the children it forks, one at a time) starts in
a cgroup of its own, ``pendlab-<pid>-<n>``, held to the memory limit of its
:class:`~pendlab_grader.sandbox.limits.ResourceLimits`, and the kernel's OOM killer stops the
sandbox (the student's process first: a forked child asks to be chosen before its template)
rather than the machine.

:func:`detect` finds where, and says so in a sentence:

- **cgroup v2**: in the grader's own cgroup, or in its parent, if that cgroup delegates the
  memory controller (``memory`` in its ``cgroup.subtree_control``) and the grader may write to
  it; the limit is ``memory.max``, and ``memory.swap.max`` is 0;
- **cgroup v1**: in the grader's own cgroup of the memory controller's hierarchy, if the grader
  may write to it; the limit is ``memory.limit_in_bytes``, and ``memory.memsw.limit_in_bytes``
  the same where swap is accounted;
- **none**: each process is held to ``RLIMIT_AS`` alone, and what could outlive it (shared
  memory, ``memfd``) is refused by :mod:`pendlab_grader.sandbox.seccomp`.

A process enters its cgroup between fork and exec (:meth:`MemoryCgroup.enter`), so nothing it
starts runs outside; the cgroup is removed when the interpreter is closed, or, with what still
runs in it killed, when the grader exits. An empty one left by a grader that was killed is
removed by the next grader that makes its cgroups in the same place.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import itertools
import logging
import os
import signal
import time
from dataclasses import dataclass

__all__ = ["Accounting", "MemoryCgroup", "detect"]

#: Where :func:`detect` reads the grader's cgroups and mounts (tests point it elsewhere).
PROC_SELF = "/proc/self"

_names = itertools.count()
#: The cgroups this process made and has not removed yet.
_MADE: set[str] = set()
#: The directories this process has cleared of the cgroups of graders that are gone.
_SWEPT: set[str] = set()


@dataclass(frozen=True)
class Accounting:
    """How a sandbox's memory is held to its limit here: ``version`` 2, 1 or None (no cgroup),
    the directory its cgroups are made in, and why, in a sentence."""

    version: int | None
    parent: str
    reason: str

    def __str__(self) -> str:
        return self.reason


def _read(path: str) -> str:
    try:
        with open(path) as file:
            return file.read()
    except OSError:
        return ""


def _mounts(proc: str) -> list[tuple[str, str, str, set[str]]]:
    """(root, mount point, file system type, super options) of each mount in mountinfo."""
    mounts = []
    for line in _read(os.path.join(proc, "mountinfo")).splitlines():
        head, _, tail = line.partition(" - ")
        fields, rest = head.split(), tail.split()
        if len(fields) >= 5 and len(rest) >= 3:
            unescape = fields[4].replace("\\040", " ")
            mounts.append((fields[3], unescape, rest[0], set(rest[2].split(","))))
    return mounts


def _directory(mounts, path: str, kind: str, controller: str | None) -> tuple[str, str] | None:
    """Where the cgroup `path` of the hierarchy mounted as `kind` is in this file system, and
    that hierarchy's mount point."""
    for root, point, fstype, options in mounts:
        if fstype != kind or (controller and controller not in options):
            continue
        if path == root or path.startswith(root.rstrip("/") + "/"):
            return os.path.join(point, path[len(root) :].lstrip("/")).rstrip("/"), point
    return None


def _writable(directory: str) -> bool:
    return os.access(directory, os.W_OK | os.X_OK) and os.access(
        os.path.join(directory, "cgroup.procs"), os.W_OK
    )


def find(proc: str | None = None) -> Accounting:
    """Where this process may make memory cgroups, read from `proc` (``/proc/self``)."""
    proc = proc or PROC_SELF
    mounts = _mounts(proc)
    v2 = v1 = None
    for line in _read(os.path.join(proc, "cgroup")).splitlines():
        number, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        if number == "0" and controllers == "":
            v2 = _directory(mounts, path, "cgroup2", None)
        elif "memory" in controllers.split(","):
            v1 = _directory(mounts, path, "cgroup", "memory")
    why = []
    if v2 is not None:
        v2, point = v2
        # Its parent too, where the grader's own cgroup holds processes (the grader's): v2 lets
        # a cgroup either hold processes or share out controllers, not both (but the root).
        for directory in (v2, os.path.dirname(v2)) if v2 != point else (v2,):
            delegated = "memory" in _read(os.path.join(directory, "cgroup.subtree_control")).split()
            if delegated and _writable(directory):
                return Accounting(
                    2, directory, f"cgroup v2: each sandbox is a cgroup under {directory}"
                )
        why.append(
            f"cgroup v2 at {v2}, but neither it nor its parent delegates the memory controller "
            "to a cgroup the grader may make"
        )
    if v1 is not None:
        v1, _ = v1
        if _writable(v1):
            return Accounting(
                1, v1, f"cgroup v1: each sandbox is a cgroup of the memory controller under {v1}"
            )
        why.append(f"cgroup v1's memory controller at {v1}, which the grader may not write")
    if not why:
        why.append("no memory controller is mounted")
    return Accounting(
        None,
        "",
        "no memory cgroup (" + "; ".join(why) + "): each process of a sandbox is held to its "
        "address-space limit alone, and shared memory is refused",
    )


@functools.lru_cache(maxsize=1)
def detect() -> Accounting:
    """How this process's sandboxes are held to their memory limit (found once, then kept, and
    logged at level INFO)."""
    accounting = find()
    logging.getLogger(__name__).info("sandbox memory: %s", accounting)
    return accounting


class MemoryCgroup:
    """One confined interpreter's cgroup, held to a number of bytes."""

    def __init__(self, path: str, version: int):
        self.path = path
        self.version = version
        self._procs: int | None = None

    @classmethod
    def create(cls, limit_bytes: int, accounting: Accounting | None = None) -> MemoryCgroup | None:
        """A new cgroup held to `limit_bytes`, or None where none can be had (see the module).

        Raises
        ------
        OSError
            If the cgroup was made but its limit could not be set (it is removed again).
        """
        accounting = accounting or detect()
        if accounting.version is None:
            return None
        _sweep(accounting.parent)
        path = os.path.join(accounting.parent, f"pendlab-{os.getpid()}-{next(_names)}")
        os.mkdir(path)
        _MADE.add(path)
        group = cls(path, accounting.version)
        try:
            if group.version == 2:
                group._write("memory.max", limit_bytes)
                group._write("memory.swap.max", 0, optional=True)
            else:
                group._write("memory.limit_in_bytes", limit_bytes)
                group._write("memory.memsw.limit_in_bytes", limit_bytes, optional=True)
            group._procs = os.open(os.path.join(path, "cgroup.procs"), os.O_WRONLY | os.O_CLOEXEC)
        except OSError:
            group.remove()
            raise
        return group

    def _write(self, name: str, value: int, optional: bool = False) -> None:
        path = os.path.join(self.path, name)
        if optional and not os.path.exists(path):
            return
        try:
            with open(path, "w") as file:
                file.write(str(value))
        except OSError:
            if not optional:
                raise

    def enter(self) -> None:
        """Move the calling process into the cgroup: called in a child between fork and exec
        (pid 0 is the writer), it touches no path and allocates nothing."""
        if self._procs is not None:
            os.write(self._procs, b"0")

    def started(self) -> None:
        """The interpreter has started inside: the grader needs no way in any more."""
        if self._procs is not None:
            os.close(self._procs)
            self._procs = None

    def oom_kills(self) -> int:
        """How many of its processes the kernel has killed for memory so far."""
        name = "memory.events" if self.version == 2 else "memory.oom_control"
        for line in _read(os.path.join(self.path, name)).splitlines():
            key, _, value = line.partition(" ")
            if key == "oom_kill":
                return int(value)
        return 0

    def remove(self) -> None:
        """Remove the cgroup once its processes are gone (they were killed: give them a moment,
        then leave it to the grader's exit)."""
        self.started()
        _rmdir(self.path, attempts=50)


def _rmdir(path: str, attempts: int) -> None:
    for _ in range(attempts):
        try:
            os.rmdir(path)
        except FileNotFoundError:
            pass
        except OSError:
            time.sleep(0.02)
            continue
        _MADE.discard(path)
        return


def _sweep(parent: str) -> None:
    """Remove the empty cgroups that graders no longer running left in `parent`."""
    if parent in _SWEPT:
        return
    _SWEPT.add(parent)
    with contextlib.suppress(OSError):
        for name in os.listdir(parent):
            _, _, rest = name.partition("pendlab-")
            pid = rest.partition("-")[0]
            if not name.startswith("pendlab-") or not pid.isdigit() or int(pid) == os.getpid():
                continue
            if not os.path.exists(f"/proc/{pid}"):
                with contextlib.suppress(OSError):
                    os.rmdir(os.path.join(parent, name))  # refused unless it is empty


@atexit.register
def _remove_made() -> None:
    """At exit, kill what still runs in this process's cgroups (it would die with the grader
    in a moment) and remove them; a forked copy of this process leaves its parent's alone."""
    mine = [p for p in _MADE if os.path.basename(p).startswith(f"pendlab-{os.getpid()}-")]
    for path in mine:
        for pid in _read(os.path.join(path, "cgroup.procs")).split():
            with contextlib.suppress(OSError):
                os.kill(int(pid), signal.SIGKILL)
    for path in mine:
        _rmdir(path, attempts=25)
