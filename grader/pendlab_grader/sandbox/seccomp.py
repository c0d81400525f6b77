"""The system calls a confined child may not make: a seccomp filter that bubblewrap loads.

A child's namespaces keep one submission from another's files and processes, but a template's
children share its IPC namespace, its uid and its kernel keyrings, and objects made there
outlive the child that made them (:mod:`pendlab_grader.sandbox.forkserver`). The filter refuses
with ``EPERM`` whatever could carry data to the next child or hold memory outside the child's
address space, and nothing an honest notebook needs:

- System V shared memory, message queues and semaphores, and POSIX message queues;
- the kernel keyring (``add_key``, ``keyctl``, ``request_key``);
- setting extended attributes (``user.*`` on the working directory would outlive its files);
- new namespaces (``unshare``, ``clone`` with a namespace flag, ``setns``) and mounts: as root
  bubblewrap cannot forbid user namespaces (its ``--disable-userns`` needs a user namespace of
  its own, and the child's uid is the machine's), so the filter does;
- ``io_uring``, which could make the refused calls without a system call of their own, and
  ``memfd_create``, whose pages belong to no address space.

``clone3`` fails with ``ENOSYS``: its flags lie in memory, where a filter cannot read them, and
the C library then falls back to ``clone``, whose flags it can. So does every system call newer
than the libseccomp building the filter knows: a kernel's next way to set an attribute or make
a namespace is refused until the filter is rebuilt with a library that names it.

The filter is built with libseccomp (through ``pyseccomp``) in the grader, exported as BPF and
handed to bubblewrap's ``--seccomp``, which loads it in the child just before the child's own
program starts; every process of the child inherits it and none can remove it.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os

from .confine import OPT_OUT_VARIABLE
from .errors import SandboxUnavailable

__all__ = ["REFUSED", "program", "program_fd"]

#: What the filter refuses with EPERM, by what it would reach.
REFUSED: dict[str, tuple[str, ...]] = {
    "System V IPC": (
        "shmget",
        "shmat",
        "shmctl",
        "shmdt",
        "msgget",
        "msgsnd",
        "msgrcv",
        "msgctl",
        "semget",
        "semop",
        "semtimedop",
        "semctl",
    ),
    "POSIX message queues": (
        "mq_open",
        "mq_unlink",
        "mq_timedsend",
        "mq_timedreceive",
        "mq_notify",
        "mq_getsetattr",
    ),
    "the kernel keyring": ("add_key", "keyctl", "request_key"),
    "extended attributes": ("setxattr", "lsetxattr", "fsetxattr", "setxattrat"),
    "namespaces": ("setns",),
    "mounts": (
        "mount",
        "umount2",
        "pivot_root",
        "open_tree",
        "open_tree_attr",
        "move_mount",
        "fsopen",
        "fsconfig",
        "fsmount",
        "fspick",
        "mount_setattr",
    ),
    "io_uring": ("io_uring_setup", "io_uring_enter", "io_uring_register"),
    "memory outside the address space": ("memfd_create", "memfd_secret"),
}

#: The flags of ``clone`` and ``unshare`` that make a namespace (``CLONE_NEWTIME``, 0x80, only
#: ``unshare`` takes: in ``clone``'s first argument those bits are the exit signal's).
_NAMESPACE_FLAGS = {
    "CLONE_NEWNS": 0x00020000,
    "CLONE_NEWCGROUP": 0x02000000,
    "CLONE_NEWUTS": 0x04000000,
    "CLONE_NEWIPC": 0x08000000,
    "CLONE_NEWUSER": 0x10000000,
    "CLONE_NEWPID": 0x20000000,
    "CLONE_NEWNET": 0x40000000,
}
_CLONE_NEWTIME = 0x00000080

#: System call numbers up to this bound that the library does not name fail with ENOSYS (no
#: architecture's native table reaches it).
_NUMBERS = 1024


def _library():
    try:
        import pyseccomp
    except (ImportError, RuntimeError, OSError) as error:
        raise SandboxUnavailable(
            "confining student code needs libseccomp (package libseccomp2) and the Python "
            f"package pyseccomp, to refuse what would outlive the child ({error}): install "
            f"them, or set {OPT_OUT_VARIABLE}=unconfined to grade without confinement"
        ) from None
    return pyseccomp


@functools.lru_cache(maxsize=1)
def program() -> bytes:
    """The filter as BPF, for bubblewrap's ``--seccomp``; built once per process.

    Raises
    ------
    SandboxUnavailable
        If libseccomp or pyseccomp is missing.
    """
    sc = _library()
    refuse = sc.ERRNO(errno.EPERM)
    rules = sc.SyscallFilter(sc.ALLOW)
    # A call made through another architecture's table (int 0x80 on x86-64) escapes the rules
    # written for this one: it kills the process instead.
    rules.set_attr(sc.Attr.ACT_BADARCH, sc.KILL_PROCESS)
    for names in REFUSED.values():
        for name in names:
            number = sc.resolve_syscall(sc.Arch.NATIVE, name)
            # Negative: unknown to this library (newer calls fail as below), or not a call of
            # this architecture.
            if number >= 0:
                rules.add_rule(refuse, number)
    for flag in _NAMESPACE_FLAGS.values():
        rules.add_rule(refuse, "clone", sc.Arg(0, sc.MASKED_EQ, flag, flag))
    for flag in (*_NAMESPACE_FLAGS.values(), _CLONE_NEWTIME):
        rules.add_rule(refuse, "unshare", sc.Arg(0, sc.MASKED_EQ, flag, flag))
    rules.add_rule(sc.ERRNO(errno.ENOSYS), "clone3")
    known = [n for n in range(_NUMBERS) if _named(sc, n)]
    for number in range(max(known) + 1, _NUMBERS):
        rules.add_rule(sc.ERRNO(errno.ENOSYS), number)
    # A binary tree of the rules: a few comparisons per call instead of one per rule (libseccomp
    # before 2.5 knows only the linear form).
    with contextlib.suppress(OSError):
        rules.set_attr(sc.Attr.CTL_OPTIMIZE, 2)
    memory = os.memfd_create("pendlab-seccomp", os.MFD_CLOEXEC)
    with os.fdopen(memory, "w+b") as file:
        rules.export_bpf(file)
        file.seek(0)
        return file.read()


def _named(sc, number: int) -> bool:
    try:
        sc.resolve_syscall(sc.Arch.NATIVE, number)
    except ValueError:
        return False
    return True


def program_fd() -> int:
    """A new file descriptor holding :func:`program`, read from its start; the caller closes
    it once bubblewrap has started (bubblewrap reads it to its end, so it serves one start).

    Raises
    ------
    SandboxUnavailable
        If libseccomp or pyseccomp is missing.
    """
    data = program()
    fd = os.memfd_create("pendlab-seccomp", os.MFD_CLOEXEC)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.lseek(fd, 0, os.SEEK_SET)
    except OSError:
        os.close(fd)
        raise
    return fd
