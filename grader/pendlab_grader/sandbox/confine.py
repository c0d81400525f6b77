"""The child's confinement as a bubblewrap (``bwrap``) command line, and why it may not start.

The child interpreter runs in namespaces of its own — user, mount, PID, network, IPC, UTS and
cgroup — set up by bubblewrap. Its root file system is bwrap's tmpfs, made read-only once it
holds read-only binds of ``/usr`` (and the usual links into it), the Python installation, the
environment and pendlab, a fresh ``/proc``, a fresh minimal ``/dev`` and a private, size-limited
``/tmp`` whose ``/tmp/work`` is the working directory. The course directory is not in it. The
environment is cleared, the child starts a new session (no terminal to inject keystrokes into),
dies with the grader and has no capabilities. Bubblewrap loads the seccomp filter of
:mod:`pendlab_grader.sandbox.seccomp` before the child's program starts: no System V or POSIX
IPC, kernel keyring, extended attribute, namespace or mount, nothing that could outlive the
child for the next one to find.

Of the grader, the child gets its runtime alone: the sandbox's own directory, at
``/opt/pendlab/pendlab_grader/sandbox`` beside pendlab at ``/opt/pendlab/pendlab``, under a bare
directory, so that ``pendlab_grader`` is a namespace package holding nothing but ``sandbox``.
Wherever else the grader's package lies in what the child is given (in the environment's
``site-packages``, after a regular install), an empty, read-only tmpfs hides it: no check, no
answer, no secret of the grader's is in the child's file system, to import or to read.

Users: as an ordinary user, bwrap maps the grader's uid to ``nobody`` inside a user namespace.
As root, bwrap sets the namespaces up privileged and the child then becomes an ordinary user of
the machine with a uid of its own that no account uses (``setpriv``), so it owns nothing and can
read only what is world-readable. As an ordinary user bwrap also forbids further user namespaces
(``--disable-userns``); as root it cannot (that option needs a user namespace of bwrap's own, in
which the child's uid would not exist), and the seccomp filter refuses them instead.

Processes: the child sets ``RLIMIT_NPROC`` itself before it runs any student code. As root the
limit counts the processes of the child's own uid, i.e. of this child alone. As an ordinary
user it is set inside the child's user namespace, where Linux (≥ 5.14) counts the namespace's
processes only, not the instructor's. Either way a fork bomb stops at the limit.
"""

from __future__ import annotations

import itertools
import os
import shutil
import sys
from dataclasses import dataclass, field

__all__ = [
    "OPT_OUT_VARIABLE",
    "PENDLAB_ROOT",
    "RUNTIME",
    "RUNTIME_ENTRIES",
    "Layout",
    "bwrap_command",
    "confinement_requested",
    "diagnose",
    "grader_paths",
    "layout",
    "stub_entries",
]

#: Environment variable whose value ``unconfined`` disables the file-system isolation.
OPT_OUT_VARIABLE = "PENDLAB_SANDBOX"

#: Where the grader's own pendlab package is mounted in the child (``PENDLAB_ROOT/pendlab``).
PENDLAB_ROOT = "/opt/pendlab"
#: Where the sandbox's own directory, the one part of the grader the child runs, is mounted.
RUNTIME = PENDLAB_ROOT + "/pendlab_grader/sandbox"
#: What the grader's package may hold as the confined child sees it.
RUNTIME_ENTRIES = frozenset({"sandbox"})
#: The child's working directory, on its private /tmp.
WORKDIR = "/tmp/work"
NOBODY = 65534

_FIX_UNCONFINED = f"{OPT_OUT_VARIABLE}=unconfined grades without confinement, on your own decision"


def confinement_requested(confine: bool | None = None) -> bool:
    """Whether to confine: the argument if given, else unless ``PENDLAB_SANDBOX=unconfined``."""
    if confine is not None:
        return confine
    return os.environ.get(OPT_OUT_VARIABLE, "").strip().lower() != "unconfined"


@dataclass
class Layout:
    """What the child's root file system is made of: read-only binds, links and single files;
    pendlab's directory and the sandbox's, mounted under :data:`PENDLAB_ROOT`; and the
    directories within the binds that an empty tmpfs hides."""

    binds: list[str] = field(default_factory=list)
    links: dict[str, str] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    package: str = ""
    runtime: str = ""
    hidden: list[str] = field(default_factory=list)


def package_directory() -> str:
    """The directory of the pendlab package this process imported."""
    import pendlab

    return os.path.dirname(os.path.realpath(pendlab.__file__))


def runtime_directory() -> str:
    """The directory of the sandbox's own modules, this one's."""
    return os.path.dirname(os.path.realpath(__file__))


