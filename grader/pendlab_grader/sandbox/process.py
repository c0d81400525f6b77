"""One child interpreter as the parent sees it: how it starts, how to talk to it, how it ends.

A :class:`ChildProcess` is a ``python -I`` started, confined by bubblewrap
(:mod:`pendlab_grader.sandbox.confine`) unless the instructor opted out, with resource limits
and an empty working directory, and not yet given any code. :meth:`ChildProcess.request` sends
one message and waits, within a timeout, for one line of answer, serving on the way the child's
requests for the grader's versions of functions
(:class:`~pendlab_grader.sandbox.callbacks.Callbacks`); when the child stops answering (it
exited, was killed, hung or garbled the channel) :class:`ChildDied` says how, in words meant for
the student. The grader never blocks on the child: it writes only as much as the pipe takes and
reads only what has arrived, each within the request's deadline.

Its standard error goes to an unnamed temporary file and a confined child works in its own
``/tmp``, so a confined child that is never closed (it dies with the grader) leaves no file.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import BinaryIO

from . import confine as confinement
from . import seccomp
from .callbacks import MAX_REQUEST, Callbacks
from .cgroup import MemoryCgroup
from .codec import MAX_MESSAGE, dumps, loads
from .errors import ProtocolError, SandboxUnavailable
from .limits import ResourceLimits

__all__ = ["ChildDied", "ChildProcess", "Launch", "confined_command", "set_limits"]

#: How the child starts: pendlab from the directory the grader's own pendlab is mounted at (or,
#: unconfined, lies in), put first on the path, then its loop. ``-I`` ignores the environment.
_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); "
    "from pendlab_grader.sandbox.child import main; main(sys.argv[2], int(sys.argv[3]))"
)


#: The most bytes read from the channel at once: more would allocate (and map) that much memory
#: for every small reply.
_CHUNK = 64 * 1024


class ChildDied(Exception):
    """The child stopped answering: ``args`` are the message and the error name to report."""

    def __init__(self, message: str, ename: str = "CrashError"):
        super().__init__(message)
        self.ename = ename


def set_limits(limits: ResourceLimits) -> None:
    """The resource limits of a child, set in its process before it starts Python."""
    import resource

    def cap(which: int, value: int) -> None:
        _, hard = resource.getrlimit(which)
        if hard != resource.RLIM_INFINITY:
            value = min(value, hard)
        resource.setrlimit(which, (value, value))

    cap(resource.RLIMIT_CPU, limits.cpu_seconds)
    cap(resource.RLIMIT_AS, limits.memory_bytes)
    cap(resource.RLIMIT_FSIZE, limits.file_bytes)
    cap(resource.RLIMIT_NOFILE, limits.open_files)
    cap(resource.RLIMIT_CORE, 0)
    if sys.platform.startswith("linux"):
        # If the grader dies, so does the child (PR_SET_PDEATHSIG).
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).prctl(1, signal.SIGKILL)


def _child_environment(workdir: str) -> dict[str, str]:
    return {
        "PATH": "/usr/bin:/bin",
        "HOME": workdir,
        "LANG": "C.UTF-8",
        "MPLBACKEND": "Agg",
        "MPLCONFIGDIR": workdir + "/.matplotlib",
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
    }


@dataclass
class Launch:
    """How a confined interpreter starts: its command, environment and what it is shown."""

    command: list[str]
    env: dict[str, str]
    stubs: dict[str, set[str]]
    package: str
    stderr: BinaryIO | None = None
    #: The descriptors the command names, the seccomp filter's, passed to it and closed after.
    fds: list[int] = field(default_factory=list)
    #: The memory cgroup it starts in, where one can be had.
    cgroup: MemoryCgroup | None = None

    def preexec(self, limits: ResourceLimits) -> None:
        """Between fork and exec: the limits, and into the cgroup."""
        set_limits(limits)
        if self.cgroup is not None:
            self.cgroup.enter()

    def started(self, ok: bool) -> None:
        """The command was started (`ok`) or could not be: its descriptors are closed."""
        for fd in self.fds:
            os.close(fd)
        self.fds = []
        if self.cgroup is not None and ok:
            self.cgroup.started()
        elif self.cgroup is not None:
            self.cgroup.remove()


def confined_command(limits: ResourceLimits, boot: str) -> Launch:
    """The bubblewrap command that runs ``python -I -c boot`` confined and held to `limits`.

    `boot` gets the mount point of pendlab's parent, the working directory and the process
    limit as its arguments.

    Raises
    ------
    SandboxUnavailable
        If this is not Linux, bubblewrap (or, as root, setpriv) or libseccomp cannot be found,
        or the memory cgroup cannot be made.
    """
    if not sys.platform.startswith("linux"):
        raise SandboxUnavailable(
            "confining student code needs Linux namespaces (bubblewrap), and this is not "
            f"Linux; set {confinement.OPT_OUT_VARIABLE}=unconfined to grade without "
            "confinement"
        )
    bwrap = confinement.find_bwrap()
    if bwrap is None:
        raise SandboxUnavailable(confinement.missing_bwrap())
    plan = confinement.layout()
    # The interpreter by the real path of its folder, which the layout binds: an environment
    # reached through a symlink is not in the child's file system under the link's path. Not
    # the interpreter's own real path: a venv's bin/python links to the base Python, and
    # started by that path it would not be the venv's.
    python = os.path.join(
        os.path.realpath(os.path.dirname(sys.executable)), os.path.basename(sys.executable)
    )
    child = [python, "-I", "-c", boot, confinement.PENDLAB_ROOT]
    child += [confinement.WORKDIR, str(limits.processes)]
    env = _child_environment(confinement.WORKDIR)
    as_root = os.geteuid() == 0
    setpriv = confinement.find_setpriv() if as_root else ""
    if setpriv is None:
        raise SandboxUnavailable(confinement.missing_setpriv())
    rules = seccomp.program_fd()
    try:
        group = MemoryCgroup.create(limits.memory_bytes)
    except OSError as error:
        os.close(rules)
        raise SandboxUnavailable(f"could not make the sandbox's memory cgroup: {error}") from None
    command = confinement.bwrap_command(
        plan,
        child,
        env=env,
        tmpfs_bytes=limits.tmpfs_bytes,
        bwrap=bwrap,
        as_root=as_root,
        uid=confinement.fresh_uid(),
        setpriv=setpriv,
        seccomp_fd=rules,
    )
    package = f"{confinement.PENDLAB_ROOT}/pendlab/__init__.py"
    stubs = confinement.stub_entries(plan)
    return Launch(command, env, stubs, package, fds=[rules], cgroup=group)


class ChildProcess:
    """One child interpreter (confined or not) and its private files, not yet given any code."""

    #: The memory cgroup of a confined child, where one could be had.
    cgroup: MemoryCgroup | None = None

    def __init__(
        self,
        process: subprocess.Popen,
        stderr: BinaryIO,
        stubs: dict[str, set[str]],
        package: str,
        bwrap: bool = False,
        tmp: str | None = None,
    ):
        self.process = process
        self._stderr = stderr
        #: The directory holding an unconfined child's working directory (None if confined).
        self.tmp = tmp
        self.stubs = stubs
        #: The ``pendlab/__init__.py`` the child must report it imported.
        self.package = package
        self.bwrap = bwrap
        self._buffer = bytearray()
        self._poll: select.poll | None = None
        os.set_blocking(self._writer_fd(), False)
        os.set_blocking(self._reader_fd(), False)

    @classmethod
    def launch(cls, limits: ResourceLimits, confine: bool) -> ChildProcess:
        """Start a child held to `limits`, confined unless `confine` is false.

        Raises
        ------
        SandboxUnavailable
            If the confinement cannot be set up or the interpreter cannot be started.
        """
        package_dir = confinement.package_directory()
        stubs: dict[str, set[str]] = {}
        launch = None
        if confine:
            launch = confined_command(limits, _BOOT)
            command, env, stubs, package = launch.command, launch.env, launch.stubs, launch.package
        tmp = None
        if confine:
            cwd = "/"
        else:
            tmp = tempfile.mkdtemp(prefix="pendlab-sandbox-")
            os.chmod(tmp, 0o700)
            workdir = os.path.join(tmp, "work")
            os.makedirs(workdir)
            # No namespace, so no process limit of its own: RLIMIT_NPROC would count all of the
            # grader user's processes (and binds nothing for root).
            command = [sys.executable, "-I", "-c", _BOOT, os.path.dirname(package_dir)]
            command += [workdir, "0"]
            env = _child_environment(workdir)
            cwd = workdir
            package = os.path.join(package_dir, "__init__.py")
        stderr = tempfile.TemporaryFile(prefix="pendlab-sandbox-stderr-")  # noqa: SIM115
        try:
            process = subprocess.Popen(
                command,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
                env=env,
                cwd=cwd,
                start_new_session=True,
                pass_fds=launch.fds if launch else (),
                preexec_fn=lambda: launch.preexec(limits) if launch else set_limits(limits),
            )
        except (OSError, subprocess.SubprocessError) as error:
            stderr.close()
            if launch is not None:
                launch.started(False)
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            raise SandboxUnavailable(f"could not start the sandbox: {error}") from None
        if launch is not None:
            launch.started(True)
        child = cls(process, stderr, stubs, package, bwrap=confine, tmp=tmp)
        child.cgroup = launch.cgroup if launch else None
        return child

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process.poll() is None

    # talking to it

    def request(self, message: dict, timeout: float, callbacks: Callbacks | None = None) -> dict:
        """Send `message` and return the child's answer, waiting at most `timeout` seconds.

        The child's requests on the way are answered by `callbacks` (the call's), within the
        same `timeout`; without `callbacks` the child may make none.

        Raises
        ------
        ChildDied
            If the child exited, was killed, did not answer in time, sent more than
            :data:`~pendlab_grader.sandbox.codec.MAX_MESSAGE` bytes, garbled its answer or broke
            the rules of its requests.
        """
        deadline = time.monotonic() + timeout
        self._send(dumps(message), deadline, timeout)
        while True:
            line = self._read_line(deadline, timeout)
            try:
                reply = loads(line)
            except ProtocolError as error:
                raise ChildDied(
                    f"it garbled the grader's channel ({error})", "ProtocolError"
                ) from None
            if reply.get("op") != "callback":
                return reply
            answer = self._answer(reply, line, callbacks, deadline)
            if time.monotonic() >= deadline:
                raise self._late(timeout)
            self._send(dumps(answer), deadline, timeout)

    def _answer(
        self, request: dict, line: bytes, callbacks: Callbacks | None, deadline: float
    ) -> dict:
        """The grader's reply to one of the child's requests, or :class:`ChildDied`."""
        if callbacks is None:
            why = "a request for the grader's version of a function outside a call"
        elif self._buffer:
            why = "a request before its last one was answered"
        elif len(line) > MAX_REQUEST:
            why = f"a request longer than {MAX_REQUEST} bytes"
        else:
            try:
                return callbacks.answer(request, deadline)
            except ProtocolError as error:
                why = str(error)
        raise ChildDied(f"it garbled the grader's channel ({why})", "ProtocolError")

    @staticmethod
    def _late(timeout: float) -> ChildDied:
        return ChildDied(
            f"no answer within {timeout:g} s — an endless loop, or far too slow?", "TimeoutError"
        )

    def _writer_fd(self) -> int:
        return self.process.stdin.fileno()

    def _reader_fd(self) -> int:
        return self.process.stdout.fileno()

    def _exit_code(self, timeout: float) -> int | None:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def _send(self, data: bytes, deadline: float, timeout: float) -> None:
        """Write `data` to the child's channel as the pipe takes it, until `deadline`."""
        try:
            fd = self._writer_fd()
        except ValueError:  # closed
            raise ChildDied(self.death_notice(), "CrashError") from None
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(fd, view) :]
                continue
            except BlockingIOError:
                pass
            except (BrokenPipeError, OSError, ValueError):
                raise ChildDied(self.death_notice(), "CrashError") from None
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._late(timeout)
            select.select([], [fd], [], left)

    def _read_line(self, deadline: float, timeout: float) -> bytearray:
        fd = self._reader_fd()
        buffer = self._buffer
        end = buffer.find(b"\n")
        if end < 0 and self._poll is None:
            self._poll = select.poll()
            self._poll.register(fd, select.POLLIN)
        while end < 0:
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._late(timeout)
            # Wait first: the answer is seldom there yet, and a read that finds nothing raises.
            if not self._poll.poll(math.ceil(left * 1000)):
                continue
            start = len(buffer)
            try:
                chunk = os.read(fd, _CHUNK)
            except BlockingIOError:
                continue
            if not chunk:
                raise ChildDied(self.death_notice(), "CrashError")
            buffer += chunk
            if len(buffer) > MAX_MESSAGE:
                raise ChildDied("it sent more data than the grader accepts", "ProtocolError")
            end = buffer.find(b"\n", start)
        line = buffer[:end]
        del buffer[: end + 1]
        return line

    def death_notice(self) -> str:
        """How the process ended (or that it did not), in a sentence for the student."""
        code = self._exit_code(2)
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            what = {"SIGKILL": "killed — out of memory or CPU time?", "SIGXCPU": "out of CPU time"}
            return f"the Python process running your code was {what.get(name, name)}"
        tail = self.stderr_tail().splitlines()[-1:] if code else []
        detail = f": {tail[0]}" if tail else ""
        return f"the Python process running your code exited (status {code}){detail}"

    def stderr_tail(self) -> str:
        """The last 2000 bytes the process wrote to its standard error, as text."""
        try:
            # pread: the child writes at the file's offset, which the parent must not move.
            fd = self._stderr.fileno()
            start = max(0, os.fstat(fd).st_size - 2000)
            return os.pread(fd, 2000, start).decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""

    def close(self) -> None:
        """Kill the process and everything it started, and remove its files."""
        process = self.process
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(process.pid, signal.SIGKILL)
        with contextlib.suppress(ProcessLookupError):
            process.kill()
        process.wait()
        for stream in (process.stdin, process.stdout):
            if stream is not None:
                # Closing flushes what is still buffered for a child that is gone.
                with contextlib.suppress(BrokenPipeError, OSError):
                    stream.close()
        self._stderr.close()
        if self.cgroup is not None:
            self.cgroup.remove()
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
