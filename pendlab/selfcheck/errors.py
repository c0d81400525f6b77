"""The one failure a self-check reports: :class:`CheckFailed`."""

from __future__ import annotations

__all__ = ["CheckFailed"]


class CheckFailed(AssertionError):
    """A check failed; the message tells the student what to fix, never the answer."""
