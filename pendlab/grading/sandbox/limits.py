"""What the child is held to and how long the parent waits for it."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Limits"]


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
