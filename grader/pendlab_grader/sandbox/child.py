"""The confined child's side of the sandbox: a real IPython shell that runs the answer cells.

The child is started by :mod:`pendlab_grader.sandbox.process` (``python -I``, inside
bubblewrap unless the instructor opted out). It reads protocol messages from its standard input
and answers on its standard output; everything the student's code prints goes to a capped buffer
instead. Cells run in an IPython ``InteractiveShell`` (``IPython.core.interactiveshell``), as in
the student's Jupyter: ``display``, rich outputs, matplotlib's inline figures, line and cell
magics, shell escapes, ``_`` and top-level ``await`` behave as in a kernel. The trust boundary
is the process, not the shell: whatever the student's code does to the shell or to this module
changes only this child, whose answers the grader decodes strictly and checks in its own
process.

The child holds no code of the grader's but the sandbox's own: where a call binds the grader's
version of a function in the student's namespace, the child binds a stand-in that asks the
grader to run it (:mod:`pendlab_grader.sandbox.callbacks`). What to bind, and what pendlab's
simulation says while it is withheld, arrive with each call; the child knows no course.

This module runs no student code when imported; :func:`main` is the child's whole life.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from collections.abc import Iterator
from typing import Any

from .callbacks import raised, stand_ins
from .codec import MAX_OUTPUT, decode, dumps, encode, loads

__all__ = ["main", "serve"]

#: At most this many characters of rich output (images, HTML) per cell reach the grader.
_MAX_RICH = 4 * 1024 * 1024
#: At most this many functions returned by the student's functions are kept for calls.
MAX_RETURNED = 64
#: The MIME types a cell's outputs keep; each value must be a string.
_MIME_TYPES = (
    "text/plain",
    "text/html",
    "text/markdown",
    "text/latex",
    "image/png",
    "image/jpeg",
    "image/svg+xml",
)


class _Outputs:
    """One cell's outputs in order, within the budgets the parent accepts."""

    def __init__(self) -> None:
        self.items: list[dict] = []
        self.text = 0
        self.rich = 0

    def stream(self, name: str, text: str) -> None:
        if not text or self.text >= MAX_OUTPUT:
            return
        text = text[: MAX_OUTPUT - self.text]
        self.text += len(text)
        if self.items and self.items[-1].get("kind") == name:
            self.items[-1]["text"] += text
        else:
            self.items.append({"kind": name, "text": text})

    def rich_output(self, kind: str, data: Any) -> None:
        if not isinstance(data, dict):
            return
        bundle = {}
        for mime in _MIME_TYPES:
            value = data.get(mime)
            if isinstance(value, list) and all(isinstance(v, str) for v in value):
                value = "".join(value)
            if not isinstance(value, str):
                continue
            limit = MAX_OUTPUT if mime == "text/plain" else _MAX_RICH - self.rich
            if len(value) > limit:
                continue
            if mime != "text/plain":
                self.rich += len(value)
            bundle[mime] = value
        if bundle:
            self.items.append({"kind": kind, "data": bundle})

    def clear(self) -> None:
        self.items = []


class _Stream:
    """``sys.stdout``/``sys.stderr`` of a cell: text goes to its :class:`_Outputs`."""

    encoding = "utf-8"

    def __init__(self, outputs: _Outputs | None, name: str):
        self.outputs = outputs
        self.name = name

    def write(self, text: str) -> int:
        text = str(text)
        if self.outputs is not None:
            self.outputs.stream(self.name, text)
        return len(text)

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        raise OSError("no file descriptor")


def _make_shell(workdir: str) -> Any:
    """The IPython shell the cells run in, with display and errors collected per cell."""
    from IPython.core.displayhook import DisplayHook
    from IPython.core.displaypub import DisplayPublisher
    from IPython.core.interactiveshell import InteractiveShell
    from traitlets.config import Config

    class Publisher(DisplayPublisher):
        def publish(self, data, metadata=None, source=None, *, transient=None, update=False, **kw):
            self.shell.cell_outputs.rich_output("display", data)

        def clear_output(self, wait=False):
            self.shell.cell_outputs.clear()

    class Hook(DisplayHook):
        def write_output_prompt(self):
            pass

        def write_format_data(self, format_dict, md_dict=None):
            self.shell.cell_outputs.rich_output("result", format_dict)

    class Shell(InteractiveShell):
        display_pub_class = Publisher
        displayhook_class = Hook
        # As in ipykernel: a shell escape's output is read and printed, not left on fd 1.
        system = InteractiveShell.system_piped

        def init_virtualenv(self):
            pass

        def enable_gui(self, gui=None):
            pass  # no event loop to integrate with: `%matplotlib inline` needs none

        def _showtraceback(self, etype, evalue, stb):
            if self.cell_error is None:
                self.cell_error = {
                    "ename": etype.__name__ if isinstance(etype, type) else "Error",
                    "evalue": str(evalue)[:MAX_OUTPUT],
                    "traceback": [self.InteractiveTB.stb2text(stb)[-MAX_OUTPUT:]],
                }

    config = Config()
    config.HistoryManager.enabled = False
    config.InteractiveShell.colors = "nocolor"
    config.InteractiveShell.ipython_dir = os.path.join(workdir, ".ipython")
    config.InteractiveShell.cache_size = 100
    shell = Shell.instance(config=config)
    shell.cell_outputs = _Outputs()
    shell.cell_error = None
    # As in Jupyter: a cell's figures reach its outputs as PNG at its end, ``plt.show()`` or
    # not, and are closed then. The child's MPLBACKEND=Agg would publish nothing, and the
    # hand grader would see none of the plots the tasks ask for.
    shell.enable_matplotlib("inline")
    return shell


