"""Run a submission's code in a confined child interpreter and call it from a clean parent.

The grader never runs student code in its own process. A :class:`Sandbox` starts a child
``python -I`` confined by bubblewrap (:mod:`pendlab.grading.confine`): namespaces of its own
(network included), a read-only root file system holding only the operating system's ``/usr``,
the Python installation, the environment and the grader's own pendlab, a fresh ``/proc`` and
``/dev``, a private ``/tmp``, no capabilities, an ordinary user, a new session, and resource
limits including a process limit. The course directory — ``solutions/``, the gradebook, other
students' submissions — is not in that file system at all.

The child (:mod:`pendlab.grading.child`) runs the answer cells in a real IPython shell, as the
student's Jupyter does. A check then receives :meth:`Sandbox.namespace`: its entries are
stand-ins, and calling one sends the arguments as JSON to the child, which calls the student's
function and sends back plain data (numbers, strings, arrays, lists, tuples and dicts of those),
validated strictly by the parent. A child that crashes, hangs, exhausts its limits or garbles the
protocol costs the call in progress; :meth:`Sandbox.restart` brings a fresh child with the same
answer cells for the next check.

At start-up the child reports which of the course's paths it can see and which pendlab it
imported; if it sees any, imported another pendlab than the grader's, or if the confinement cannot
be set up, :class:`SandboxUnavailable` is raised with the cause and the fix: the grader does not
fall back to running student code unconfined. ``confine=False`` (or the environment variable
``PENDLAB_SANDBOX=unconfined``) is an explicit opt-out for a developer's laptop; it keeps the
separate process, the limits (but the process limit) and the empty working directory, not the
file-system isolation.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import json
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from . import confine as confinement

__all__ = [
    "CellResult",
    "Limits",
    "ProtocolError",
    "Sandbox",
    "SandboxUnavailable",
    "StudentError",
    "decode",
    "encode",
    "prelaunch",
]

#: Environment variable whose value ``unconfined`` disables the file-system isolation.
OPT_OUT_VARIABLE = "PENDLAB_SANDBOX"

_MAX_MESSAGE = 64 * 1024 * 1024
_MAX_DEPTH = 32
_MAX_OUTPUT = 20_000
_ARRAY_DTYPES = {"<f8", "<c16", "<i8", "|b1"}


class SandboxUnavailable(RuntimeError):
    """The confined child could not be started; grading stops rather than run code unconfined."""


class ProtocolError(RuntimeError):
    """The child sent something that is not a well-formed message of the protocol."""


class StudentError(Exception):
    """The student's code failed during a call: it raised, crashed, hung or returned junk.

    The concrete class of a raised error is named after the student's exception (a subclass is
    made on the fly), so a message reads ``place_gain raised ValueError: ...``. A student's
    ``NotImplementedError`` arrives as a subclass of :class:`NotImplementedError`.
    """


_ERROR_CLASSES: dict[str, type[StudentError]] = {}


def _error_class(ename: str) -> type[Exception]:
    ename = ename if ename.isidentifier() else "Error"
    if ename not in _ERROR_CLASSES:
        bases: tuple[type, ...] = (StudentError,)
        if ename == "NotImplementedError":
            bases = (StudentError, NotImplementedError)
        _ERROR_CLASSES[ename] = type(ename, bases, {"__module__": "student"})
    return _ERROR_CLASSES[ename]


@dataclass(frozen=True)
class Limits:
    """Resource limits of the child and the parent's timeouts, in seconds and bytes."""

    cpu_seconds: int = 300
    memory_bytes: int = 3 * 1024**3
    file_bytes: int = 32 * 1024**2
    processes: int = 64
    open_files: int = 256
    tmpfs_bytes: int = 256 * 1024**2
    startup_timeout: float = 60.0
    cell_timeout: float = 60.0
    call_timeout: float = 30.0
    check_timeout: float = 120.0


# --- the wire format ----------------------------------------------------------------------------
#
# JSON, one message per line. Every JSON object on the wire is a single-key tag, so a student's
# dict can never be mistaken for an array or a float:
#   {"$f": "nan" | "inf" | "-inf"}           a non-finite float (JSON has none)
#   {"$c": [re, im]}                         a complex number
#   {"$a": [dtype, shape, base64]}           a numpy array of a whitelisted dtype
#   {"$t": [...]}                            a tuple
#   {"$d": [[key, value], ...]}              a dict with string keys
#   {"$p": {"M": .., "m": .., ...}}          a pendlab.Params
#   {"$m": {...}}                            a protocol message (top level only)


