"""Children forked from a confined template, so that a grader pays an interpreter's start once.

A child takes seconds to start, nearly all of it importing python-control, SciPy and
matplotlib; a batch worker that grades hundreds of notebooks would pay that for every one. A
:class:`Template` is one interpreter started exactly as a child is (bubblewrap, its own uid as
root, the same resource limits), which imports the course and then runs no code but its own:
asked to, it forks, and the fork becomes a fresh child for one sandbox, with its own channel to
the grader and its own standard error (passed over a Unix socket with ``SCM_RIGHTS``). The fork
starts with every module imported and nothing of any student.

One child at a time: before the next fork the template kills every process in its PID
namespace but itself (``kill(-1, SIGKILL)``, as a subreaper that reaps them all) and removes
from ``/tmp`` and ``/dev/shm``, the only places a child can write, everything that was not there
when bubblewrap started the template; of what was, it removes any extended attribute that was
not and sets the times to now. So nothing one submission started or wrote is there for the
next; if anything is left, the template exits rather than fork over it. What the kernel keeps
beyond the file system for a namespace, a uid or a session — System V and POSIX IPC objects,
keyrings — the children share with their template, and cannot make: the seccomp filter
(:mod:`pendlab_grader.sandbox.seccomp`) refuses them, in the template and every fork.

The template and the children it forks share one memory cgroup, where one can be had
(:mod:`pendlab_grader.sandbox.cgroup`), held to the memory limit: all a child holds counts, and
a fork asks the OOM killer to choose its own processes before the template.

The template is not dumpable, so a child of the same uid can neither trace it nor read or
write its memory through ``/proc``; a child that kills it kills the whole namespace, itself
included, and the grader starts a new template. A template serves :data:`FORKS_PER_TEMPLATE`
children, then retires, so that its CPU-time limit is never reached.

A template runs only inside bubblewrap's PID namespace (``kill(-1)`` anywhere else would reach
the grader's own processes): it checks that its namespace's init is bwrap before it serves, and
:class:`Forkserver` hands out forks only of confined children (unconfined, it starts each child
as :class:`~pendlab_grader.sandbox.spares.Spares` does).
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time

from . import confine as confinement
from .cgroup import MemoryCgroup
from .errors import SandboxUnavailable
from .limits import ResourceLimits
from .process import ChildDied, ChildProcess, confined_command
from .spares import Spares

__all__ = ["FORKS_PER_TEMPLATE", "ForkedChild", "Forkserver", "Template", "template_main"]

#: Children one template forks before it retires (its own CPU time accumulates, a little each).
FORKS_PER_TEMPLATE = 200
#: Seconds the grader waits for the template to answer (a fork or a reset takes milliseconds).
_ANSWER_TIMEOUT = 20.0

_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); "
    "from pendlab_grader.sandbox.forkserver import template_main; "
    "template_main(sys.argv[2], int(sys.argv[3]))"
)

_PR_SET_DUMPABLE = 4
_PR_SET_CHILD_SUBREAPER = 36


# the template's side (runs confined; no student code ever runs in it)


def _prctl(option: int, value: int) -> None:
    import ctypes

    if ctypes.CDLL(None, use_errno=True).prctl(option, value, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), f"prctl({option}) failed")


def _inside_bwrap() -> bool:
    try:
        with open("/proc/1/cmdline", "rb") as file:
            init = file.read().split(b"\0")[0]
    except OSError:
        return False
    return os.path.basename(init) == b"bwrap" and os.getpid() != 1


def _remove(path: str) -> None:
    """Remove `path` and all below it, whatever modes a child left on it (errors are left)."""
    if os.path.islink(path) or not os.path.isdir(path):
        os.unlink(path)
        return
    os.chmod(path, 0o700)
    for root, directories, _ in os.walk(path):  # top-down: each made enterable before entered
        for name in directories:
            inner = os.path.join(root, name)
            if not os.path.islink(inner):
                with contextlib.suppress(OSError):
                    os.chmod(inner, 0o700)
    for root, directories, files in os.walk(path, topdown=False):
        for name in files:
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(root, name))
        for name in directories:
            inner = os.path.join(root, name)
            with contextlib.suppress(OSError):
                (os.unlink if os.path.islink(inner) else os.rmdir)(inner)
    os.rmdir(path)


#: Where a child can write, its private /tmp and (as an ordinary user) /dev/shm.
_WRITABLE = ("/tmp", "/dev/shm")


def _attributes(path: str) -> tuple[str, ...]:
    try:
        return tuple(sorted(os.listxattr(path, follow_symlinks=False)))
    except OSError:
        return ()


def _tree(roots: tuple[str, ...] = _WRITABLE) -> dict[str, tuple[int, tuple[str, ...]]]:
    """Every path in `roots` and under them on their own file systems, with its type, mode and
    extended attributes' names (bubblewrap's read-only binds of the grader's environment, which
    may lie under /tmp, are not entered)."""
    paths: dict[str, tuple[int, tuple[str, ...]]] = {}
    for root in roots:
        try:
            status = os.lstat(root)
        except OSError:
            continue
        device = status.st_dev
        paths[root] = (status.st_mode, _attributes(root))
        for directory, directories, files in os.walk(root):
            inside = []
            for name in directories + files:
                path = os.path.join(directory, name)
                with contextlib.suppress(OSError):
                    status = os.lstat(path)
                    paths[path] = (status.st_mode, _attributes(path))
                    if name in directories and not os.path.islink(path) and status.st_dev == device:
                        inside.append(name)
            directories[:] = inside
    return paths


def _wipe(
    initial: dict[str, tuple[int, tuple[str, ...]]], roots: tuple[str, ...] = _WRITABLE
) -> None:
    """Put /tmp and /dev/shm (`roots`) back as bubblewrap made them (`initial`, their
    :func:`_tree` then): remove what is new, and what is new on what is not; or raise.

    Raises
    ------
    RuntimeError
        If anything new is left, or a path bubblewrap made is gone or changed (a child may own
        the working directory): the template must then not fork again.
    """
    for path in sorted(_tree(roots).keys() - initial.keys(), key=len):
        if os.path.lexists(path):
            with contextlib.suppress(OSError):
                _remove(path)
    for path in _tree(roots):
        for name in set(_attributes(path)) - set(initial.get(path, (0, ()))[1]):
            with contextlib.suppress(OSError):
                os.removexattr(path, name, follow_symlinks=False)
        # A time a child set (or when it touched a path) would carry a number to the next.
        with contextlib.suppress(OSError):
            os.utime(path, follow_symlinks=False)
    now = _tree(roots)
    changed = sorted(path for path, entry in now.items() if initial.get(path) != entry)
    changed += sorted(initial.keys() - now.keys())
    if changed:
        raise RuntimeError(f"/tmp is not as it was made: {changed[:5]}")


def _kill_the_rest() -> int | None:
    """Kill and reap every process of the namespace but this one; the first fork's status."""
    status = None
    while True:
        with contextlib.suppress(ProcessLookupError):
            os.kill(-1, signal.SIGKILL)
        try:
            pid, code = os.waitpid(-1, 0)
        except ChildProcessError:
            return status
        if status is None and _CURRENT.get("pid") == pid:
            status = os.waitstatus_to_exitcode(code)