@contextlib.contextmanager
def _no_images(shell: Any) -> Iterator[None]:
    """Within the block, displays compute no image: a cell run again after a crash, or for a
    new child, has its outputs thrown away, and rendering its figures is most of its time."""
    formatters = [
        formatter
        for mime, formatter in shell.display_formatter.formatters.items()
        if mime.startswith("image/") or mime == "application/pdf"
    ]
    enabled = [formatter.enabled for formatter in formatters]
    for formatter in formatters:
        formatter.enabled = False
    try:
        yield
    finally:
        for formatter, was in zip(formatters, enabled, strict=True):
            formatter.enabled = was


def _close_figures() -> None:
    """Close the figures a call left open: its displays are discarded, and with nobody to
    flush them they would pile up in the child over a check's calls."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    # The student's code may have broken pyplot: that must not cost the call its answer.
    with contextlib.suppress(Exception):
        if pyplot is not None and pyplot.get_fignums():
            pyplot.close("all")


def _limit_processes(processes: int) -> None:
    """`processes` > 0 sets ``RLIMIT_NPROC``: inside the child's user namespace it counts that
    namespace's processes only (see :mod:`pendlab_grader.sandbox.confine`)."""
    if processes > 0:
        import resource

        resource.setrlimit(resource.RLIMIT_NPROC, (processes, processes))


def _import_the_course() -> None:
    """What every notebook needs, loaded before any student code and before "ready".

    python-control, SciPy, matplotlib (and its inline backend) and pendlab's model and
    simulation: a spare child (or a template, :mod:`pendlab_grader.sandbox.forkserver`) does
    this ahead of time, not on the clock of the first answer cell. pendlab's own namespace
    imports them lazily.
    """
    import matplotlib_inline.backend_inline  # noqa: F401
    import numpy  # noqa: F401
    from IPython.core import interactiveshell  # noqa: F401
    from matplotlib.backends.registry import backend_registry

    import pendlab
    import pendlab.model
    import pendlab.simulation  # noqa: F401

    # Reads the backends' entry points once, most of what the shell's inline backend costs.
    backend_registry.resolve_gui_or_backend("inline")


def _hook(target: str) -> Any:
    """What a hook of the parent's names, ``"module:attribute"``
    (:class:`~pendlab_grader.sandbox.hooks.ChildHooks`)."""
    module, _, attribute = str(target).partition(":")
    return getattr(importlib.import_module(module), attribute)


def _grader_entries() -> list[str]:
    """What the package this module belongs to holds, in every directory it is found in: a
    confined child's holds nothing but the sandbox (:mod:`pendlab_grader.sandbox.confine`)."""
    package = sys.modules[__name__.partition(".")[0]]
    entries: set[str] = set()
    for directory in list(getattr(package, "__path__", [])):
        with contextlib.suppress(OSError):
            entries.update(os.listdir(directory))
    return sorted(entries)


def main(workdir: str, processes: int = 0) -> None:  # pragma: no cover - runs in the child
    """Serve the parent's requests on fds 0/1 until it closes the channel.

    `processes` > 0 sets ``RLIMIT_NPROC`` first, counted inside the child's user namespace.
    """
    _limit_processes(processes)
    serve(workdir)