def _encode_float(value: float) -> Any:
    if math.isfinite(value):
        return value
    return {"$f": "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")}


def encode(value: Any, _depth: int = 0) -> Any:
    """Encode plain data as JSON-ready objects; raise :class:`TypeError` for anything else."""
    import numpy as np

    if _depth > _MAX_DEPTH:
        raise TypeError("the value is nested too deeply")
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _encode_float(float(value))
    if isinstance(value, complex | np.complexfloating):
        value = complex(value)
        return {"$c": [_encode_float(value.real), _encode_float(value.imag)]}
    if isinstance(value, list):
        return [encode(item, _depth + 1) for item in value]
    if isinstance(value, tuple):
        return {"$t": [encode(item, _depth + 1) for item in value]}
    if isinstance(value, dict):
        if not all(isinstance(key, str) for key in value):
            raise TypeError("a dict whose keys are not all strings")
        return {"$d": [[key, encode(item, _depth + 1)] for key, item in value.items()]}
    if type(value).__name__ == "Params" and type(value).__module__ == "pendlab.params":
        return {"$p": {name: float(getattr(value, name)) for name in ("M", "m", "l", "g", "b")}}
    array = np.asarray(value) if isinstance(value, np.ndarray) else _as_numeric_array(value)
    if array is None:
        raise TypeError(f"a {type(value).__name__}, not numbers or an array")
    if array.dtype.kind == "b":
        array = array.astype("|b1")
    elif array.dtype.kind in "iu":
        array = array.astype("<i8")
    elif array.dtype.kind == "f":
        array = array.astype("<f8")
    elif array.dtype.kind == "c":
        array = array.astype("<c16")
    else:
        raise TypeError(f"an array of {array.dtype}, not of numbers")
    data = base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")
    return {"$a": [array.dtype.str, list(array.shape), data]}


def _as_numeric_array(value: Any) -> Any:
    """``np.asarray(value)`` for array-likes (numpy matrices, memoryviews); None otherwise."""
    import numpy as np

    if not hasattr(value, "__array__") and not isinstance(value, memoryview):
        return None
    try:
        array = np.asarray(value)
    except Exception:
        return None
    return array if array.dtype.kind in "biufc" else None


def _decode_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        if isinstance(value, dict) and set(value) == {"$f"}:
            special = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
            if value["$f"] in special:
                return special[value["$f"]]
        raise ProtocolError("a malformed float")
    return float(value)


def decode(value: Any, _depth: int = 0) -> Any:
    """Decode what :func:`encode` produced, validating every node; raise :class:`ProtocolError`."""
    import numpy as np

    if _depth > _MAX_DEPTH:
        raise ProtocolError("nested too deeply")
    if value is None or isinstance(value, bool | str | int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise ProtocolError("a bare non-finite float")
        return value
    if isinstance(value, list):
        return [decode(item, _depth + 1) for item in value]
    if not isinstance(value, dict) or len(value) != 1:
        raise ProtocolError("an object that is not a single-key tag")
    ((tag, body),) = value.items()
    if tag == "$f":
        return _decode_float(value)
    if tag == "$c":
        if not isinstance(body, list) or len(body) != 2:
            raise ProtocolError("a malformed complex number")
        return complex(_decode_float(body[0]), _decode_float(body[1]))
    if tag == "$t":
        if not isinstance(body, list):
            raise ProtocolError("a malformed tuple")
        return tuple(decode(item, _depth + 1) for item in body)
    if tag == "$d":
        if not isinstance(body, list) or not all(
            isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) for pair in body
        ):
            raise ProtocolError("a malformed dict")
        return {key: decode(item, _depth + 1) for key, item in body}
    if tag == "$a":
        if not (isinstance(body, list) and len(body) == 3 and body[0] in _ARRAY_DTYPES):
            raise ProtocolError("a malformed array")
        dtype, shape, data = body
        if not (
            isinstance(shape, list)
            and len(shape) <= 8
            and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
            and isinstance(data, str)
        ):
            raise ProtocolError("a malformed array")
        try:
            raw = base64.b64decode(data, validate=True)
        except ValueError:
            raise ProtocolError("a malformed array") from None
        dt = np.dtype(dtype)
        if len(raw) != math.prod(shape) * dt.itemsize:
            raise ProtocolError("an array whose data does not match its shape")
        return np.frombuffer(raw, dtype=dt).reshape(shape).astype(dt.newbyteorder("="))
    if tag == "$p":
        from ..params import Params

        if not isinstance(body, dict) or set(body) != {"M", "m", "l", "g", "b"}:
            raise ProtocolError("malformed parameters")
        try:
            return Params(**{name: _decode_float(v) for name, v in body.items()})
        except (TypeError, ValueError) as error:
            raise ProtocolError(f"invalid parameters: {error}") from None
    raise ProtocolError(f"an unknown tag {tag!r}")


