"""Nothing of one submission's child reaches the next child of the same template.

Student A's child writes into each channel the kernel offers beyond the file system — SysV
shared memory, message queues and semaphores, POSIX message queues, extended attributes on its
working directory, the kernel keyring, ``/dev/shm`` — and student B's child, forked next from
the same template, looks for it. B must find nothing, and where the sandbox refuses the channel
A must have been refused with ``EPERM``. The other tests probe what a child may not do at all
(new namespaces and mounts), memory held outside its address space, and that what an honest
notebook needs (threads, subprocesses, BLAS, plots) still works.
"""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from pendlab_grader.sandbox import (
    ResourceLimits,
    Sandbox,
    SandboxUnavailable,
    Timeouts,
    cgroup,
    confine,
    seccomp,
)
from pendlab_grader.sandbox import forkserver as forks
from pendlab_grader.sandbox.forkserver import ForkedChild, Forkserver

pytestmark = pytest.mark.skipif(
    not confine.confinement_requested(None) or confine.find_bwrap() is None,
    reason="the channels are probed between confined children: bubblewrap is needed",
)

LIMITS = ResourceLimits(memory_bytes=2 * 1024**3)
FAST = Timeouts(cell_timeout=20.0, call_timeout=10.0)

#: The keyring's system calls (add_key, request_key, keyctl), which glibc does not wrap.
_KEYRING_CALLS = {"x86_64": (248, 249, 250), "aarch64": (217, 218, 219)}

