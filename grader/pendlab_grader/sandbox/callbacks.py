"""Calls back to the grader: the grader's version of a function, run in the grader's process.

A check grades one function. Where that function calls another function the check binds (the
grader's own version of another graded function), the child never holds that version: it binds
a stand-in (:func:`stand_ins`), and calling the stand-in asks the grader to run its version.
While the grader waits for a call's answer it serves such requests (:class:`Callbacks`), and
the stand-in returns what the grader's version returned, or raises what it raised.

The protocol, inside one ``call`` request (:mod:`pendlab_grader.sandbox.codec`'s messages):

- the child, instead of its answer: ``{"op": "callback", "name": ..., "args": [...]}``, with
  ``"kwargs": {...}`` if there are any, the arguments encoded as plain data, and it waits;
- the grader: ``{"op": "return", "value": ...}`` or ``{"op": "return", "error": {"ename": ...,
  "evalue": ...}}``, and it goes on waiting for the call's answer.

The grader runs only the functions bound for the call in progress, and holds the child to the
rules of the channel: a request outside a call, a malformed one, one longer than
:data:`MAX_REQUEST` bytes, one sent before the last was answered, or more than
:data:`MAX_CALLBACKS` in one call is a garbled channel, which costs the call and the child. The
call's deadline does not move: the time the grader spends on the child's requests is the
call's time, and the grader's version is told the deadline, so that a long run ends there.

Both sides live here: the child imports this module, which imports nothing of the grader's but
the wire format.
"""

from __future__ import annotations

import builtins
import contextlib
from collections.abc import Callable, Iterator, Mapping, MutableMapping, Sequence
from typing import Any

from .codec import MAX_OUTPUT, decode, encode
from .errors import ProtocolError

__all__ = ["MAX_CALLBACKS", "MAX_REQUEST", "Callbacks", "raised", "stand_ins"]

#: The most requests a child may make during one call (a run of exercise 8's controller, 20 s
#: at 100 Hz, makes a few thousand; an integrator a few tens of thousands).
MAX_CALLBACKS = 1_000_000
#: The longest request line, in bytes: arguments are states, gains and time grids.
MAX_REQUEST = 1024 * 1024

#: What a function the grader runs for a call is called with: the decoded positional and
#: keyword arguments, and the ``time.monotonic()`` by which the call must have ended.
Served = Callable[[list, dict, float], Any]


# --- the grader's side --------------------------------------------------------------------------


def _error(ename: str, evalue: str) -> dict:
    return {"op": "return", "error": {"ename": ename, "evalue": evalue[:MAX_OUTPUT]}}


class Callbacks:
    """The functions the grader runs for one call's requests, by the names the child binds.

    Parameters
    ----------
    functions : mapping of str to callable
        ``function(args, kwargs, deadline)`` for each name (the type ``Served``).
    """

    def __init__(self, functions: Mapping[str, Served]):
        self.functions = dict(functions)
        self.count = 0

    def names(self) -> list[str]:
        """The names the child binds stand-ins for, in order."""
        return sorted(self.functions)

    def answer(self, request: dict, deadline: float) -> dict:
        """Run the function `request` asks for; the reply to send.

        Raises
        ------
        ProtocolError
            If the request is malformed or one too many for this call.
        """
        self.count += 1
        if self.count > MAX_CALLBACKS:
            raise ProtocolError(f"more than {MAX_CALLBACKS} requests in one call")
        name = request.get("name")
        args = decode(request.get("args"))
        kwargs = decode(request["kwargs"]) if "kwargs" in request else {}
        if not (isinstance(name, str) and isinstance(args, list) and isinstance(kwargs, dict)):
            raise ProtocolError("a malformed request")
        function = self.functions.get(name)
        if function is None:
            return _error(
                "RuntimeError",
                f"the grader's version of `{name}` is not bound here: it runs only during a call "
                "of the check that binds it",
            )
        try:
            value = function(args, kwargs, deadline)
        except Exception as error:  # the grader's version refused the arguments it was given
            return _error(type(error).__name__, str(error))
        try:
            return {"op": "return", "value": encode(value)}
        except TypeError as error:
            return _error(
                "TypeError",
                f"the grader's version of `{name}` returned {error}, which it does not send",
            )


# --- the child's side ---------------------------------------------------------------------------


def raised(error: Any) -> Exception:
    """The exception a stand-in raises for the grader's ``error`` reply: the built-in exception
    of that name if there is one, else a ``RuntimeError`` naming it."""
    error = error if isinstance(error, dict) else {}
    ename, evalue = str(error.get("ename", "Error")), str(error.get("evalue", ""))
    cls = getattr(builtins, ename, None)
    if isinstance(cls, type) and issubclass(cls, Exception):
        with contextlib.suppress(Exception):
            return cls(evalue)
    return RuntimeError(f"{ename}: {evalue}")


def _stand_in(name: str, ask: Callable[[str, tuple, dict], Any]) -> Callable:
    def grader_version(*args: Any, **kwargs: Any) -> Any:
        return ask(name, args, kwargs)

    grader_version.__name__ = grader_version.__qualname__ = name
    grader_version.__doc__ = f"The grader's version of `{name}`, run in the grader's process."
    return grader_version


@contextlib.contextmanager
def stand_ins(
    namespace: MutableMapping[str, Any],
    names: Sequence[str],
    ask: Callable[[str, tuple, dict], Any],
) -> Iterator[None]:
    """Bind a stand-in for each of `names` in `namespace` for the block: calling it returns
    ``ask(name, args, kwargs)``. The namespace's own entries are put back afterwards (or
    removed, if it had none)."""
    missing = object()
    saved = {name: namespace.get(name, missing) for name in names}
    try:
        for name in names:
            namespace[name] = _stand_in(name, ask)
        yield
    finally:
        for name, value in saved.items():
            if value is missing:
                namespace.pop(name, None)
            else:
                namespace[name] = value