def _reject_constant(name: str) -> Any:
    raise ProtocolError(f"a bare {name} in JSON")


def _loads(line: bytes) -> dict:
    try:
        message = json.loads(line, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise ProtocolError("a line that is not JSON") from None
    if not (
        isinstance(message, dict) and set(message) == {"$m"} and isinstance(message["$m"], dict)
    ):
        raise ProtocolError("a JSON value that is not a protocol message")
    return message["$m"]


def _dumps(message: dict) -> bytes:
    return json.dumps({"$m": message}, allow_nan=False, ensure_ascii=True).encode() + b"\n"


# --- confinement ---------------------------------------------------------------------------------

#: How the child starts: pendlab from the directory the grader's own pendlab is mounted at (or,
#: unconfined, lies in), put first on the path, then its loop. ``-I`` ignores the environment.
_BOOT = (
    "import sys; sys.path.insert(0, sys.argv[1]); "
    "from pendlab.grading.child import main; main(sys.argv[2], int(sys.argv[3]))"
)


def _set_limits(limits: Limits) -> None:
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


def confinement_requested(confine: bool | None = None) -> bool:
    """Whether to confine: the argument if given, else unless ``PENDLAB_SANDBOX=unconfined``."""
    if confine is not None:
        return confine
    return os.environ.get(OPT_OUT_VARIABLE, "").strip().lower() != "unconfined"


# --- the parent side -----------------------------------------------------------------------------


@dataclass
class CellResult:
    """What executing one answer cell produced, in nbformat output terms."""

    outputs: list[dict] = field(default_factory=list)
    error: dict | None = None


class _Dead(Exception):
    """The child stopped answering: ``args`` are the message and the error name to report."""

    def __init__(self, message: str, ename: str = "CrashError"):
        super().__init__(message)
        self.ename = ename


class StudentFunction:
    """A stand-in for a function of the submission: calling it calls the function in the child."""

    def __init__(self, sandbox: Sandbox, name: str):
        self._sandbox = sandbox
        self.__name__ = name

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._sandbox.call(self.__name__, *args, **kwargs)

    def __repr__(self) -> str:
        return f"<student function {self.__name__}>"


class _Namespace(Mapping[str, Any]):
    """The submission's globals as seen by a check: stand-ins for functions, copies of data."""

    def __init__(self, sandbox: Sandbox):
        self._sandbox = sandbox
        self._cache: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        if name not in self._cache:
            self._cache[name] = self._sandbox.lookup(name)
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._cache)

    def __len__(self) -> int:
        return len(self._cache)

    def call_bound(
        self,
        name: str,
        args: Sequence[Any],
        *,
        assignment: str,
        bind: Sequence[str],
        withhold: str | None,
    ) -> Any:
        """Call ``name`` in the child with the grader's versions of `bind` in its namespace
        and, if `withhold` is given, pendlab's simulation withheld with that message."""
        return self._sandbox.call(
            name, *args, _rules={"assignment": assignment, "bind": list(bind), "withhold": withhold}
        )