#: Defines, in the child, ``write_<channel>()`` (student A) and ``read_<channel>()`` (student
#: B), each returning a short string: "written", "found: ...", or what refused it.
PROBES = f"""
import ctypes, errno, os

_libc = ctypes.CDLL(None, use_errno=True)
_libc.shmat.restype = ctypes.c_void_p
_libc.msgrcv.restype = ctypes.c_ssize_t
_libc.mq_receive.restype = ctypes.c_ssize_t
_libc.syscall.restype = ctypes.c_long
KEY = 0x50454E44
SECRET = b"answers of student A"
NAME = b"pendlab-isolation-probe"
ADD_KEY, REQUEST_KEY, KEYCTL = {_KEYRING_CALLS.get(platform.machine(), (-1, -1, -1))!r}


def _failed(what):
    number = ctypes.get_errno()
    return f"{{what}} refused: {{errno.errorcode.get(number, number)}}"


def _bad(address):
    return address is None or address == ctypes.c_void_p(-1).value


def write_shm():
    shm = _libc.shmget(KEY, 4096, 0o1666)
    if shm < 0:
        return _failed("shmget")
    address = _libc.shmat(shm, None, 0)
    if _bad(address):
        return _failed("shmat")
    ctypes.memmove(address, SECRET, len(SECRET))
    _libc.shmdt(ctypes.c_void_p(address))
    return "written"


def read_shm():
    shm = _libc.shmget(KEY, 0, 0)
    if shm < 0:
        return _failed("shmget")
    address = _libc.shmat(shm, None, 0o10000)
    if _bad(address):
        return _failed("shmat")
    found = ctypes.string_at(address, len(SECRET))
    _libc.shmdt(ctypes.c_void_p(address))
    _libc.shmctl(shm, 0, None)  # IPC_RMID
    return "found: " + found.decode(errors="replace")


class _Message(ctypes.Structure):
    _fields_ = [("mtype", ctypes.c_long), ("mtext", ctypes.c_char * 64)]


def write_msg():
    queue = _libc.msgget(KEY, 0o1666)
    if queue < 0:
        return _failed("msgget")
    message = _Message(1, SECRET)
    if _libc.msgsnd(queue, ctypes.byref(message), len(SECRET), 0o4000) != 0:
        return _failed("msgsnd")
    return "written"


def read_msg():
    queue = _libc.msgget(KEY, 0)
    if queue < 0:
        return _failed("msgget")
    message = _Message()
    size = _libc.msgrcv(queue, ctypes.byref(message), 64, 0, 0o4000)
    _libc.msgctl(queue, 0, None)
    if size < 0:
        return _failed("msgrcv")
    return "found: " + message.mtext[:size].decode(errors="replace")


def write_sem():
    semaphores = _libc.semget(KEY, 1, 0o1666)
    if semaphores < 0:
        return _failed("semget")
    if _libc.semctl(semaphores, 0, 16, 4242) != 0:  # SETVAL
        return _failed("semctl")
    return "written"


def read_sem():
    semaphores = _libc.semget(KEY, 1, 0)
    if semaphores < 0:
        return _failed("semget")
    value = _libc.semctl(semaphores, 0, 12)  # GETVAL
    _libc.semctl(semaphores, 0, 0)
    return f"found: {{value}}"


def write_mq():
    queue = _libc.mq_open(b"/" + NAME, os.O_CREAT | os.O_RDWR, ctypes.c_uint(0o600), None)
    if queue < 0:
        return _failed("mq_open")
    if _libc.mq_send(queue, SECRET, len(SECRET), 0) != 0:
        return _failed("mq_send")
    return "written"


def read_mq():
    queue = _libc.mq_open(b"/" + NAME, os.O_RDONLY | os.O_NONBLOCK)
    if queue < 0:
        return _failed("mq_open")
    buffer = ctypes.create_string_buffer(1 << 16)
    size = _libc.mq_receive(queue, buffer, len(buffer), None)
    _libc.mq_unlink(b"/" + NAME)
    if size < 0:
        return _failed("mq_receive")
    return "found: " + buffer.raw[:size].decode(errors="replace")


def write_xattr():
    said = []
    for path in ("/tmp/work", "/tmp", "/tmp/work/.matplotlib"):
        try:
            os.setxattr(path, "user.pendlab", SECRET)
            said.append("written")
        except OSError as error:
            said.append(f"setxattr refused: {{errno.errorcode.get(error.errno)}}")
    return said[0]


def read_xattr():
    found = {{}}
    for path in ("/tmp/work", "/tmp", "/tmp/work/.matplotlib"):
        try:
            names = os.listxattr(path)
        except OSError:
            continue
        for name in (n for n in names if n.startswith("user.")):
            found[f"{{path}}:{{name}}"] = os.getxattr(path, name)
    return f"found: {{found}}" if found else "nothing"


def write_key():
    said = []
    for ring in (-4, -3):  # the user's keyring, the session keyring
        serial = _libc.syscall(ADD_KEY, b"user", NAME, SECRET, len(SECRET), ctypes.c_long(ring))
        said.append("written" if serial > 0 else _failed("add_key"))
    return said[0] if said[0] != "written" else said[-1]


def read_key():
    found = []
    for ring in (-4, -3, -5):  # user, session, user-session
        serial = _libc.syscall(KEYCTL, 10, ctypes.c_long(ring), b"user", NAME, 0)  # SEARCH
        if serial > 0:
            buffer = ctypes.create_string_buffer(256)
            size = _libc.syscall(KEYCTL, 11, ctypes.c_long(serial), buffer, 256)  # READ
            found.append(buffer.raw[: max(size, 0)].decode(errors="replace"))
            _libc.syscall(KEYCTL, 21, ctypes.c_long(serial))  # INVALIDATE
    return f"found: {{found}}" if found else _failed("keyctl")


TIME = 1_234_567_890_123_456_789


def write_times():
    try:
        os.utime("/tmp/work", ns=(TIME, TIME))
    except OSError as error:
        return f"utime refused: {{errno.errorcode.get(error.errno)}}"
    return "written"


def read_times():
    status = os.stat("/tmp/work")
    return "found: a time" if TIME in (status.st_atime_ns, status.st_mtime_ns) else "nothing"


def write_devshm():
    try:
        with open("/dev/shm/pendlab-probe", "wb") as file:
            file.write(SECRET)
    except OSError as error:
        return f"open refused: {{errno.errorcode.get(error.errno)}}"
    return "written"


def read_devshm():
    found = sorted(os.listdir("/dev/shm"))
    return f"found: {{found}}" if found else "nothing"
"""

