"""Run a command as an ordinary user, for the tests of a grader that is not root.

As root, the tests create (or reuse) the account ``pendlab-grader`` and run the command as it,
in a private mount namespace (bubblewrap) whose only change is that this Python installation
is reachable: an interpreter under a home directory of mode 700 (``/root/.pyenv``) is not
readable by other users otherwise. As an ordinary user, the command simply runs.

When neither works, :func:`ordinary_user` skips with the reason — except under ``CI=true``,
where a test that cannot run is a failure.
"""

from __future__ import annotations

import os
import pwd
import shutil
import subprocess
import sys

import pytest

USER = "pendlab-grader"


def _unavailable(reason: str):
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"cannot test the grader as an ordinary user: {reason}")
    pytest.skip(f"cannot test the grader as an ordinary user: {reason}")


def ordinary_user() -> tuple[int, int] | None:
    """(uid, gid) of the ordinary user to run as, or None if this process is one already."""
    if os.geteuid() != 0:
        return None
    try:
        entry = pwd.getpwnam(USER)
    except KeyError:
        useradd = shutil.which("useradd", path="/usr/sbin:/sbin:/usr/bin:/bin")
        if useradd is None:
            _unavailable("running as root, and there is no `useradd` to create one")
        done = subprocess.run(
            [useradd, "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", USER],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            _unavailable(f"`useradd {USER}` failed: {done.stderr.strip()}")
        entry = pwd.getpwnam(USER)
    if not shutil.which("bwrap") or not shutil.which("setpriv"):
        _unavailable("running as root needs bwrap and setpriv to become that user")
    return entry.pw_uid, entry.pw_gid


def _hidden_ancestor(path: str) -> str | None:
    """The topmost directory on the way to `path` that other users cannot enter."""
    parts = os.path.realpath(path).strip("/").split("/")
    for depth in range(1, len(parts)):
        directory = "/" + "/".join(parts[:depth])
        if not os.stat(directory).st_mode & 0o001:
            return directory
    return None


def run_as_ordinary_user(
    argv: list[str], *, cwd: str, env: dict[str, str], timeout: float = 1800
) -> subprocess.CompletedProcess:
    """Run `argv` as the ordinary user (see the module's docstring); return the result."""
    ids = ordinary_user()
    if ids is None:
        return subprocess.run(
            argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
        )
    uid, gid = ids
    view = ["bwrap", "--dev-bind", "/", "/"]
    hidden = _hidden_ancestor(sys.base_prefix)
    if hidden is not None:
        # Only the interpreter's installation becomes reachable, nothing else of `hidden`.
        view += ["--perms", "0755", "--tmpfs", hidden]
        prefix = os.path.realpath(sys.base_prefix)
        parts = prefix[len(hidden) :].strip("/").split("/")
        for depth in range(1, len(parts)):
            view += ["--perms", "0755", "--dir", hidden + "/" + "/".join(parts[:depth])]
        view += ["--ro-bind", prefix, prefix]
    setpriv = [
        "setpriv",
        f"--reuid={uid}",
        f"--regid={gid}",
        "--clear-groups",
        "--inh-caps=-all",
        "--bounding-set=-all",
        "--no-new-privs",
    ]
    env = {**env, "HOME": cwd, "USER": USER}
    return subprocess.run(
        [*view, "--chdir", cwd, "--", *setpriv, *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def give_to_ordinary_user(path: str) -> None:
    """Make `path` (a directory tree) the ordinary user's, so a grader running as it can write."""
    ids = ordinary_user()
    if ids is None:
        return
    for root, _dirs, files in os.walk(path):
        os.chown(root, *ids)
        for name in files:
            os.chown(os.path.join(root, name), *ids)


def user_directory() -> str:
    """A new directory in /tmp the ordinary user owns (root's pytest directories are private)."""
    import tempfile

    path = tempfile.mkdtemp(prefix="pendlab-as-user-")
    os.chmod(path, 0o755)
    give_to_ordinary_user(path)
    return path