class Sandbox:
    """A confined child interpreter holding one submission's answer cells.

    Parameters
    ----------
    cells : sequence of str
        The answer cells' sources, in notebook order; they run in an IPython shell, so magics,
        shell escapes, ``display`` and top-level ``await`` work as in Jupyter.
    limits : Limits, optional
        Resource limits and timeouts.
    confine : bool, optional
        Isolate the child's file system (default: yes, unless ``PENDLAB_SANDBOX=unconfined``).
    hidden_paths : sequence of str, optional
        Paths the child must not see; the child checks this at start-up and the sandbox refuses
        to run if any of them is visible. The current directory is always among them.
    spare : bool, default False
        Once started, launch a spare child in the background, so that a restart or the next
        sandbox with the same limits does not wait for an interpreter to start.

    Examples
    --------
    >>> with Sandbox(["def double(x):\\n    return 2 * x"]) as box:   # doctest: +SKIP
    ...     box.namespace()["double"](21)
    42
    """

    def __init__(
        self,
        cells: Sequence[str],
        *,
        limits: Limits | None = None,
        confine: bool | None = None,
        hidden_paths: Sequence[str] = (),
        spare: bool = False,
    ):
        self.cells = list(cells)
        self.limits = limits or Limits()
        self.confine = confinement_requested(confine)
        self.hidden_paths = [os.path.abspath(p) for p in (*hidden_paths, os.getcwd())]
        self.cell_results: list[CellResult] = [CellResult() for _ in self.cells]
        self._skip: set[int] = set()
        self._child: _Child | None = None
        self._check_deadline = math.inf
        self._dead: str | None = None
        self._buffer = b""
        self.spare = spare
        self.restarts = 0

    # lifecycle

    def __enter__(self) -> Sandbox:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the child and execute the answer cells; record each cell's outputs."""
        self._spawn()
        for index, source in enumerate(self.cells):
            if index in self._skip:
                continue
            try:
                reply = self._request(
                    {"op": "exec", "source": source, "index": index}, self.limits.cell_timeout
                )
            except _Dead as dead:
                # The cell crashed or hung the child: it alone is lost, the others are replayed.
                self.cell_results[index] = CellResult(error=_error_output("CellError", str(dead)))
                self._skip.add(index)
                self._kill()
                self._spawn()
                for earlier in range(index):
                    if earlier not in self._skip:
                        self._replay(earlier)
                continue
            self.cell_results[index] = CellResult(
                outputs=_clean_outputs(reply.get("outputs")), error=_clean_error(reply.get("error"))
            )

    def _replay(self, index: int) -> None:
        try:
            self._request(
                {"op": "exec", "source": self.cells[index], "index": index},
                self.limits.cell_timeout,
            )
        except _Dead as dead:
            self.cell_results[index] = CellResult(error=_error_output("CellError", str(dead)))
            self._skip.add(index)
            self._kill()
            self._spawn()

    def restart(self) -> None:
        """Replace the child by a fresh one holding the same answer cells."""
        self._kill()
        self.restarts += 1
        self._spawn()
        for index in range(len(self.cells)):
            if index not in self._skip:
                self._replay(index)

    def ensure_alive(self) -> None:
        """Restart the child if the last call killed it."""
        if self._dead is not None or self._process is None or self._process.poll() is not None:
            self.restart()

    def close(self) -> None:
        """Stop the child and remove its files."""
        self._kill()

    # the calls a check makes

    def namespace(self) -> Mapping[str, Any]:
        """A fresh read-only view of the submission's globals for one check.

        It also starts the check's clock: all calls of one check together may take at most
        ``limits.check_timeout`` seconds of the child's time.
        """
        self._check_deadline = time.monotonic() + self.limits.check_timeout
        return _Namespace(self)

    def lookup(self, name: str) -> Any:
        """A stand-in for a function, a copy of plain data, or :class:`KeyError` if undefined."""
        reply = self._call_request({"op": "lookup", "name": name}, name)
        kind = reply.get("kind")
        if kind == "missing":
            raise KeyError(name)
        if kind == "callable":
            return StudentFunction(self, name)
        if kind == "value":
            return decode(reply.get("value"))
        if kind == "unsupported":
            return _Unsupported(str(reply.get("type", "object")))
        raise _error_class("ProtocolError")("the child sent a malformed reply")

    def call(self, name: str, *args: Any, _rules: dict | None = None, **kwargs: Any) -> Any:
        """Call the submission's function ``name`` in the child; return its decoded result.

        ``_rules`` (from :meth:`_Namespace.call_bound`) names the assignment, the graded
        functions to replace by the grader's versions and the message that withholds pendlab's
        simulation for the call.
        """
        try:
            payload = {
                "op": "call",
                "name": name,
                "args": encode(list(args)),
                "kwargs": encode(dict(kwargs)),
                "rules": encode(_rules or {}),
            }
        except TypeError as error:
            raise TypeError(f"only plain data can be passed to student code: {error}") from None
        reply = self._call_request(payload, name)
        if reply.get("error") is not None:
            error = _clean_error(reply["error"]) or {}
            raise _error_class(error.get("ename", "Error"))(error.get("evalue", ""))
        try:
            return decode(reply.get("value"))
        except ProtocolError as error:
            self._dead = f"garbled reply ({error})"
            self._kill()
            raise _error_class("ProtocolError")(
                f"the grader could not read what `{name}` returned ({error})"
            ) from None

    def _call_request(self, payload: dict, name: str) -> dict:
        if self._dead is not None:
            raise _error_class("CrashError")(
                f"not called: your code stopped the grader's Python process earlier in this "
                f"check ({self._dead})"
            )
        timeout = self.limits.call_timeout
        left = self._check_deadline - time.monotonic()
        if left < timeout:
            if left <= 0:
                raise _error_class("TimeoutError")(
                    f"not called: this check has already used its {self.limits.check_timeout:g} s"
                )
            timeout = left
        try:
            return self._request(payload, timeout)
        except _Dead as dead:
            self._dead = str(dead)
            self._kill()
            raise _error_class(dead.ename)(str(dead)) from None

    # the child process

    def _spawn(self) -> None:
        self._dead = None
        self._buffer = b""
        self._child = _take_spare(self.limits, self.confine) or _Child.launch(
            self.limits, self.confine
        )
        # Unconfined (the explicit opt-out), the course is visible by design: nothing to verify.
        hidden = self.hidden_paths if self.confine else []
        try:
            hello = self._request({"op": "hello", "hidden": hidden}, self.limits.startup_timeout)
        except _Dead as dead:
            detail = self._stderr_tail()
            confined = self._child.bwrap
            self._kill()
            if confined and "bwrap:" in detail:
                lines = [line for line in detail.splitlines() if line.startswith("bwrap:")]
                raise SandboxUnavailable(confinement.diagnose(lines[-1])) from None
            raise SandboxUnavailable(
                f"the sandbox did not start ({dead}){': ' + detail if detail else ''}"
            ) from None
        imported = hello.get("pendlab")
        if imported != self._child.package:
            expected = self._child.package
            self._kill()
            raise SandboxUnavailable(
                f"the sandbox's Python imported pendlab from {imported!r}, not the grader's "
                f"{expected!r}; refusing to grade with code other than the grader's"
            )
        try:
            seen = decode(hello.get("seen"))
            visible = [
                path
                for path, entries in seen.items()
                if entries is None or set(entries) - self._child.stubs.get(path, set())
            ]
        except (ProtocolError, AttributeError):
            visible = ["?"]
        if visible:
            self._kill()
            raise SandboxUnavailable(
                f"the sandbox is not confined: the child can see {visible!r}; refusing to run "
                "student code"
            )
        if self.spare:
            prelaunch(self.limits, self.confine)

    @property
    def _process(self) -> subprocess.Popen | None:
        return self._child.process if self._child is not None else None

    def _stderr_tail(self) -> str:
        return self._child.stderr_tail() if self._child is not None else ""

    def _kill(self) -> None:
        child, self._child = self._child, None
        if child is not None:
            child.close()

    def _request(self, message: dict, timeout: float) -> dict:
        process = self._process
        if process is None:
            raise _Dead("the process is not running", "CrashError")
        try:
            process.stdin.write(_dumps(message))
            process.stdin.flush()
        except (BrokenPipeError, OSError):
            raise _Dead(self._death_notice(), "CrashError") from None
        line = self._read_line(timeout)
        try:
            reply = _loads(line)
        except ProtocolError as error:
            raise _Dead(f"it garbled the grader's channel ({error})", "ProtocolError") from None
        return reply

    def _read_line(self, timeout: float) -> bytes:
        process = self._process
        fd = process.stdout.fileno()
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise _Dead(
                    f"no answer within {timeout:g} s — an endless loop, or far too slow?",
                    "TimeoutError",
                )
            ready, _, _ = select.select([fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                raise _Dead(self._death_notice(), "CrashError")
            self._buffer += chunk
            if len(self._buffer) > _MAX_MESSAGE:
                raise _Dead("it sent more data than the grader accepts", "ProtocolError")
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line

    def _death_notice(self) -> str:
        process = self._process
        code = None
        if process is not None:
            try:
                code = process.wait(timeout=2)
            except subprocess.TimeoutExpired:
                code = None
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            what = {"SIGKILL": "killed — out of memory or CPU time?", "SIGXCPU": "out of CPU time"}
            return f"the Python process running your code was {what.get(name, name)}"
        tail = self._stderr_tail().splitlines()[-1:] if code else []
        detail = f": {tail[0]}" if tail else ""
        return f"the Python process running your code exited (status {code}){detail}"


class _Child:
    """One child interpreter (confined or not) and its private files, not yet given any code."""

    def __init__(
        self,
        process: subprocess.Popen,
        tmp: str,
        stubs: dict[str, set[str]],
        package: str,
        bwrap: bool = False,
    ):
        self.process = process
        self.tmp = tmp
        self.stubs = stubs
        #: The ``pendlab/__init__.py`` the child must report it imported.
        self.package = package
        self.bwrap = bwrap

    @classmethod
    def launch(cls, limits: Limits, confine: bool) -> _Child:
        package_dir = confinement.package_directory()
        stubs: dict[str, set[str]] = {}
        if confine:
            if not sys.platform.startswith("linux"):
                raise SandboxUnavailable(
                    "confining student code needs Linux namespaces (bubblewrap), and this is "
                    f"not Linux; set {OPT_OUT_VARIABLE}=unconfined to grade without confinement"
                )
            bwrap = confinement.find_bwrap()
            if bwrap is None:
                raise SandboxUnavailable(confinement.missing_bwrap())
            plan = confinement.layout()
            stubs = confinement.stub_entries(plan)
            child = [sys.executable, "-I", "-c", _BOOT, confinement.PENDLAB_ROOT]
            child += [confinement.WORKDIR, str(limits.processes)]
            env = _child_environment(confinement.WORKDIR)
            as_root = os.geteuid() == 0
            setpriv = confinement.find_setpriv() if as_root else ""
            if setpriv is None:
                raise SandboxUnavailable(confinement.missing_setpriv())
            command = confinement.bwrap_command(
                plan,
                child,
                env=env,
                tmpfs_bytes=limits.tmpfs_bytes,
                bwrap=bwrap,
                as_root=as_root,
                uid=confinement.fresh_uid(),
                setpriv=setpriv,
            )
            package = f"{confinement.PENDLAB_ROOT}/pendlab/__init__.py"
        tmp = tempfile.mkdtemp(prefix="pendlab-sandbox-")
        os.chmod(tmp, 0o700)
        if confine:
            cwd = "/"
        else:
            workdir = os.path.join(tmp, "work")
            os.makedirs(workdir)
            # No namespace, so no process limit of its own: RLIMIT_NPROC would count all of the
            # grader user's processes (and binds nothing for root).
            command = [sys.executable, "-I", "-c", _BOOT, os.path.dirname(package_dir)]
            command += [workdir, "0"]
            env = _child_environment(workdir)
            cwd = workdir
            package = os.path.join(package_dir, "__init__.py")
        stderr = open(os.path.join(tmp, "stderr"), "wb")  # noqa: SIM115
        try:
            process = subprocess.Popen(
                command,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
                env=env,
                cwd=cwd,
                start_new_session=True,
                preexec_fn=lambda: _set_limits(limits),
            )
        except OSError as error:
            shutil.rmtree(tmp, ignore_errors=True)
            raise SandboxUnavailable(f"could not start the sandbox: {error}") from None
        finally:
            stderr.close()
        return cls(process, tmp, stubs, package, bwrap=confine)

    def stderr_tail(self) -> str:
        try:
            with open(os.path.join(self.tmp, "stderr"), "rb") as file:
                file.seek(0, os.SEEK_END)
                file.seek(max(0, file.tell() - 2000))
                return file.read().decode("utf-8", "replace").strip()
        except OSError:
            return ""

    def close(self) -> None:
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
        shutil.rmtree(self.tmp, ignore_errors=True)


#: Children started ahead of time, by (limits, confine); each serves one sandbox.
_SPARES: dict[tuple[Limits, bool], _Child] = {}


def _spare_key(limits: Limits, confine: bool) -> tuple[Limits, bool]:
    # Timeouts are the parent's business; only what the child was started with matters.
    return (replace(limits, startup_timeout=0, cell_timeout=0, call_timeout=0), confine)


def prelaunch(limits: Limits | None = None, confine: bool | None = None) -> None:
    """Start a child interpreter now, for the next :class:`Sandbox` with these limits.

    An interpreter takes a second or two to start; starting it while the grader does other
    work hides that time. The spare is confined exactly as any child, holds no student code
    until a sandbox takes it, and is stopped when this process exits.
    """
    limits = limits or Limits()
    confine = confinement_requested(confine)
    key = _spare_key(limits, confine)
    spare = _SPARES.get(key)
    if spare is not None and spare.process.poll() is None:
        return
    # If it cannot start, the sandbox that needs it will say why.
    with contextlib.suppress(SandboxUnavailable):
        _SPARES[key] = _Child.launch(limits, confine)


def _take_spare(limits: Limits, confine: bool) -> _Child | None:
    spare = _SPARES.pop(_spare_key(limits, confine), None)
    if spare is not None and spare.process.poll() is not None:
        spare.close()
        return None
    return spare


@atexit.register
def _close_spares() -> None:
    while _SPARES:
        _, spare = _SPARES.popitem()
        spare.close()


class _Unsupported:
    """What a check sees for a global that is neither a function nor plain data."""

    def __init__(self, type_name: str):
        self.type_name = type_name

    def __repr__(self) -> str:
        return f"<{self.type_name} from the submission>"


def _error_output(ename: str, evalue: str) -> dict:
    return {"ename": ename, "evalue": evalue, "traceback": [f"{ename}: {evalue}"]}


def _clean_error(error: Any) -> dict | None:
    if not isinstance(error, dict):
        return None
    ename = error.get("ename")
    evalue = error.get("evalue")
    traceback = error.get("traceback")
    ename = ename[:200] if isinstance(ename, str) else "Error"
    evalue = evalue[:_MAX_OUTPUT] if isinstance(evalue, str) else ""
    if not (isinstance(traceback, list) and all(isinstance(t, str) for t in traceback)):
        traceback = [f"{ename}: {evalue}"]
    return {
        "ename": ename,
        "evalue": evalue,
        "traceback": [t[:_MAX_OUTPUT] for t in traceback[:50]],
    }


#: The MIME types of rich outputs the parent keeps, and how many characters of each.
_RICH_TYPES = {
    "text/plain": _MAX_OUTPUT,
    "text/html": 1 << 20,
    "text/markdown": 1 << 20,
    "text/latex": 1 << 20,
    "image/png": 4 << 20,
    "image/jpeg": 4 << 20,
    "image/svg+xml": 4 << 20,
}


def _clean_outputs(outputs: Any) -> list[dict]:
    """A cell's outputs from the child as nbformat-like dicts: streams, results and displays.

    Only known MIME types with string values survive, each within its size.
    """
    clean: list[dict] = []
    for output in outputs if isinstance(outputs, list) else []:
        if not isinstance(output, dict):
            continue
        kind = output.get("kind")
        if kind in ("stdout", "stderr"):
            text = output.get("text")
            if isinstance(text, str) and text:
                clean.append({"output_type": "stream", "name": kind, "text": text[:_MAX_OUTPUT]})
        elif kind in ("result", "display"):
            data = output.get("data")
            if not isinstance(data, dict):
                continue
            bundle = {
                mime: value
                for mime, value in data.items()
                if isinstance(value, str) and len(value) <= _RICH_TYPES.get(mime, -1)
            }
            if bundle:
                output_type = "execute_result" if kind == "result" else "display_data"
                clean.append({"output_type": output_type, "data": bundle})
    return clean