def grader_paths() -> list[str]:
    """The grader's package directory, which the confined child must not see: the one whose
    ``sandbox`` this module is."""
    return [os.path.dirname(runtime_directory())]


def _within(path: str, directory: str) -> bool:
    return path == directory or path.startswith(directory.rstrip("/") + "/")


def layout() -> Layout:
    """The file system the child gets: the system's /usr, this Python, this environment, and of
    the grader the sandbox alone."""
    result = Layout(package=package_directory(), runtime=runtime_directory())
    (grader,) = grader_paths()
    for top in ("usr", "bin", "sbin", "lib", "lib32", "lib64", "libx32"):
        path = "/" + top
        if os.path.islink(path):
            result.links[path] = os.readlink(path)
        elif os.path.isdir(path):
            result.binds.append(path)
    wanted = [
        sys.base_prefix,
        sys.prefix,
        os.path.dirname(os.path.realpath(sys.executable)),
    ]
    # Directories the import path holds beyond the prefixes (a .pth file's, an editable
    # install's), but never the current directory, one above it or one inside it: that is the
    # course (its own modules, a checks folder on the grader's path, are the grader's alone).
    here = os.path.realpath(os.getcwd())
    for entry in sys.path:
        path = os.path.realpath(entry or ".")
        course = (here + "/").startswith(path + "/") or (path + "/").startswith(here + "/")
        if os.path.isdir(path) and path != "/" and not course:
            wanted.append(path)
    for path in wanted:
        path = os.path.realpath(path)
        if _within(path, grader):
            continue  # a directory inside the grader's package is the grader's
        if not any(_within(path, b) for b in result.binds):
            result.binds.append(path)
    result.files = [p for p in ("/etc/ld.so.cache", "/etc/localtime") if os.path.isfile(p)]
    # A regular install puts the grader into the environment's site-packages, bound above.
    if any(_within(grader, b) for b in result.binds):
        result.hidden.append(grader)
    return result


def stub_entries(plan: Layout) -> dict[str, set[str]]:
    """For each directory of the child's root on the way to a mount, the entries it holds."""
    stubs: dict[str, set[str]] = {}
    mounts = [*plan.binds, *plan.links, *plan.files, PENDLAB_ROOT + "/pendlab", RUNTIME, WORKDIR]
    for path in [*mounts, "/proc", "/dev"]:
        parts = path.strip("/").split("/")
        for depth in range(len(parts)):
            parent = "/" + "/".join(parts[:depth])
            stubs.setdefault(parent, set()).add(parts[depth])
    return stubs


#: As root, each child gets a uid of its own from here on, that no account uses.
ROOT_MODE_UIDS = 1_500_000_000
_uids = itertools.count()


def fresh_uid() -> int:
    """A uid for one child of a grader running as root: unused, and unique per child."""
    return ROOT_MODE_UIDS + (os.getpid() * 64 + next(_uids) % 64) % 500_000_000


def bwrap_command(
    plan: Layout,
    child: list[str],
    *,
    env: dict[str, str],
    tmpfs_bytes: int,
    bwrap: str,
    as_root: bool,
    uid: int = NOBODY,
    setpriv: str = "/usr/bin/setpriv",
    seccomp_fd: int | None = None,
) -> list[str]:
    """The bwrap command that runs `child` (an argv) confined as this module describes.

    As an ordinary user bwrap makes a user namespace, maps the grader's uid to ``nobody`` in it,
    drops every capability and forbids further user namespaces. As root bwrap sets up the
    namespaces (all but the user namespace) privileged, then the child is started through
    ``setpriv`` as `uid` — an ordinary user in the machine's own user namespace, with no
    capabilities, an empty bounding set and ``no_new_privs``. `seccomp_fd`, a descriptor the
    command is started with, holds the seccomp filter bwrap loads (``--seccomp``).
    """
    command = [bwrap]
    if as_root:
        command += ["--unshare-ipc", "--unshare-pid", "--unshare-net", "--unshare-uts"]
        command += ["--unshare-cgroup-try"]
    else:
        command += ["--unshare-all", "--unshare-user", "--disable-userns"]
        command += ["--cap-drop", "ALL", "--uid", str(NOBODY), "--gid", str(NOBODY)]
    command += ["--die-with-parent", "--new-session", "--clearenv"]
    if seccomp_fd is not None:
        command += ["--seccomp", str(seccomp_fd)]
    command += ["--hostname", "pendlab-sandbox"]
    for name, value in env.items():
        command += ["--setenv", name, value]
    mounts = {*plan.binds, *plan.links, *plan.files, PENDLAB_ROOT + "/pendlab", RUNTIME}
    stubs = sorted(
        (d for d in stub_entries(plan) if d != "/" and d not in mounts and d not in _SPECIAL),
        key=lambda d: d.count("/"),
    )
    # /tmp first, so that an environment or a package under /tmp is bound over it, not hidden.
    command += ["--perms", "1777", "--size", str(tmpfs_bytes), "--tmpfs", "/tmp"]
    command += ["--perms", "0777", "--dir", WORKDIR]
    for directory in stubs:
        command += ["--perms", "0755", "--dir", directory]
    for path in plan.binds:
        command += ["--ro-bind", path, path]
    for path, target in plan.links.items():
        command += ["--symlink", target, path]
    for path in plan.files:
        command += ["--ro-bind", path, path]
    for path in plan.hidden:
        command += ["--perms", "0555", "--size", "4096", "--tmpfs", path, "--remount-ro", path]
    command += ["--ro-bind", plan.package, PENDLAB_ROOT + "/pendlab"]
    command += ["--ro-bind", plan.runtime, RUNTIME]
    command += ["--proc", "/proc", "--dev", "/dev"]
    command += ["--size", str(16 * 1024**2), "--tmpfs", "/dev/shm", "--remount-ro", "/dev"]
    command += ["--remount-ro", "/", "--chdir", WORKDIR, "--"]
    if as_root:
        command += [setpriv, f"--reuid={uid}", f"--regid={uid}", "--clear-groups"]
        command += ["--no-new-privs", "--bounding-set=-all", "--inh-caps=-all"]
    return command + child


