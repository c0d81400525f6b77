"""What can go wrong in the sandbox, as the grader sees it.

:class:`SandboxUnavailable` stops grading; :class:`ProtocolError` means the child sent what the
wire format does not allow; :class:`StudentError` is the student's code failing during a call,
and costs that call only.
"""

from __future__ import annotations

__all__ = ["ProtocolError", "SandboxUnavailable", "StudentError", "student_error"]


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


def student_error(ename: str) -> type[StudentError]:
    """The subclass of :class:`StudentError` named `ename` (``Error`` if it is no identifier)."""
    ename = ename if ename.isidentifier() else "Error"
    if ename not in _ERROR_CLASSES:
        bases: tuple[type, ...] = (StudentError,)
        if ename == "NotImplementedError":
            bases = (StudentError, NotImplementedError)
        _ERROR_CLASSES[ename] = type(ename, bases, {"__module__": "student"})
    return _ERROR_CLASSES[ename]