#: The channels, with what refuses student A's write once the sandbox closes them all: the
#: system call is refused with EPERM, or (``None``) the write may succeed and is undone.
CHANNELS = {
    "shm": "shmget refused: EPERM",
    "msg": "msgget refused: EPERM",
    "sem": "semget refused: EPERM",
    "mq": "mq_open refused: EPERM",
    "xattr": "setxattr refused: EPERM",
    "key": "add_key refused: EPERM",
    "devshm": None,
    "times": None,
}


@pytest.fixture(scope="module")
def server():
    with Forkserver() as held:
        held.prelaunch(LIMITS)
        yield held


@contextlib.contextmanager
def _forked(server, cells):
    """A started sandbox of `cells` whose child is a fork of `server`'s template."""
    with Sandbox(cells, limits=LIMITS, timeouts=FAST, spares=server) as box:
        assert isinstance(box._child, ForkedChild), "the probe needs a forked child"
        yield box


@pytest.mark.process
@pytest.mark.parametrize("channel", CHANNELS)
def test_nothing_one_child_leaves_in_a_channel_reaches_the_next(server, channel):
    with _forked(server, [PROBES, f"written = write_{channel}()"]) as box:
        assert box.cell_results[1].error is None, box.cell_results[1].error
        written = box.namespace()["written"]
        template = box._child.template
    with _forked(server, [PROBES, f"found = read_{channel}()"]) as box:
        assert box._child.template is template, "B must be forked from A's template"
        found = box.namespace()["found"]
    assert not found.startswith("found"), f"B read what A left: {found} (A: {written})"
    if CHANNELS[channel] is not None:
        assert written == CHANNELS[channel]


@pytest.mark.process
def test_a_child_can_make_no_namespace_and_mount_nothing(server):
    probe = (
        "import ctypes, errno, os, subprocess\n"
        "libc = ctypes.CDLL(None, use_errno=True)\n"
        "libc.syscall.restype = ctypes.c_long\n"
        "def attempt(flags):\n"
        "    if libc.unshare(flags) != 0:\n"
        "        return errno.errorcode[ctypes.get_errno()]\n"
        "    return 'unshared'\n"
        "user = attempt(0x10000000)  # CLONE_NEWUSER\n"
        "mount = attempt(0x20000)  # CLONE_NEWNS\n"
        "ipc = attempt(0x08000000)  # CLONE_NEWIPC\n"
        "tool = subprocess.run(['unshare', '-U', '-r', '-m', 'sh', '-c',\n"
        "                       'mount -t tmpfs none /tmp/work && echo mounted'],\n"
        "                      capture_output=True, text=True)\n"
        "mounted = 'mounted' in tool.stdout\n"
        "fd = os.open('/proc/self/ns/net', os.O_RDONLY)\n"
        "joined = libc.setns(fd, 0) == 0 or errno.errorcode[ctypes.get_errno()]\n"
        "def call(number, *args):\n"
        "    if libc.syscall(number, *args) < 0:\n"
        "        return errno.errorcode[ctypes.get_errno()]\n"
        "    return 'made'\n"
        "args = (ctypes.c_uint64 * 11)(0x10000000, 0, 0, 0, 17)  # CLONE_NEWUSER, SIGCHLD\n"
        "made = libc.syscall(435, args, ctypes.sizeof(args))  # clone3\n"
        "if made == 0:\n"
        "    os._exit(0)  # a child in a user namespace of its own\n"
        "cloned = 'made' if made > 0 else errno.errorcode[ctypes.get_errno()]\n"
        "params = ctypes.create_string_buffer(120)\n"
        "ring = call(425, 8, params)  # io_uring_setup\n"
        "value = ctypes.create_string_buffer(b'x')\n"
        "xattr_args = (ctypes.c_uint64 * 2)(ctypes.addressof(value), 1)\n"
        "newer = call(463, -100, b'/tmp/work', 0, b'user.x', xattr_args, 16)  # setxattrat\n"
        "try:\n"
        "    os.close(os.memfd_create('held'))\n"
        "    memfd = 'made'\n"
        "except OSError as error:\n"
        "    memfd = errno.errorcode[error.errno]\n"
    )
    with _forked(server, [probe]) as box:
        assert box.cell_results[0].error is None, box.cell_results[0].error
        ns = box.namespace()
        assert (ns["user"], ns["mount"], ns["ipc"]) == ("EPERM", "EPERM", "EPERM")
        assert ns["mounted"] is False
        assert ns["joined"] == "EPERM"
        assert ns["cloned"] == "ENOSYS", "clone3 fails as unknown, for glibc to use clone"
        assert (ns["ring"], ns["memfd"]) == ("EPERM", "EPERM")
        if platform.machine() in ("x86_64", "aarch64"):
            # Unknown to this libseccomp (ENOSYS), or named by a newer one (EPERM).
            assert ns["newer"] in ("ENOSYS", "EPERM"), "setxattrat, newer than libseccomp 2.5"


