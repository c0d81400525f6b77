"""Children forked from a confined template: as fresh as a launched child, and as confined.

One template serves the module's sandboxes one after the other, as it serves a batch worker's
notebooks: each test checks that what a submission did is gone for the next one, that a child
cannot reach its template, and that the faults of ``test_sandbox.py`` cost a forked child only.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from pendlab_grader.sandbox import ResourceLimits, Sandbox, StudentError, Timeouts, confine
from pendlab_grader.sandbox import forkserver as forks
from pendlab_grader.sandbox.forkserver import ForkedChild, Forkserver

pytestmark = pytest.mark.skipif(
    not confine.confinement_requested(None) or confine.find_bwrap() is None,
    reason="forked children are confined ones: bubblewrap is needed",
)

LIMITS = ResourceLimits(memory_bytes=2 * 1024**3)
FAST = Timeouts(cell_timeout=4.0, call_timeout=3.0)


@pytest.fixture(scope="module")
def server():
    with Forkserver() as held:
        held.prelaunch(LIMITS)
        yield held


def _run(server, cells, timeouts=FAST):
    """A sandbox of `cells` whose children come from `server` (started by ``with``)."""
    return Sandbox(cells, limits=LIMITS, timeouts=timeouts, spares=server)


@pytest.mark.process
def test_a_forked_child_has_the_course_imported_and_is_handed_out_by_the_sandbox(server):
    with _run(
        server, ["import sys\nloaded = sorted(set(sys.modules) & {'control', 'scipy'})"]
    ) as box:
        assert isinstance(box._child, ForkedChild)
        assert box.namespace()["loaded"] == ["control", "scipy"]


@pytest.mark.process
def test_nothing_a_submission_left_is_there_for_the_next(server):
    leave = (
        "import os, subprocess, time\n"
        "for path in ('/tmp/left.txt', '/tmp/work/left.txt', '/tmp/work/.ipython/left'):\n"
        "    open(path, 'w').write('from the last student')\n"
        "os.makedirs('/tmp/locked/inner')\n"
        "open('/tmp/locked/inner/f', 'w').write('x')\n"
        "os.chmod('/tmp/locked/inner', 0)\n"
        "os.chmod('/tmp/locked', 0)\n"
        "daemon = subprocess.Popen(['sleep', '600'], start_new_session=True).pid\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    os.setsid()\n"
        "    time.sleep(600)\n"
        "    os._exit(0)\n"
        "mine = 'answers of the last student'\n"
    )
    with _run(server, [leave]) as box:
        ns = box.namespace()
        assert box.cell_results[0].error is None, box.cell_results[0].error
        daemons = [ns["daemon"], ns["pid"]]
    look = (
        "import os\n"
        "left = sorted(os.listdir('/tmp')) + sorted(os.listdir('/tmp/work'))\n"
        "ipython = os.listdir('/tmp/work/.ipython')\n"
        f"alive = [pid for pid in {daemons!r} if os.path.exists(f'/proc/{{pid}}')]\n"
        "processes = sorted(int(p) for p in os.listdir('/proc') if p.isdigit())\n"
        "inherited = 'mine' in globals()\n"
    )
    with _run(server, [look]) as box:
        assert box.cell_results[0].error is None, box.cell_results[0].error
        ns = box.namespace()
        assert not {"left.txt", "locked"} & set(ns["left"]), ns["left"]
        assert "left" not in ns["ipython"]
        assert ns["alive"] == [], "a process the last submission started outlived it"
        assert len(ns["processes"]) == 3  # bwrap's init, the template and this child
        assert ns["inherited"] is False


@pytest.mark.slow
def test_a_child_that_moves_what_bubblewrap_made_does_not_break_the_next(server):
    # As an ordinary user the child owns its working directory and may move it; the template
    # then refuses to fork over a /tmp that is not as it was made, and a new one is started.
    move = "import os\ntry:\n    os.rename('/tmp/work', '/tmp/moved')\nexcept OSError:\n    pass\n"
    with _run(server, [move]) as box:
        assert box.cell_results[0].error is None
    with _run(
        server, ["import os\nhere = os.getcwd()\nlisted = sorted(os.listdir('/tmp'))"]
    ) as box:
        ns = box.namespace()
        assert ns["here"] == "/tmp/work"
        assert "moved" not in ns["listed"]


@pytest.mark.process
def test_a_child_can_neither_read_nor_trace_its_template(server):
    probe = (
        "import ctypes, os\n"
        "template = os.getppid()\n"
        "refused = []\n"
        "for name in ('mem', 'environ', 'maps'):\n"
        "    try:\n"
        "        open(f'/proc/{template}/{name}', 'rb').read(1)\n"
        "    except OSError:\n"
        "        refused.append(name)\n"
        "libc = ctypes.CDLL(None, use_errno=True)\n"
        "attached = libc.ptrace(16, template, 0, 0)  # PTRACE_ATTACH\n"
    )
    with _run(server, [probe]) as box:
        ns = box.namespace()
        assert ns["refused"] == ["mem", "environ", "maps"]
        assert ns["attached"] == -1


@pytest.mark.slow
def test_faults_cost_a_forked_child_only(server):
    cells = [
        "import os, numpy as np\n"
        "def fine(x):\n    return x + 1\n"
        "def spin(x):\n    while True:\n        pass\n"
        "def leave(x):\n    os._exit(0)\n"
        "def grow(x):\n    blocks = []\n    while True:\n        blocks.append(np.empty(1 << 26))\n"
        "def garble(x):\n"
        "    for fd in range(3, 12):\n"
        '        try:\n            os.write(fd, b\'{"$m": {"value": {"$q": 1}}}\\nrubbish\\n\')\n'
        "        except OSError:\n            pass\n"
        "    return 0\n",
        "while True:\n    pass\n",
        "def later():\n    return 3\n",
    ]
    with _run(server, cells) as box:
        assert box.cell_results[1].error["ename"] == "CellError"
        for name, ename in [
            ("spin", "TimeoutError"),
            ("leave", "CrashError"),
            ("grow", "MemoryError"),
            ("garble", "ProtocolError"),
        ]:
            box.ensure_alive()
            assert box.namespace()["fine"](1) == 2
            with pytest.raises(StudentError) as raised:
                box.namespace()[name](0)
            assert type(raised.value).__name__ == ename, (name, raised.value)
        box.ensure_alive()
        assert box.namespace()["later"]() == 3
        assert box.restarts == 4  # the calls' faults (the cell's was met while starting)
        assert isinstance(box._child, ForkedChild), "the restarts are forks too"


@pytest.mark.slow
def test_a_fork_bomb_is_stopped_and_the_next_submission_is_graded(server):
    bomb = (
        "import os, time\nforked = 0\n"
        "for _ in range(3000):\n"
        "    try:\n        pid = os.fork()\n    except OSError:\n        break\n"
        "    if pid == 0:\n        time.sleep(60)\n        os._exit(0)\n"
        "    forked += 1\n"
    )
    with _run(server, [bomb]) as box:
        assert 0 < box.namespace()["forked"] < LIMITS.processes
    with _run(
        server, ["import os\nprocesses = len([p for p in os.listdir('/proc') if p.isdigit()])"]
    ) as box:
        assert box.namespace()["processes"] == 3


@pytest.mark.slow
def test_a_child_that_kills_its_template_costs_itself_and_the_next_gets_a_new_one(server):
    killer = "import os, signal, time\nos.kill(os.getppid(), signal.SIGKILL)\ntime.sleep(3)\n"
    with _run(server, [killer, "x = 1"]) as box:
        # Its namespace dies with the template; replayed in a child of its own, the cell fails
        # (that child's parent is bwrap's init, which it may not signal), and the next runs.
        assert box.cell_results[0].error is not None
        assert box.namespace()["x"] == 1
    with _run(server, ["y = 2"]) as box:
        assert isinstance(box._child, ForkedChild)
        assert box.namespace()["y"] == 2


@pytest.mark.slow
def test_a_template_retires_after_its_forks(monkeypatch):
    monkeypatch.setattr(forks, "FORKS_PER_TEMPLATE", 2)
    with Forkserver() as held:
        templates = []
        for n in range(3):
            with Sandbox([f"n = {n}"], limits=LIMITS, timeouts=FAST, spares=held) as box:
                assert box.namespace()["n"] == n
                templates.append(box._child.template)
                held.done()
        assert templates[0] is templates[1]
        assert templates[2] is not templates[0]
        assert not templates[0].alive()


@pytest.mark.slow
def test_unconfined_the_forkserver_starts_each_child(monkeypatch):
    monkeypatch.setenv(confine.OPT_OUT_VARIABLE, "unconfined")
    with Forkserver() as held:
        with Sandbox(["z = 3"], limits=LIMITS, timeouts=FAST, spares=held) as box:
            assert not isinstance(box._child, ForkedChild)
            assert box.namespace()["z"] == 3
        assert held._templates == {}


def test_the_template_refuses_to_serve_outside_bubblewrap(tmp_path):
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    boot = forks._BOOT
    package_root = os.path.dirname(os.path.dirname(os.path.dirname(forks.__file__)))
    done = subprocess.run(
        [sys.executable, "-I", "-c", boot, os.path.dirname(package_root), str(tmp_path), "0"],
        stdin=theirs.fileno(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    theirs.close()
    ours.close()
    assert done.returncode == 3
    assert "only inside bubblewrap's PID namespace" in done.stderr
