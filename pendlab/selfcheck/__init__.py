"""The student's self-checks: what a test cell of an exercise notebook runs in the student's kernel.

It holds no answer: a self-check compares with the expected values recorded for the public
cases when the course was released (``cases/``, data), or with properties that need no answer
(the poles of A − BK, the rod caught, shapes and finiteness). The grade itself is computed by
the course's grader, which students never install.

- :mod:`~pendlab.selfcheck.runner`: :func:`run_check`, what a test cell calls;
- :mod:`~pendlab.selfcheck.records`: the recorded public cases;
- :mod:`~pendlab.selfcheck.steps` and :mod:`~pendlab.selfcheck.properties`: the comparisons;
- :mod:`~pendlab.selfcheck.reading`: calling the student's functions and reading their answers;
- :mod:`~pendlab.selfcheck.poles`: pole sets compared; :mod:`~pendlab.selfcheck.frames`: where
  the student's code raised.
"""

import importlib

#: Where each public name lives; imported on first use (PEP 562), so that the sandbox's child,
#: which needs only :mod:`~pendlab.selfcheck.frames`, does not import the comparisons.
_HOMES = {"CheckFailed": "errors", "run_check": "runner"}


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'pendlab.selfcheck' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_HOMES})


__all__ = ["CheckFailed", "run_check"]