def serve(workdir: str) -> None:  # pragma: no cover - runs in the child
    """The child's loop on fds 0/1, in `workdir`: the shell, then one answer per request."""
    channel_in = os.fdopen(os.dup(0), "rb")
    channel_out = os.fdopen(os.dup(1), "wb")
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    os.dup2(2, 1)
    os.chdir(workdir)
    os.makedirs(os.path.join(workdir, ".matplotlib"), exist_ok=True)
    _import_the_course()

    import pendlab

    shell = _make_shell(workdir)
    namespace = shell.user_ns
    # From here on the student's code may replace anything of the shell's; the loop below keeps
    # its own references to what it needs.
    run_cell = shell.run_cell
    returned: dict[int, Any] = {}  # the functions the student's functions returned, by handle

    out = channel_out.fileno()

    def send(message: dict) -> None:
        view = memoryview(dumps(message))
        while view:
            view = view[os.write(out, view) :]

    def ask(name: str, args: tuple, kwargs: dict) -> Any:
        """Have the grader run its version of `name`: what a stand-in does when called."""
        request = {"op": "callback", "name": name}
        try:
            request["args"] = encode(list(args))
            if kwargs:
                request["kwargs"] = encode(kwargs)
        except TypeError as error:
            raise TypeError(
                f"`{name}` here is the grader's version, which takes plain data (numbers, "
                f"arrays, lists, Params); it was given {error}"
            ) from None
        send(request)
        reply = loads(channel_in.readline())
        if reply.get("op") != "return":
            raise RuntimeError("the grader's channel is out of step")
        if reply.get("error") is not None:
            raise raised(reply["error"])
        return decode(reply.get("value"))

    def execute(source: str, count: Any, replay: bool = False) -> dict:
        if replay:
            with _no_images(shell):
                execute(source, count)
            return {"outputs": [], "error": None}
        if isinstance(count, int) and not isinstance(count, bool) and count > 0:
            shell.execution_count = count  # the cell runs as In [count], the notebook's label
        outputs = _Outputs()
        shell.cell_outputs = outputs
        shell.cell_error = None
        error = None
        with (
            contextlib.redirect_stdout(_Stream(outputs, "stdout")),
            contextlib.redirect_stderr(_Stream(outputs, "stderr")),
        ):
            try:
                result = run_cell(source, store_history=True)
                failure = result.error_before_exec or result.error_in_exec
            except BaseException as exc:  # the shell itself was broken by the cell
                failure = exc
            error = shell.cell_error
            if failure is not None and error is None:
                error = {
                    "ename": type(failure).__name__,
                    "evalue": str(failure)[:MAX_OUTPUT],
                    "traceback": [f"{type(failure).__name__}: {failure}"[:MAX_OUTPUT]],
                }
            if failure is None:
                error = None
        shell.cell_outputs = _Outputs()
        return {"outputs": outputs.items, "error": error}

    def lookup(name: str) -> dict:
        if name not in namespace:
            return {"kind": "missing"}
        value = namespace[name]
        if callable(value) and not hasattr(value, "__array__"):
            return {"kind": "callable"}
        try:
            return {"kind": "value", "value": encode(value)}
        except TypeError:
            return {"kind": "unsupported", "type": type(value).__name__}

    def call(request: dict) -> dict:
        handle = request.get("handle")
        if handle is None:
            function = namespace.get(request.get("name"))
        else:
            function = returned.get(handle) if isinstance(handle, int) else None
        args = decode(request.get("args"))
        kwargs = decode(request.get("kwargs"))
        rules = decode(request.get("rules")) or {}
        bind = [str(name) for name in rules.get("bind") or []]
        shell.cell_outputs = _Outputs()  # a call's displays are discarded, like its prints
        with (
            contextlib.redirect_stdout(_Stream(None, "")),
            contextlib.redirect_stderr(_Stream(None, "")),
        ):
            try:
                if not callable(function):
                    raise TypeError(f"{request.get('name')} is not callable")
                with contextlib.ExitStack() as rules_held:
                    rules_held.enter_context(stand_ins(namespace, bind, ask))
                    for target, argument in rules.get("enter") or []:
                        rules_held.enter_context(_hook(target)(argument))
                    loop = request.get("loop")
                    if loop:
                        value = _hook(loop)(function, *args, **kwargs)
                    else:
                        value = function(*args, **kwargs)
            except BaseException as exc:
                where = rules.get("where")
                evalue = str(exc)[:2000] + (_hook(where)(exc, shell) if where else "")
                return {"error": {"ename": type(exc).__name__, "evalue": evalue}}
            finally:
                _close_figures()
        if rules.get("returns") == "function" and callable(value):
            # Kept here and called by handle: a function cannot cross to the parent.
            if len(returned) >= MAX_RETURNED:
                return {
                    "error": {
                        "ename": "RuntimeError",
                        "evalue": f"more than {MAX_RETURNED} functions were returned in one check",
                    }
                }
            returned[len(returned)] = value
            return {"handle": len(returned) - 1}
        try:
            return {"value": encode(value)}
        except TypeError as error:
            return {
                "error": {
                    "ename": "TypeError",
                    "evalue": f"it returned {error}; return numbers or numpy arrays",
                }
            }

    for raw in channel_in:
        request = loads(raw)
        op = request.get("op")
        if op == "hello":
            hidden = request.get("hidden") or []
            seen = {}
            for path in hidden:
                if isinstance(path, str) and os.path.exists(path):
                    seen[path] = sorted(os.listdir(path)) if os.path.isdir(path) else None
            send(
                {
                    "seen": encode(seen),
                    "pendlab": os.path.realpath(pendlab.__file__),
                    "grader": _grader_entries(),
                }
            )
        elif op == "exec":
            send(
                execute(
                    str(request.get("source", "")),
                    request.get("count"),
                    request.get("replay") is True,
                )
            )
        elif op == "lookup":
            send(lookup(str(request.get("name"))))
        elif op == "call":
            send(call(request))
        else:
            send({"error": {"ename": "ProtocolError", "evalue": f"unknown op {op!r}"}})