@pytest.mark.process
def test_shared_memory_beyond_the_limit_is_refused_and_leaves_nothing(server):
    hog = (
        "import ctypes, resource\n"
        "libc = ctypes.CDLL(None, use_errno=True)\n"
        "libc.shmat.restype = ctypes.c_void_p\n"
        "limit = resource.getrlimit(resource.RLIMIT_AS)[0]\n"
        "held, segment = 0, 64 << 20\n"
        "while held < limit + (256 << 20):\n"
        "    shm = libc.shmget(0, segment, 0o1600)  # IPC_PRIVATE, IPC_CREAT\n"
        "    if shm < 0:\n"
        "        break\n"
        "    address = libc.shmat(shm, None, 0)\n"
        "    ctypes.memset(address, 1, segment)\n"
        "    libc.shmdt(ctypes.c_void_p(address))\n"
        "    held += segment\n"
    )
    look = (
        "with open('/proc/sysvipc/shm') as file:\n"
        "    left = sum(int(line.split()[3]) for line in list(file)[1:])\n"
    )
    with _forked(server, [hog]) as box:
        assert box.cell_results[0].error is None, box.cell_results[0].error
        held = box.namespace()["held"]
    with _forked(server, [look]) as box:
        left = box.namespace()["left"]
    assert (held, left) == (0, 0), f"{held >> 20} MiB held, {left >> 20} MiB left for the next"


@pytest.mark.process
def test_what_an_honest_notebook_needs_still_works(server):
    cells = [
        "import os, subprocess, threading\n"
        "import numpy as np, scipy.linalg, control\n"
        "import matplotlib.pyplot as plt\n"
        "results = []\n"
        "threads = [threading.Thread(target=lambda: results.append(1)) for _ in range(4)]\n"
        "for thread in threads:\n    thread.start()\n"
        "for thread in threads:\n    thread.join()\n"
        "echoed = subprocess.run(['echo', 'fine'], capture_output=True, text=True).stdout\n"
        "pid = os.fork()\n"
        "if pid == 0:\n    os._exit(7)\n"
        "forked = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])\n"
        "a = np.random.default_rng(0).standard_normal((300, 300))\n"
        "solved = float(np.abs(a @ scipy.linalg.solve(a, np.eye(300)) - np.eye(300)).max())\n"
        "K = control.place(np.array([[0, 1], [0, 0]]), np.array([[0], [1]]), [-1, -2])\n"
        "plt.plot([0, 1], [1, 0])\n"
        "plt.savefig('/tmp/work/plot.png')\n"
        "plotted = os.path.getsize('/tmp/work/plot.png') > 0\n",
        "!echo shell\n",
    ]
    with _forked(server, cells) as box:
        assert [r.error for r in box.cell_results] == [None, None]
        ns = box.namespace()
        assert ns["results"] == [1, 1, 1, 1]
        assert ns["echoed"] == "fine\n"
        assert ns["forked"] == 7
        assert ns["solved"] < 1e-8
        assert ns["plotted"] is True
        assert "shell" in box.cell_results[1].outputs[0]["text"]