_CURRENT: dict[str, int] = {}


def template_main(workdir: str, processes: int) -> None:  # pragma: no cover - runs confined
    """Import the course, then fork one child per request on the socket at fd 0 (see above)."""
    from .child import _import_the_course, _limit_processes, serve

    control = socket.socket(fileno=os.dup(0))
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(2, 1)
    if not _inside_bwrap():
        print("the template runs only inside bubblewrap's PID namespace", file=sys.stderr)
        os._exit(3)
    _limit_processes(processes)
    _prctl(_PR_SET_DUMPABLE, 0)
    _prctl(_PR_SET_CHILD_SUBREAPER, 1)
    os.chdir("/")
    initial = _tree()  # what bubblewrap made: the empty working directory, stubs, binds
    _import_the_course()
    while True:
        try:
            data, fds, _, _ = socket.recv_fds(control, 4096, 3)
        except OSError:
            os._exit(0)
        if not data:
            os._exit(0)  # the grader is gone
        op = json.loads(data).get("op")
        if op == "fork" and len(fds) == 3 and not _CURRENT:
            _wipe(initial)  # what the template's own imports left (caches), or raise: no fork
            pid = os.fork()
            if pid == 0:
                control.close()
                for target, fd in enumerate(fds):
                    os.dup2(fd, target)
                    os.close(fd)
                _prctl(_PR_SET_DUMPABLE, 1)  # the child is an ordinary process again
                # Out of memory in their cgroup, the kernel kills the student's processes (who
                # inherit this) rather than the template: raising it needs no privilege.
                with contextlib.suppress(OSError), open("/proc/self/oom_score_adj", "w") as file:
                    file.write("1000")
                try:
                    serve(workdir)
                finally:
                    os._exit(0)
            for fd in fds:
                os.close(fd)
            _CURRENT["pid"] = pid
            reply = {"pid": pid}
        elif op == "reset":
            status = _kill_the_rest()
            if status is None:
                status = _CURRENT.get("exited")  # reaped already, by a "status" request
            _CURRENT.clear()
            _wipe(initial)  # or raise, and the template is gone: it never forks over leftovers
            reply = {"status": status}
        elif op == "status":
            pid = _CURRENT.get("pid", 0)
            if pid and "exited" not in _CURRENT:
                with contextlib.suppress(ChildProcessError):
                    done, code = os.waitpid(pid, os.WNOHANG)
                    if done:
                        _CURRENT["exited"] = os.waitstatus_to_exitcode(code)
            reply = {"running": bool(pid) and "exited" not in _CURRENT}
            reply["status"] = _CURRENT.get("exited")
        else:
            for fd in fds:
                os.close(fd)
            reply = {"error": f"unknown or untimely request {op!r}"}
        control.sendall(json.dumps(reply).encode())