_SPECIAL = {"/proc", "/dev", "/tmp", WORKDIR}


def find_setpriv() -> str | None:
    """util-linux's setpriv, which a grader running as root needs."""
    return shutil.which("setpriv", path="/usr/bin:/bin:/usr/sbin:/sbin")


def find_bwrap() -> str | None:
    """The bwrap executable, or None."""
    return shutil.which("bwrap") or shutil.which("bwrap", path="/usr/bin:/bin:/usr/local/bin")


def _read(path: str) -> str:
    try:
        with open(path) as file:
            return file.read().strip()
    except OSError:
        return ""


#: Where :func:`diagnose` reads the kernel's settings (tests point it elsewhere).
PROC_SYS = "/proc/sys"


def diagnose(stderr: str) -> str:
    """One sentence naming why bwrap could not start the child, and the fix."""
    text = stderr.strip().splitlines()[-1] if stderr.strip() else ""
    said = f" (bwrap: {text})" if text else ""
    if _read(os.path.join(PROC_SYS, "kernel/apparmor_restrict_unprivileged_userns")) == "1":
        return (
            "the sandbox cannot start because AppArmor forbids unprivileged user namespaces "
            "(kernel.apparmor_restrict_unprivileged_userns = 1, Ubuntu's default); allow them "
            "for bwrap with an AppArmor profile, or run "
            "`sysctl kernel.apparmor_restrict_unprivileged_userns=0`" + said
        )
    if _read(os.path.join(PROC_SYS, "kernel/unprivileged_userns_clone")) == "0":
        return (
            "the sandbox cannot start because the kernel forbids unprivileged user namespaces "
            "(kernel.unprivileged_userns_clone = 0); run "
            "`sysctl kernel.unprivileged_userns_clone=1`" + said
        )
    if _read(os.path.join(PROC_SYS, "user/max_user_namespaces")) == "0":
        return (
            "the sandbox cannot start because user namespaces are disabled "
            "(user.max_user_namespaces = 0); run `sysctl user.max_user_namespaces=15000`" + said
        )
    lowered = text.lower()
    if "operation not permitted" in lowered or "permission denied" in lowered:
        return (
            "the sandbox cannot start because creating namespaces is not permitted here — "
            "typically a container's seccomp profile or missing privileges; run the grader on "
            "the host, or start the container with `--security-opt seccomp=unconfined` "
            "(Docker/Podman) so bwrap can create its namespaces" + said
        )
    return (
        "the sandbox cannot start: bwrap failed to set up the confinement"
        + said
        + f"; fix the cause, or set {_FIX_UNCONFINED}"
    )


def missing_bwrap() -> str:
    """The sentence for a machine without bubblewrap."""
    return (
        "confining student code needs bubblewrap, which is not installed: install the package "
        "`bubblewrap` (apt-get install bubblewrap, dnf install bubblewrap), or set "
        + _FIX_UNCONFINED
    )


def missing_setpriv() -> str:
    """The sentence for a root grader without util-linux's setpriv."""
    return (
        "grading as root needs `setpriv` (package util-linux) to start the child as an ordinary "
        "user: install util-linux, or grade as an ordinary user"
    )
