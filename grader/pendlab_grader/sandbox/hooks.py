"""What the child runs around a student's call, as the grading code asks: no course's own.

The parent names each hook as ``"module:attribute"``, and the child imports it there (from what
its file system holds: the course package and the sandbox). A sandbox made without hooks runs a call
as it is; the grader gives the course's (``pendlab_grader.reference.CHILD_HOOKS``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

__all__ = ["ChildHooks"]


@dataclass(frozen=True)
class ChildHooks:
    """The child's hooks for the calls of a check, each ``"module:attribute"`` or None.

    Attributes
    ----------
    withhold : str or None
        A context manager, called with the call's `withhold` message, that the call runs
        inside (what a check withholds from the student's function).
    loop : str or None
        ``loop(function, *args)``: runs a function the student's function returned as a loop
        in the child, and returns what the parent is to see of it
        (:meth:`pendlab_grader.sandbox.parent.StudentFunction.forces_asked`).
    where : str or None
        ``where(exception, shell) -> str``: appended to the message of an exception the
        student's code raised in a call, to say where it raised.

    Raises
    ------
    ValueError
        For a hook that is not of the form ``"module:attribute"``.
    """

    withhold: str | None = None
    loop: str | None = None
    where: str | None = None

    def __post_init__(self) -> None:
        for field in fields(self):
            target = getattr(self, field.name)
            if target is None:
                continue
            module, _, attribute = str(target).partition(":")
            if not (isinstance(target, str) and module and attribute.isidentifier()):
                raise ValueError(
                    f'the hook {field.name} must be "module:attribute" or None, not {target!r}'
                )