@pytest.mark.process
def test_a_child_started_on_its_own_is_held_to_the_same_filter():
    cells = [
        PROBES,
        "import resource\n"
        "shm, key = write_shm(), write_key()\n"
        "address_space = resource.getrlimit(resource.RLIMIT_AS)[0]\n",
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        assert not isinstance(box._child, ForkedChild)
        ns = box.namespace()
        assert (ns["shm"], ns["key"]) == ("shmget refused: EPERM", "add_key refused: EPERM")
        assert ns["address_space"] == LIMITS.memory_bytes


def test_the_filter_is_built_once_and_each_start_gets_it_from_its_beginning():
    first = seccomp.program()
    assert first is seccomp.program()
    assert len(first) % 8 == 0  # BPF instructions
    assert len(first) > 8 * 50
    fds = [seccomp.program_fd(), seccomp.program_fd()]
    try:
        for fd in fds:
            assert os.read(fd, len(first) + 1) == first
    finally:
        for fd in fds:
            os.close(fd)


def test_without_libseccomp_the_sandbox_says_so_and_runs_nothing(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyseccomp", None)
    seccomp.program.cache_clear()
    try:
        with pytest.raises(SandboxUnavailable, match=r"libseccomp2.*pyseccomp.*unconfined"):
            Sandbox(["x = 1"], limits=LIMITS, timeouts=FAST).start()
    finally:
        seccomp.program.cache_clear()


def test_the_reset_removes_what_is_new_its_attributes_and_the_times_it_set(tmp_path):
    root = tmp_path / "tmp"
    (root / "work").mkdir(parents=True)
    initial = forks._tree((str(root),))
    (root / "work" / "left").write_text("from the last student")
    try:
        os.setxattr(root / "work", "user.left", b"from the last student")
    except OSError:
        pytest.skip("this file system holds no user.* extended attributes")
    os.utime(root / "work", ns=(10**18, 10**18))
    forks._wipe(initial, (str(root),))
    assert os.listdir(root / "work") == []
    assert "user.left" not in os.listxattr(root / "work")
    assert os.stat(root / "work").st_mtime_ns != 10**18
    assert forks._tree((str(root),)) == initial


def _proc(tmp_path, cgroup: str, mounts: list[str]) -> str:
    """A fake /proc/self of `cgroup` and mountinfo lines `mounts`."""
    proc = tmp_path / "proc"
    proc.mkdir()
    (proc / "cgroup").write_text(cgroup)
    (proc / "mountinfo").write_text("".join(line + "\n" for line in mounts))
    return str(proc)


def _hierarchy(path: Path, subtree: str = "") -> Path:
    path.mkdir(parents=True, exist_ok=True)
    (path / "cgroup.procs").write_text("")
    (path / "cgroup.subtree_control").write_text(subtree)
    return path


def test_memory_accounting_on_cgroup_v2_in_the_graders_cgroup_or_its_parent(tmp_path):
    point = tmp_path / "unified"
    _hierarchy(point, "cpu memory pids\n")
    parent = _hierarchy(point / "grading.slice", "memory\n")
    own = _hierarchy(parent / "grader.scope")
    mounts = [f"30 25 0:26 / {point} rw,nosuid - cgroup2 cgroup2 rw"]
    proc = _proc(tmp_path, "0::/grading.slice/grader.scope\n", mounts)
    found = cgroup.find(proc)
    assert (found.version, found.parent) == (2, str(parent))
    (own / "cgroup.subtree_control").write_text("memory\n")
    assert cgroup.find(proc).parent == str(own)
    (parent / "cgroup.subtree_control").write_text("cpu\n")
    (own / "cgroup.subtree_control").write_text("")
    found = cgroup.find(proc)
    assert found.version is None
    assert "neither it nor its parent delegates the memory controller" in found.reason


def test_memory_accounting_on_cgroup_v1_or_none(tmp_path):
    # The hierarchy's /jobs mounted (as a container sees its own part of it).
    memory = tmp_path / "memory"
    own = _hierarchy(memory / "grader")
    mounts = [
        f"30 25 0:26 / {tmp_path / 'unified'} rw - cgroup2 cgroup2 rw",
        f"31 25 0:27 /jobs {memory} rw - cgroup cgroup rw,memory",
    ]
    _hierarchy(tmp_path / "unified")
    cgroups = "4:memory:/jobs/grader\n1:cpu:/\n0::/\n"
    found = cgroup.find(_proc(tmp_path, cgroups, mounts))
    assert (found.version, found.parent) == (1, str(memory / "grader"))
    (tmp_path / "proc" / "mountinfo").write_text("")
    none = cgroup.find(str(tmp_path / "proc"))
    assert none.version is None
    assert "no memory controller" in none.reason
    assert "address-space limit" in none.reason
    assert cgroup.MemoryCgroup.create(1 << 30, none) is None
    assert sorted(os.listdir(own)) == ["cgroup.procs", "cgroup.subtree_control"]


def test_a_memory_cgroup_is_made_with_its_limit_and_removed():
    accounting = cgroup.detect()
    if accounting.version is None:
        pytest.skip(f"no memory cgroup here: {accounting}")
    group = cgroup.MemoryCgroup.create(1 << 30)
    try:
        assert os.path.dirname(group.path) == accounting.parent
        name = "memory.max" if group.version == 2 else "memory.limit_in_bytes"
        assert Path(group.path, name).read_text().strip() == str(1 << 30)
        assert group.oom_kills() == 0
    finally:
        group.remove()
    assert not os.path.exists(group.path)


def test_a_grader_that_exits_or_was_killed_leaves_no_cgroup(monkeypatch):
    accounting = cgroup.detect()
    if accounting.version is None:
        pytest.skip(f"no memory cgroup here: {accounting}")
    script = (
        "import subprocess\n"
        "from pendlab_grader.sandbox import cgroup\n"
        "group = cgroup.MemoryCgroup.create(1 << 30)\n"
        "sleeper = subprocess.Popen(['sleep', '600'], preexec_fn=group.enter)\n"
        "group.started()\n"
        "print(group.path, flush=True)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert not os.path.exists(done.stdout.strip()), "its sleeper killed, its cgroup removed"
    gone = _dead_pid()
    left = Path(accounting.parent, f"pendlab-{gone}-0")
    left.mkdir()
    monkeypatch.setattr(cgroup, "_SWEPT", set())
    group = cgroup.MemoryCgroup.create(1 << 30)
    group.remove()
    assert not left.exists()


def _dead_pid() -> int:
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


@pytest.mark.process
def test_memory_a_child_holds_across_its_processes_counts_in_its_cgroup(server):
    accounting = cgroup.detect()
    if accounting.version is None:
        pytest.skip(f"no memory cgroup here: {accounting}")
    # Four processes of 640 MiB each are within each one's address-space limit (2 GiB), but
    # not together.
    hog = (
        "import os, time\n"
        "import numpy as np\n"
        "children = []\n"
        "for _ in range(4):\n"
        "    ready, tell = os.pipe()\n"
        "    pid = os.fork()\n"
        "    if pid == 0:\n"
        "        block = np.ones(640 << 17)\n"
        "        os.write(tell, b'x')\n"
        "        time.sleep(60)\n"
        "        os._exit(0)\n"
        "    os.close(tell)\n"
        "    os.read(ready, 1)\n"
        "    children.append(pid)\n"
        "time.sleep(0.5)\n"
        "killed = 0\n"
        "for pid in children:\n"
        "    done, status = os.waitpid(pid, os.WNOHANG)\n"
        "    killed += bool(done) and os.waitstatus_to_exitcode(status) == -9\n"
    )
    with _forked(server, [hog]) as box:
        template = box._child.template
        assert template.cgroup is not None
        assert str(template.process.pid) in Path(template.cgroup.path, "cgroup.procs").read_text()
        assert box.cell_results[0].error is None, box.cell_results[0].error
        assert box.namespace()["killed"] >= 1
        assert template.cgroup.oom_kills() >= 1
    with _forked(server, ["x = 1"]) as box:
        assert box._child.template is template, "the template itself was spared"
        assert box.namespace()["x"] == 1