# the grader's side


class Template:
    """A confined, imported interpreter that forks one child at a time (see the module)."""

    def __init__(self, process: subprocess.Popen, control: socket.socket, launched):
        self.process = process
        self.control = control
        self.stubs, self.package = launched.stubs, launched.package
        self._stderr = launched.stderr
        #: The memory cgroup the template and its forks share, where one could be had.
        self.cgroup: MemoryCgroup | None = launched.cgroup
        self.forks = 0
        self.busy = False

    @classmethod
    def launch(cls, limits: ResourceLimits) -> Template:
        """Start a template held to `limits` (it imports the course while the grader goes on).

        Raises
        ------
        SandboxUnavailable
            If bubblewrap cannot be found or the interpreter cannot be started.
        """
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        launched = confined_command(limits, _BOOT)
        stderr = tempfile.TemporaryFile(prefix="pendlab-template-stderr-")  # noqa: SIM115
        launched.stderr = stderr
        try:
            process = subprocess.Popen(
                launched.command,
                stdin=theirs.fileno(),
                stdout=theirs.fileno(),
                stderr=stderr,
                env=launched.env,
                cwd="/",
                start_new_session=True,
                pass_fds=launched.fds,
                preexec_fn=lambda: launched.preexec(limits),
            )
        except (OSError, subprocess.SubprocessError) as error:
            ours.close()
            stderr.close()
            launched.started(False)
            raise SandboxUnavailable(f"could not start the sandbox: {error}") from None
        finally:
            theirs.close()
        launched.started(True)
        return cls(process, ours, launched)

    def alive(self) -> bool:
        return self.process.poll() is None

    def ask(self, message: dict, fds: list[int] = (), timeout: float = _ANSWER_TIMEOUT) -> dict:
        """Send `message` (with `fds`) and return the template's answer.

        Raises
        ------
        ChildDied
            If the template is gone or does not answer within `timeout` seconds.
        """
        try:
            socket.send_fds(self.control, [json.dumps(message).encode()], list(fds))
            ready, _, _ = select.select([self.control], [], [], timeout)
            data = self.control.recv(4096) if ready else b""
            reply = json.loads(data) if data else None
        except (OSError, ValueError):
            reply = None
        if not isinstance(reply, dict):
            raise ChildDied("the sandbox's template stopped answering", "CrashError")
        return reply

    def fork(self, timeout: float) -> ForkedChild:
        """A fresh child, forked; `timeout` covers the template's own start (its imports).

        Raises
        ------
        ChildDied
            If the template is gone, busy, or does not answer.
        """
        if self.busy:
            raise ChildDied("the template is serving another child", "CrashError")
        requests_read, requests = os.pipe()
        replies, replies_written = os.pipe()
        stderr = tempfile.TemporaryFile(prefix="pendlab-sandbox-stderr-")  # noqa: SIM115
        try:
            reply = self.ask(
                {"op": "fork"}, [requests_read, replies_written, stderr.fileno()], timeout
            )
        except ChildDied:
            for fd in (requests, replies):
                os.close(fd)
            stderr.close()
            raise
        finally:
            os.close(requests_read)
            os.close(replies_written)
        if not isinstance(reply.get("pid"), int):
            for fd in (requests, replies):
                os.close(fd)
            stderr.close()
            raise ChildDied(f"the template refused to fork: {reply.get('error')}", "CrashError")
        self.forks += 1
        self.busy = True
        return ForkedChild(self, requests, replies, stderr)

    def close(self) -> None:
        """Stop the template and every child of its namespace."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.process.pid, signal.SIGKILL)
        with contextlib.suppress(ProcessLookupError):
            self.process.kill()
        self.process.wait()
        self.control.close()
        self._stderr.close()
        if self.cgroup is not None:
            self.cgroup.remove()


class ForkedChild(ChildProcess):
    """A child forked from a :class:`Template`, talked to exactly as a launched child."""

    def __init__(self, template: Template, requests: int, replies: int, stderr):
        self.template = template
        self._requests = os.fdopen(requests, "wb")
        self._replies = os.fdopen(replies, "rb", buffering=0)
        self._stderr = stderr
        self.tmp = None
        self.stubs = template.stubs
        self.package = template.package
        self.bwrap = True
        self._buffer = bytearray()
        self._poll = None
        self._status: int | None = None
        self._closed = False
        os.set_blocking(requests, False)
        os.set_blocking(replies, False)

    def _writer_fd(self) -> int:
        return self._requests.fileno()

    def _reader_fd(self) -> int:
        return self._replies.fileno()

    def alive(self) -> bool:
        if self._closed or not self.template.alive():
            return False
        try:
            reply = self.template.ask({"op": "status"})
        except ChildDied:
            return False
        self._status = reply.get("status")
        return bool(reply.get("running"))

    def _exit_code(self, timeout: float) -> int | None:
        deadline = time.monotonic() + timeout
        while self.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        if not self.template.alive():
            return -signal.SIGKILL  # its template (and with it the whole namespace) was killed
        return self._status

    def close(self) -> None:
        """Kill the child and everything it started; the template is ready for the next."""
        if self._closed:
            return
        self._closed = True
        template = self.template
        try:
            if template.alive():
                template.ask({"op": "reset"})
        except ChildDied:
            template.close()
        template.busy = False
        for stream in (self._requests, self._replies):
            with contextlib.suppress(BrokenPipeError, OSError):
                stream.close()
        self._stderr.close()


class Forkserver(Spares):
    """:class:`~pendlab_grader.sandbox.spares.Spares` whose confined children are forks.

    :meth:`prelaunch` starts a :class:`Template` for the limits (if none is held) instead of a
    child, and :meth:`take` forks one from it; the templates outlive the sandboxes they serve,
    until :meth:`close`. A template that is busy, dead or retired gives no fork: the sandbox then
    starts its own child, and the next :meth:`prelaunch` a new template. Unconfined children
    are started as :class:`~pendlab_grader.sandbox.spares.Spares` starts them.
    """

    def __init__(self) -> None:
        super().__init__()
        self._templates: dict[ResourceLimits, Template] = {}

    def prelaunch(self, limits: ResourceLimits | None = None, confine: bool | None = None) -> None:
        limits = limits or ResourceLimits()
        if not confinement.confinement_requested(confine) or not sys.platform.startswith("linux"):
            super().prelaunch(limits, confine)
            return
        template = self._templates.get(limits)
        if template is not None and template.alive() and template.forks < FORKS_PER_TEMPLATE:
            return
        if template is not None and (not template.busy or not template.alive()):
            # Dead, or retired and idle (a retired one serving its last child is left to it).
            del self._templates[limits]
            template.close()
        if limits not in self._templates:
            with contextlib.suppress(SandboxUnavailable):
                self._templates[limits] = Template.launch(limits)

    def take(self, limits: ResourceLimits, confine: bool) -> ChildProcess | None:
        if not confine:
            return super().take(limits, confine)
        self.prelaunch(limits, confine)
        template = self._templates.get(limits)
        if template is None or template.busy:
            return None
        try:
            return template.fork(timeout=60.0)
        except ChildDied:
            del self._templates[limits]
            template.close()
            return None

    def done(self) -> None:
        """One notebook is graded: the templates stay, for the next."""
        super().close()

    def close(self) -> None:
        super().close()
        while self._templates:
            _, template = self._templates.popitem()
            template.close()
