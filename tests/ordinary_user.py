"""Run a command as an ordinary user, for the tests of a grader that is not root.

As root, the tests create (or reuse) the account ``pendlab-grader`` and run the command as it,
in a private mount namespace (bubblewrap) whose only change is that this Python installation
is reachable: an interpreter under a home directory of mode 700 (``/root/.pyenv``) is not
readable by other users otherwise. As an ordinary user, the command simply runs.

When neither works, :func:`ordinary_user` skips with the reason — except under ``CI=true``,
where a test that cannot run is a failure.

Run as a script (``make test-ordinary-user``, a step of CI after ``make test``), it runs the
sandbox's own tests again with the grader the ordinary user: :data:`AS_ORDINARY_USER`.

:func:`run_as` is the general form, for tests with several accounts (an instructor and students
sharing nbgrader's exchange): it runs a command as a named account, with directories of the
test's own (root's private temporary directories) made reachable read-write the same way.
"""

from __future__ import annotations

import os
import pwd
import shutil
import subprocess
import sys

import pytest

USER = "pendlab-grader"


def _unavailable(reason: str, what: str = "test the grader as an ordinary user"):
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"cannot {what}: {reason}")
    pytest.skip(f"cannot {what}: {reason}")


def account(name: str, what: str = "test the grader as an ordinary user") -> tuple[int, int]:
    """(uid, gid) of the account `name`, a system account made with ``useradd`` if missing.

    Only root can make accounts and become them; otherwise the test cannot `what` (see
    :func:`_unavailable`).
    """
    if os.geteuid() != 0:
        _unavailable(f"only root can create and become the account {name}", what)
    try:
        entry = pwd.getpwnam(name)
    except KeyError:
        useradd = shutil.which("useradd", path="/usr/sbin:/sbin:/usr/bin:/bin")
        if useradd is None:
            _unavailable("running as root, and there is no `useradd` to create one", what)
        done = subprocess.run(
            [useradd, "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", name],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            _unavailable(f"`useradd {name}` failed: {done.stderr.strip()}", what)
        entry = pwd.getpwnam(name)
    if not shutil.which("bwrap") or not shutil.which("setpriv"):
        _unavailable("running as root needs bwrap and setpriv to become that user", what)
    return entry.pw_uid, entry.pw_gid


def ordinary_user() -> tuple[int, int] | None:
    """(uid, gid) of the ordinary user to run as, or None if this process is one already."""
    if os.geteuid() != 0:
        return None
    return account(USER)


def _hidden_ancestor(path: str) -> str | None:
    """The topmost directory on the way to `path` that other users cannot enter."""
    parts = os.path.realpath(path).strip("/").split("/")
    for depth in range(1, len(parts)):
        directory = "/" + "/".join(parts[:depth])
        if not os.stat(directory).st_mode & 0o001:
            return directory
    return None


def _view(shared: tuple[str, ...] = ()) -> list[str]:
    """The bwrap command line of a mount namespace like this one, in which this Python
    installation (read-only) and the `shared` directories (read-write) are reachable."""
    view = ["bwrap", "--dev-bind", "/", "/"]
    covered: set[str] = set()
    wanted = [(sys.base_prefix, False), *((path, True) for path in shared)]
    for path, writable in wanted:
        path = os.path.realpath(path)
        hidden = _hidden_ancestor(path)
        if hidden is None:
            continue
        # Only these paths become reachable, nothing else of `hidden`.
        if hidden not in covered:
            view += ["--perms", "0755", "--tmpfs", hidden]
            covered.add(hidden)
        parts = path[len(hidden) :].strip("/").split("/")
        for depth in range(1, len(parts)):
            view += ["--perms", "0755", "--dir", hidden + "/" + "/".join(parts[:depth])]
        view += ["--bind" if writable else "--ro-bind", path, path]
    return view


def _become(uid: int, gid: int) -> list[str]:
    return [
        "setpriv",
        f"--reuid={uid}",
        f"--regid={gid}",
        "--clear-groups",
        "--inh-caps=-all",
        "--bounding-set=-all",
        "--no-new-privs",
    ]


def run_as(
    name: str,
    argv: list[str],
    *,
    cwd: str,
    env: dict[str, str],
    home: str,
    shared: tuple[str, ...] = (),
    timeout: float = 1800,
) -> subprocess.CompletedProcess:
    """Run `argv` as the account `name` (see :func:`account`) with HOME `home`; return the result.

    `shared` are directories of the test (e.g. under root's private ``tmp_path``) that the
    account must reach: bound read-write into its mount namespace, their own modes unchanged.
    """
    uid, gid = account(name)
    env = {**env, "HOME": home, "USER": name, "LOGNAME": name}
    return subprocess.run(
        [*_view(shared), "--chdir", cwd, "--", *_become(uid, gid), *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def run_as_ordinary_user(
    argv: list[str],
    *,
    cwd: str,
    env: dict[str, str],
    timeout: float = 1800,
    capture: bool = True,
) -> subprocess.CompletedProcess:
    """Run `argv` as the ordinary user (see the module's docstring); return the result, its
    output captured unless `capture` is False."""
    ids = ordinary_user()
    if ids is None:
        return subprocess.run(
            argv, cwd=cwd, env=env, capture_output=capture, text=True, timeout=timeout
        )
    env = {**env, "HOME": cwd, "USER": USER}
    return subprocess.run(
        [*_view(), "--chdir", cwd, "--", *_become(*ids), *argv],
        cwd=cwd,
        env=env,
        capture_output=capture,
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


#: The tests of the sandbox that hold again with the grader an ordinary user (bwrap's user
#: namespace instead of setpriv, ``/dev/shm`` the child's to write, its working directory its
#: own): the child's confinement and limits, the forked children, what one child leaves the next.
AS_ORDINARY_USER = ("test_sandbox.py", "test_forkserver.py", "test_sandbox_isolation.py")


def main() -> int:
    """Run :data:`AS_ORDINARY_USER` as the ordinary user, on every core; pytest's exit code."""
    if os.geteuid() != 0:
        print("already an ordinary user: `make test` ran the sandbox's tests as one")
        return 0
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    work = user_directory()
    try:
        done = run_as_ordinary_user(
            [
                sys.executable,
                "-m",
                "pytest",
                "-n",
                "auto",
                "--dist",
                "loadfile",
                "-p",
                "no:cacheprovider",
                f"--basetemp={os.path.join(work, 'tmp')}",
                "--rootdir",
                root,
                "-c",
                os.path.join(root, "pyproject.toml"),
                *(os.path.join(here, name) for name in AS_ORDINARY_USER),
            ],
            cwd=work,
            env={
                "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
                "PYTHONDONTWRITEBYTECODE": "1",
                "LANG": "C.UTF-8",
                **({"CI": os.environ["CI"]} if "CI" in os.environ else {}),
            },
            timeout=3600,
            capture=False,
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
