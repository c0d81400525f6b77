"""The grader's side: a submission's answer cells in a child, and the calls a check makes.

A :class:`Sandbox` holds one submission. It starts a child
(:class:`~pendlab_grader.sandbox.process.ChildProcess`), checks what the child can see, which
pendlab it imported and that it cannot import the grader, and runs the answer cells in it,
recording each cell's outputs. A check then receives :meth:`Sandbox.namespace`: its entries are
stand-ins, and calling one sends the arguments to the child, which calls the student's function
and sends back plain data, decoded strictly here (:mod:`pendlab_grader.sandbox.codec`). The
grader's versions of other functions that a call binds run here, when the child asks for them
(:mod:`pendlab_grader.sandbox.callbacks`).

A child that crashes, hangs, exhausts its limits or garbles the protocol costs the call in
progress, or the answer cell it was running; the other cells are replayed in a fresh child, and
:meth:`Sandbox.restart` brings a fresh child with the same answer cells for the next check.

What one notebook may cost is bounded, whatever its cells do: it has one wall-clock budget
(``notebook_timeout`` of :class:`~pendlab_grader.sandbox.limits.Timeouts`) for its cells, their
replays and its checks' calls together; at most :data:`MAX_CELLS` answer cells run; and the earlier
cells are replayed for the first :data:`LOSSES_REPLAYED` cells that lose the child, not for
later ones. Without these a notebook whose cells alternately sleep and crash the child would
cost time growing with the square of its length.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from . import confine as confinement
from .callbacks import Callbacks, Served
from .codec import decode, encode
from .confine import confinement_requested
from .errors import ProtocolError, SandboxUnavailable, student_error
from .hooks import ChildHooks
from .limits import ResourceLimits, Timeouts
from .outputs import CellResult, clean_error, clean_outputs, error_output
from .process import ChildDied, ChildProcess
from .spares import Spares

__all__ = ["LOSSES_REPLAYED", "MAX_CELLS", "Sandbox", "StudentFunction"]

#: At most this many answer cells of a notebook run, ten times the most a solution has; the
#: later ones are not run and say why.
MAX_CELLS = 100
#: How many times a cell that loses the child (it crashed, hung or ran out of memory in it, or
#: when run again) is followed by a fresh child that runs the kept cells before it again. After
#: that a fresh child starts empty, and the checks' restarts replay only the cells after the
#: last cell lost: replaying after every loss makes a notebook's cost grow with the square of
#: its length. A call that loses the child is not counted: each check loses one at most.
LOSSES_REPLAYED = 2


class StudentFunction:
    """A stand-in for a function of the submission: calling it calls the function in the child.

    A function that a student's function returned (a controller, say) stays in the child; its
    stand-in carries the child's handle for it and the rules of the call that returned it (and
    the grader's versions that call bound), which hold again for each of its calls.
    """

    def __init__(
        self,
        sandbox: Sandbox,
        name: str,
        *,
        handle: tuple[int, int] | None = None,
        rules: dict | None = None,
        serve: Mapping[str, Served] | None = None,
    ):
        self._sandbox = sandbox
        self._handle = handle
        self._rules = rules
        self._serve = serve
        self.__name__ = name

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self._handle is None:
            return self._sandbox.call(self.__name__, *args, **kwargs)
        return self._sandbox.call(
            self.__name__,
            *args,
            _rules=self._rules,
            _serve=self._serve,
            _handle=self._handle,
            **kwargs,
        )

    def forces_asked(self, p, x0, sample_time: float, n: int, u_max, fall: bool = False):
        """Run the returned function in the child as a digital controller: the forces it asked
        for (:func:`pendlab.simulation.held.forces_asked`), under the rules of its call."""
        if self._handle is None:
            raise TypeError("only a function that a student's function returned runs as a loop")
        return self._sandbox.call(
            self.__name__,
            p,
            list(map(float, x0)),
            float(sample_time),
            int(n),
            u_max,
            bool(fall),
            _rules=self._rules,
            _serve=self._serve,
            _handle=self._handle,
            _loop=True,
        )

    def __repr__(self) -> str:
        if self._handle is None:
            return f"<student function {self.__name__}>"
        return f"<function returned by student function {self.__name__}>"


class SandboxNamespace(Mapping[str, Any]):
    """The submission's globals as seen by a check: stand-ins for functions, copies of data.

    It is the sandbox's runner (``pendlab_grader.runners.Runner``): :meth:`call` runs a function in
    the child under a check's rules.
    """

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

    def call(
        self,
        name: str,
        args: Sequence[Any],
        *,
        bind: Mapping[str, Served],
        withhold: str | Mapping[str, str] | None,
        returns_function: bool = False,
    ) -> Any:
        """Call ``name`` in the child with the grader's versions of the functions in `bind` in
        its namespace and, if `withhold` is given, inside the sandbox's withhold hook called with
        that message (:class:`~pendlab_grader.sandbox.hooks.ChildHooks`).

        The child binds a stand-in for each name of `bind`; when the student's code calls one,
        ``bind[name](args, kwargs, deadline)`` runs here and its value goes back
        (:mod:`pendlab_grader.sandbox.callbacks`). With `returns_function`, a function it
        returns comes back as a :class:`StudentFunction` whose calls run in the child under the
        same rules.
        """
        hooks = self._sandbox.hooks
        rules: dict[str, Any] = {"bind": sorted(bind)}
        if withhold is not None:
            if hooks.withhold is None:
                raise ValueError("this sandbox has no withhold hook (ChildHooks.withhold)")
            rules["enter"] = [[hooks.withhold, withhold]]
        if returns_function:
            rules["returns"] = "function"
        return self._sandbox.call(name, *args, _rules=rules, _serve=dict(bind))

    def fresh(self) -> SandboxNamespace:
        """The submission in a new child (:meth:`Sandbox.renew`): nothing that the calls so far
        left in the child's memory survives. The check's clock runs on."""
        self._sandbox.renew()
        return SandboxNamespace(self._sandbox)


class Sandbox:
    """A confined child interpreter holding one submission's answer cells.

    Parameters
    ----------
    cells : sequence of str
        The answer cells' sources, in notebook order; they run in an IPython shell, so magics,
        shell escapes, ``display`` and top-level ``await`` work as in Jupyter.
    limits : ResourceLimits, optional
        What the child is held to (default: ``ResourceLimits()``).
    timeouts : Timeouts, optional
        How long to wait for the child (default: ``Timeouts()``).
    confine : bool, optional
        Isolate the child's file system (default: yes, unless ``PENDLAB_SANDBOX=unconfined``).
    hidden_paths : sequence of str, optional
        Paths the child must not see; the child checks this at start-up and the sandbox refuses
        to run if any of them is visible. The current directory is always among them.
    spares : Spares, optional
        Children started ahead of time: a new child is taken from here if one with the same
        limits and confinement is held, and started otherwise.
    refill : bool, default False
        Each time a child has been taken or started, start the next spare in `spares`, so that
        a restart or the next sandbox with the same limits does not wait for an interpreter.
    counts : sequence of int, optional
        The execution count of each cell, the ``In [n]`` the notebook shows beside it; the
        child runs the cell under that number, so that its tracebacks name the cell as the
        feedback does (default: 1, 2, …).
    hooks : ChildHooks, optional
        What the child runs around a check's calls: the withholding, a returned function run
        as a loop, where an error was raised (default: nothing; the grader gives the course's,
        ``pendlab_grader.reference.CHILD_HOOKS``).

    Raises
    ------
    ValueError
        If `refill` is asked for without `spares` to hold the spare.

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
        limits: ResourceLimits | None = None,
        timeouts: Timeouts | None = None,
        confine: bool | None = None,
        hidden_paths: Sequence[str] = (),
        spares: Spares | None = None,
        refill: bool = False,
        counts: Sequence[int] | None = None,
        hooks: ChildHooks | None = None,
    ):
        if refill and spares is None:
            raise ValueError("refill=True needs the spares to start the next spare in")
        self.cells = list(cells)
        self.counts = list(range(1, len(self.cells) + 1)) if counts is None else list(counts)
        if len(self.counts) != len(self.cells) or not all(
            isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in self.counts
        ):
            raise ValueError(
                f"counts must hold one whole number > 0 per cell ({len(self.cells)}), "
                f"got {counts!r}"
            )
        self.limits = limits or ResourceLimits()
        self.timeouts = timeouts or Timeouts()
        self.hooks = hooks or ChildHooks()
        self.confine = confinement_requested(confine)
        self.hidden_paths = [os.path.abspath(p) for p in (*hidden_paths, os.getcwd())]
        self.cell_results: list[CellResult] = [CellResult() for _ in self.cells]
        self._skip: set[int] = set()
        self._child: ChildProcess | None = None
        self._check_deadline = math.inf
        self._dead: str | None = None
        self._generation = 0  # counts the children: a returned function lives in one of them
        self._deadline = math.inf  # when the notebook's budget ends, from start() on
        self._spent: str | None = None  # why nothing more runs, once the budget is used up
        self._losses: list[str] = []  # the cells that lost a child, in order: "In [4]", …
        self._first = 0  # the first cell a fresh child runs again: after the last one lost
        self.spares = spares
        self.refill = refill
        self.restarts = 0

    # lifecycle

    def __enter__(self) -> Sandbox:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the child and execute the answer cells; record each cell's outputs.

        The notebook's budget (``timeouts.notebook_timeout``) starts with the first cell.
        """
        self._spawn()
        self._deadline = time.monotonic() + self.timeouts.notebook_timeout
        for index in range(len(self.cells)):
            if index in self._skip:
                continue
            if index >= MAX_CELLS:
                self._not_run(
                    index,
                    f"a notebook may have at most {MAX_CELLS} code cells besides its tests, and "
                    f"this is number {index + 1}; put your work in fewer cells",
                )
                continue
            if self._spent is not None:
                self._not_run(index, self._spent)
                continue
            try:
                reply = self._request(self._exec(index), self.timeouts.cell_timeout)
            except ChildDied as dead:
                # The cell crashed or hung the child: it alone is lost, the others are replayed.
                self.cell_results[index] = CellResult(error=error_output("CellError", str(dead)))
                self._lose(index)
                continue
            error = clean_error(reply.get("error"))
            if error is not None and error["ename"] == "NameError" and self._forgetting():
                error["evalue"] += f" — {self._forgetting()}"
                error["traceback"].append(self._forgetting())
            self.cell_results[index] = CellResult(
                outputs=clean_outputs(reply.get("outputs")), error=error
            )
            if (error or {}).get("ename") == "MemoryError":
                # The child lives on at its memory limit, holding what the cell took, and would
                # fail every check for it: the cell is lost as if it had crashed the child.
                self._lose(index)

    def _not_run(self, index: int, why: str) -> None:
        self.cell_results[index] = CellResult(error=error_output("CellError", f"not run: {why}"))

    def _lose(self, index: int) -> None:
        """Leave cell `index` out: a fresh child with the cells before it that were kept."""
        self._skip.add(index)
        self._lost(index, index + 1)
        self._renew(index)

    def _lost(self, index: int, resume: int) -> None:
        """Count the child cell `index` lost; past :data:`LOSSES_REPLAYED`, a fresh child runs
        the cells from `resume` on only. The budget's own stop is no loss."""
        if self._spent is None:
            self._losses.append(f"In [{self.counts[index]}]")
            if self._forgetting():
                self._first = resume

    def _forgetting(self) -> str:
        """Why the earlier cells are no longer in the child, or "" while they are replayed."""
        if len(self._losses) <= LOSSES_REPLAYED:
            return ""
        return (
            f"your code stopped the grader's Python process {len(self._losses)} times "
            f"({', '.join(self._losses)}), and after stop {LOSSES_REPLAYED} the grader no "
            "longer runs the cells before a stop again, so what they defined is gone"
        )

    def _renew(self, before: int) -> None:
        """A fresh child in place of the lost one, running again the kept cells before `before`
        (after the last cell lost, past :data:`LOSSES_REPLAYED`); none once the budget is used
        up."""
        self._kill()
        while self._spent is None:
            self._spawn()
            for index in range(self._first, before):
                if index in self._skip:
                    continue
                try:
                    self._request(self._exec(index, replay=True), self.timeouts.cell_timeout)
                except ChildDied as dead:
                    self._kill()
                    if self._spent is None:
                        self.cell_results[index] = CellResult(
                            error=error_output("CellError", str(dead))
                        )
                        self._skip.add(index)
                        self._lost(index, before + 1)
                    break
            else:
                return

    def _exec(self, index: int, *, replay: bool = False) -> dict:
        """The request to run cell `index`; a `replay`'s outputs are not kept, so the child
        renders no figure for them."""
        return {
            "op": "exec",
            "source": self.cells[index],
            "index": index,
            "count": self.counts[index],
            "replay": replay,
        }

    def restart(self) -> None:
        """Replace the child by a fresh one holding the same answer cells.

        Once more than :data:`LOSSES_REPLAYED` cells have lost a child, it holds only the cells
        after the last of them; once the notebook's budget is used up, there is none.
        """
        self._kill()
        if self._spent is None:
            self.restarts += 1
        self._renew(len(self.cells))

    def renew(self) -> None:
        """Replace the child by a fresh one holding the same answer cells, as a check asks (not
        counted as a restart): it holds nothing of the calls made in the one before."""
        self._kill()
        self._renew(len(self.cells))

    def ensure_alive(self) -> None:
        """Restart the child if the last call killed it."""
        if self._dead is not None or self._child is None or not self._child.alive():
            self.restart()

    def close(self) -> None:
        """Stop the child and remove its files."""
        self._kill()

    # the calls a check makes

    def namespace(self) -> Mapping[str, Any]:
        """A fresh read-only view of the submission's globals for one check.

        It also starts the check's clock: all calls of one check together may take at most
        ``timeouts.check_timeout`` seconds of the child's time.
        """
        self._check_deadline = time.monotonic() + self.timeouts.check_timeout
        return SandboxNamespace(self)

    def lookup(self, name: str) -> Any:
        """A stand-in for a function, a copy of plain data, or :class:`KeyError` if undefined."""
        reply = self._call_request({"op": "lookup", "name": name}, name)
        kind = reply.get("kind")
        if kind == "missing":
            if self._forgetting():
                raise student_error("NameError")(
                    f"`{name}` is not defined here: {self._forgetting()}"
                )
            raise KeyError(name)
        if kind == "callable":
            return StudentFunction(self, name)
        if kind == "value":
            return decode(reply.get("value"))
        if kind == "unsupported":
            return _Unsupported(str(reply.get("type", "object")))
        raise student_error("ProtocolError")("the child sent a malformed reply")

    def call(
        self,
        name: str,
        *args: Any,
        _rules: dict | None = None,
        _serve: Mapping[str, Served] | None = None,
        _handle: tuple[int, int] | None = None,
        _loop: bool = False,
        **kwargs: Any,
    ) -> Any:
        """Call the submission's function ``name`` in the child; return its decoded result.

        ``_rules`` (from the namespace's ``call``) names the functions the child binds
        stand-ins for, the hooks it enters around the call and the one that says where an error
        was raised, and whether a function it returns is kept in the child; ``_serve`` holds
        what runs here when a stand-in is called. ``_handle`` (the child's handle and which
        child) calls such a kept function instead, and ``_loop`` runs it with the loop hook.
        """
        try:
            payload = {
                "op": "call",
                "name": name,
                "args": encode(list(args)),
                "kwargs": encode(dict(kwargs)),
                "rules": encode({"where": self.hooks.where, **(_rules or {})}),
            }
        except TypeError as error:
            raise TypeError(f"only plain data can be passed to student code: {error}") from None
        if _handle is not None:
            handle, generation = _handle
            if generation != self._generation:
                raise student_error("CrashError")(
                    f"not called: the function `{name}` returned lived in a grader's process "
                    "that has been restarted since"
                )
            payload["handle"] = handle
            if _loop:
                if self.hooks.loop is None:
                    raise ValueError("this sandbox has no loop hook (ChildHooks.loop)")
                payload["loop"] = self.hooks.loop
        reply = self._call_request(payload, name, Callbacks(_serve or {}))
        if reply.get("error") is not None:
            error = clean_error(reply["error"]) or {}
            evalue = error.get("evalue", "")
            if error.get("ename") == "MemoryError":
                # The child lives on at its memory limit, holding what the student's code took:
                # every later call would fail for that, so the next check gets a fresh child.
                self._dead = "it ran out of memory"
                self._kill()
            elif error.get("ename") == "NameError" and self._forgetting():
                evalue += f" — {self._forgetting()}"
            raise student_error(error.get("ename", "Error"))(evalue)
        handle = reply.get("handle")
        if handle is not None and (_rules or {}).get("returns") == "function":
            if not isinstance(handle, int) or isinstance(handle, bool):
                raise student_error("ProtocolError")("the child sent a malformed handle")
            return StudentFunction(
                self, name, handle=(handle, self._generation), rules=_rules, serve=_serve
            )
        try:
            return decode(reply.get("value"))
        except ProtocolError as error:
            self._dead = f"garbled reply ({error})"
            self._kill()
            raise student_error("ProtocolError")(
                f"the grader could not read what `{name}` returned ({error})"
            ) from None

    def _call_request(self, payload: dict, name: str, callbacks: Callbacks | None = None) -> dict:
        if self._spent is not None:
            raise student_error("TimeoutError")(f"not called: {self._spent}")
        if self._dead is not None:
            raise student_error("CrashError")(
                f"not called: your code stopped the grader's Python process earlier in this "
                f"check ({self._dead})"
            )
        timeout = self.timeouts.call_timeout
        left = self._check_deadline - time.monotonic()
        if left < timeout:
            if left <= 0:
                raise student_error("TimeoutError")(
                    f"not called: this check has already used its {self.timeouts.check_timeout:g} s"
                )
            timeout = left
        try:
            return self._request(payload, timeout, callbacks)
        except ChildDied as dead:
            self._dead = str(dead)
            self._kill()
            raise student_error(dead.ename)(str(dead)) from None

    # the child process

    def _spawn(self) -> None:
        self._dead = None
        self._generation += 1
        spare = self.spares.take(self.limits, self.confine) if self.spares is not None else None
        self._child = spare or ChildProcess.launch(self.limits, self.confine)
        # Unconfined (the explicit opt-out), the course is visible by design: nothing to verify.
        hidden = [*self.hidden_paths, *confinement.grader_paths()] if self.confine else []
        try:
            # Not on the notebook's budget: a child that is slow to start is the grader's cost.
            hello = self._child.request(
                {"op": "hello", "hidden": hidden}, self.timeouts.startup_timeout
            )
        except ChildDied as dead:
            detail = self._child.stderr_tail()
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
        grader = hello.get("grader")
        if self.confine and not (
            isinstance(grader, list)
            and all(isinstance(entry, str) for entry in grader)
            and set(grader) <= confinement.RUNTIME_ENTRIES
        ):
            self._kill()
            raise SandboxUnavailable(
                f"the sandbox is not confined: the child can import the grader's {grader!r}, "
                "not only its sandbox; refusing to run student code"
            )
        if self.refill:
            self.spares.prelaunch(self.limits, self.confine)

    def _kill(self) -> None:
        child, self._child = self._child, None
        if child is not None:
            child.close()

    def _request(self, message: dict, timeout: float, callbacks: Callbacks | None = None) -> dict:
        """The child's answer within `timeout` and what is left of the notebook's budget.

        Raises
        ------
        ChildDied
            If the child stopped answering; as a ``TimeoutError`` saying so if the budget ran
            out first, after which nothing more runs.
        """
        if self._child is None:
            raise ChildDied("the process is not running", "CrashError")
        left = self._deadline - time.monotonic()
        if left >= timeout:
            return self._child.request(message, timeout, callbacks)
        if left > 0:
            try:
                return self._child.request(message, left, callbacks)
            except ChildDied as dead:
                if dead.ename != "TimeoutError":
                    raise
        self._spent = (
            f"this notebook used its budget of {self.timeouts.notebook_timeout:g} s for its "
            "cells, their runs again after a crash and its checks together"
        )
        raise ChildDied(f"{self._spent}; it was stopped here", "TimeoutError")


class _Unsupported:
    """What a check sees for a global that is neither a function nor plain data."""

    def __init__(self, type_name: str):
        self.type_name = type_name

    def __repr__(self) -> str:
        return f"<{self.type_name} from the submission>"
