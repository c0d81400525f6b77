"""How a check calls a student's function: one protocol, run in the grader's process or in a child.

A check grades one function. Its call runs under the assignment's rules: the grader's versions of
the assignment's other graded functions stand in for the student's (`bind`: each is
``run(args, kwargs, deadline)``, :func:`pendlab_grader.reference.served`), and where the function
builds a loop pendlab's simulation is withheld (`withhold`, the message it then raises with).
Two runners keep these rules:

- :class:`LocalRunner`, on a namespace of this process (the tests, the public cases' recorder,
  the exercise pages' check of their text): the stand-ins are bound in the namespace for the
  call;
- the sandbox's namespace (:class:`pendlab_grader.sandbox.parent.SandboxNamespace`): the child
  binds stand-ins that ask this process to run the grader's versions, and they never enter it.

:class:`pendlab_grader.base.Answers` uses the namespace itself where it is a :class:`Runner`,
and a :class:`LocalRunner` on it otherwise.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from typing import Any, Protocol, runtime_checkable

from .sandbox.callbacks import Served

__all__ = ["LocalRunner", "Runner", "Served"]


@runtime_checkable
class Runner(Protocol):
    """Calls a student's function under a check's rules."""

    def call(
        self,
        name: str,
        args: Sequence[Any],
        *,
        bind: Mapping[str, Served],
        withhold: str | Mapping[str, str] | None,
        returns_function: bool = False,
    ) -> Any:
        """Call the student's `name` with `args`, the functions of `bind` standing in for the
        student's of the same names and, if `withhold` is given, what it names withheld (the
        rules of :func:`pendlab.withholding.withheld`: the simulation's message, or a
        mapping). With `returns_function`, a function it returns is returned so that each of
        its calls runs under the same rules."""

    def fresh(self) -> Runner:
        """A runner of the same submission in which nothing of the calls so far survives."""


class LocalRunner:
    """The :class:`Runner` of a namespace in this process: the stand-ins are bound in it.

    The namespace's own entries are put back after each call (or removed, if it had none); a
    namespace that cannot be written to runs its functions without stand-ins.
    """

    def __init__(self, namespace: Mapping[str, Any]):
        self._namespace = namespace

    def call(
        self,
        name: str,
        args: Sequence[Any],
        *,
        bind: Mapping[str, Served],
        withhold: str | Mapping[str, str] | None,
        returns_function: bool = False,
    ) -> Any:
        function = self._namespace[name]
        value = self._under_the_rules(function, args, bind, withhold)
        if returns_function and callable(value):
            return functools.partial(self._returned, value, bind, withhold)
        return value

    def fresh(self) -> LocalRunner:
        """This runner: a namespace of this process has no new process to offer."""
        return self

    def _returned(self, function, bind, withhold, *args):
        return self._under_the_rules(function, args, bind, withhold)

    def _under_the_rules(
        self,
        function: Callable[..., Any],
        args: Sequence[Any],
        bind: Mapping[str, Served],
        withhold: str | Mapping[str, str] | None,
    ) -> Any:
        from pendlab.simulation import withheld

        namespace = self._namespace if isinstance(self._namespace, MutableMapping) else {}
        missing = object()
        saved = {name: namespace.get(name, missing) for name in bind}
        try:
            for name, run in bind.items():
                namespace[name] = _stand_in(name, run)
            with withheld(withhold):
                return function(*args)
        finally:
            for name, value in saved.items():
                if value is missing:
                    namespace.pop(name, None)
                else:
                    namespace[name] = value


def _stand_in(name: str, run: Served) -> Callable[..., Any]:
    from pendlab.simulation import withheld

    def stand_in(*args: Any, **kwargs: Any) -> Any:
        # The grader's version runs outside the rules that withhold pendlab's simulation from
        # the student's function, as it does in the grading process when a child asks for it.
        with withheld({}):
            return run(list(args), dict(kwargs), math.inf)

    stand_in.__name__ = stand_in.__qualname__ = name
    return stand_in
