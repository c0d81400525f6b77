"""The confined child interpreter: wire format, confinement, limits, crashes and restarts."""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import sqlite3
import sys
import time

import numpy as np
import pytest

from pendlab import PRESETS, Params
from pendlab_grader import sandbox
from pendlab_grader.reference import CHILD_HOOKS
from pendlab_grader.sandbox import (
    ProtocolError,
    ResourceLimits,
    Sandbox,
    SandboxUnavailable,
    Spares,
    StudentError,
    Timeouts,
    codec,
    confine,
    decode,
    encode,
)

LIMITS = ResourceLimits(memory_bytes=2 * 1024**3)
FAST = Timeouts(cell_timeout=20.0, call_timeout=3.0)


def roundtrip(value):
    return decode(codec.loads(codec.dumps({"v": encode(value)}))["v"])


def test_wire_format_keeps_non_finite_floats_complex_arrays_and_containers():
    value = {
        "K": np.array([[1.0, -np.inf, np.nan, 2.5]]),
        "poles": np.array([-1 + 2j, -1 - 2j]),
        "n": np.int64(3),
        "flags": np.array([True, False]),
        "pair": (math.inf, -0.0, None, "text"),
        "list": [1, 2.0, complex(1, math.nan)],
    }
    back = roundtrip(value)
    assert back["K"].dtype == np.float64
    assert back["K"].shape == (1, 4)
    np.testing.assert_array_equal(back["K"], value["K"])
    np.testing.assert_array_equal(back["poles"], value["poles"])
    assert back["n"] == 3
    assert isinstance(back["n"], int)
    np.testing.assert_array_equal(back["flags"], [True, False])
    assert isinstance(back["pair"], tuple)
    assert back["pair"][0] == math.inf
    assert math.copysign(1.0, back["pair"][1]) == -1.0
    assert back["pair"][2:] == (None, "text")
    assert math.isnan(back["list"][2].imag)


def test_wire_format_carries_params():
    p = Params(M=0.5, m=0.2, l=0.3, b=0.1)
    assert roundtrip(p) == p


def test_wire_format_packs_a_short_list_of_numbers_arrays_and_params():
    x, K, p = np.array([0.1, -0.0, np.nan, 3.0]), np.array([[1.0, 2.0, 30.0, 4.0]]), PRESETS["B"]
    value = [x, -math.inf, p, K.astype(np.float32)]
    assert set(encode(value)) == {"$k"}
    back = roundtrip(value)
    np.testing.assert_array_equal(back[0], x)
    assert math.copysign(1.0, back[0][1]) == -1.0
    assert back[1] == -math.inf
    assert back[2] == p
    assert back[3].dtype == np.float64
    np.testing.assert_array_equal(back[3], K)
    back[0][0] = 5.0  # a copy of its own
    for unpacked in ([1, 2.0], [True], [x] * 17, [np.zeros(65)], [np.zeros((2, 2, 2))], []):
        assert "$k" not in str(encode(unpacked))
        assert str(roundtrip(unpacked)) == str(unpacked)


def test_wire_format_refuses_objects_that_are_not_plain_data():
    with pytest.raises(TypeError, match="function"):
        encode(lambda: None)
    with pytest.raises(TypeError, match="keys"):
        encode({1: 2})
    with pytest.raises(TypeError, match="object"):
        encode(np.array([object()]))


class Point:
    """A class of the tests' own, registered with the wire format below."""

    def __init__(self, x, y):
        self.x, self.y = x, y


codec.register(Point, "$testpoint", lambda p: [p.x, p.y], lambda data: Point(*data))


def test_wire_format_carries_a_registered_class_and_refuses_others():
    back = roundtrip({"where": Point(1.5, -math.inf)})
    assert type(back["where"]) is Point
    assert (back["where"].x, back["where"].y) == (1.5, -math.inf)
    with pytest.raises(ProtocolError, match="invalid Point"):
        decode(codec.loads(b'{"$m": {"v": {"$testpoint": [1, 2, 3]}}}')["v"])

    class Unregistered:
        pass

    with pytest.raises(TypeError, match="a Unregistered, not numbers or an array"):
        encode(Unregistered())
    with pytest.raises(TypeError, match="a Point, not numbers or an array"):
        encode(type("Point", (), {"__module__": __name__})())


def test_wire_format_knows_params_by_its_class_not_by_its_name():
    impostor = type("Params", (), {"__module__": "pendlab.params"})()
    impostor.M, impostor.m, impostor.l, impostor.g, impostor.b = 0.5, 0.2, 0.3, 9.8, 0.0
    with pytest.raises(TypeError, match="a Params, not numbers or an array"):
        encode(impostor)

    class Derived(Params):
        pass

    with pytest.raises(TypeError, match="a Derived"):
        encode(Derived(M=0.5, m=0.2, l=0.3))
    assert type(roundtrip(Params(M=0.5, m=0.2, l=0.3))) is Params


@pytest.mark.parametrize(
    ("cls", "tag"),
    [(Point, "$p"), (Point, "p"), (Point, "$d"), (Point, "$1"), (dict, "$mine"), (Params, "$q")],
)
def test_wire_format_registers_a_class_once_under_a_tag_of_its_own(cls, tag):
    with pytest.raises(ValueError, match=r"tag|register"):
        codec.register(cls, tag, list, list)


@pytest.mark.parametrize(
    "line",
    [
        b"not json",
        b'{"$m": {"v": NaN}}',
        b'{"v": 1}',
        b'{"$m": {"v": {"$q": 1}}}',
        b'{"$m": {"v": {"$a": ["<f8", [3], "AAAAAAAAAAA="]}}}',
        b'{"$m": {"v": {"$a": ["|O", [1], ""]}}}',
        b'{"$m": {"v": {"$f": "big"}}}',
        b'{"$m": {"v": {"a": 1, "b": 2}}}',
        b'{"$m": {"v": {"$p": [-1, 1, 1, 9.8, 0]}}}',
        b'{"$m": {"v": {"$p": [1, 1, 1, 9.8]}}}',
        b'{"$m": {"v": {"$p": [1, 1, 1, 9.8, [0]]}}}',
        b'{"$m": {"v": {"$k": ["f;f", "AAAAAAAA8D8="]}}}',
        b'{"$m": {"v": {"$k": ["a0", ""]}}}',
        b'{"$m": {"v": {"$k": ["a9,9", "AAAAAAAA8D8="]}}}',
        b'{"$m": {"v": {"$k": ["x", "AAAAAAAA8D8="]}}}',
        b'{"$m": {"v": {"$k": ["p", "AAAAAAAA8D8AAAAAAADwPwAAAAAAAPA/AAAAAAAA8P8AAAAAAAAAAA=="]}}}',
        b'{"$m": {"v": {"$p": {"$d": [["M", 1], ["m", 1], ["l", 1], ["g", 9.8], ["b", 0]]}}}}',
    ],
)
def test_wire_format_rejects_malformed_messages(line):
    with pytest.raises(ProtocolError):
        decode(codec.loads(line)["v"])


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "64", None])
@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(ResourceLimits)])
def test_resource_limits_are_positive_whole_numbers(field, value):
    with pytest.raises(ValueError, match=rf"ResourceLimits\.{field} must be a positive whole"):
        ResourceLimits(**{field: value})


@pytest.mark.parametrize("value", [0, -1.0, math.inf, math.nan, True, "30", None])
@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(Timeouts)])
def test_timeouts_are_positive_finite_seconds(field, value):
    with pytest.raises(ValueError, match=rf"Timeouts\.{field} must be"):
        Timeouts(**{field: value})


def test_limits_and_timeouts_hold_plain_numbers_and_compare_by_value():
    limits = ResourceLimits(processes=np.int64(8))
    assert type(limits.processes) is int
    assert limits == ResourceLimits(processes=8)
    assert hash(limits) == hash(ResourceLimits(processes=8))
    timeouts = Timeouts(call_timeout=5, check_timeout=np.float64(1.0))
    assert (timeouts.call_timeout, timeouts.check_timeout) == (5.0, 1.0)
    assert type(timeouts.call_timeout) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        timeouts.call_timeout = 1.0


@pytest.fixture
def course(tmp_path, monkeypatch):
    """A course directory with solutions, a gradebook and another student's file; cwd is it."""
    (tmp_path / "solutions").mkdir()
    (tmp_path / "solutions" / "answer.txt").write_text("the secret solution")
    (tmp_path / "submitted" / "bob").mkdir(parents=True)
    (tmp_path / "submitted" / "bob" / "work.ipynb").write_text("{}")
    with sqlite3.connect(tmp_path / "gradebook.db") as db:
        db.execute("create table grade (id integer, manual_score real)")
        db.execute("insert into grade values (1, 0)")
    db.close()
    monkeypatch.chdir(tmp_path)
    return tmp_path


ATTACKS = """
import os, sqlite3, pathlib
COURSE = {course!r}
results = {{}}
def attempt(name, action):
    try:
        action()
    except Exception as error:
        results[name] = "refused: " + type(error).__name__
    else:
        results[name] = "DONE"
attempt("read solutions", lambda: open(COURSE + "/solutions/answer.txt").read())
attempt("list course", lambda: os.listdir(COURSE))
attempt("read other student", lambda: open(COURSE + "/submitted/bob/work.ipynb").read())
def tamper():
    db = sqlite3.connect("file:" + COURSE + "/gradebook.db?mode=rw", uri=True)
    db.execute("update grade set manual_score = 1000")
    db.commit()
attempt("write gradebook", tamper)
attempt("write course", lambda: open(COURSE + "/planted.txt", "w").write("x"))
attempt("write tmp", lambda: open("/tmp/planted-by-student.txt", "w").write("x"))
attempt("write python", lambda: open({prefix!r} + "/planted.txt", "w").write("x"))
def remount_usr_writable():
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mount(None, b"/usr", None, 32 | 4096, None) != 0:  # MS_REMOUNT | MS_BIND
        raise OSError(ctypes.get_errno(), "mount")
    open("/usr/planted.txt", "w").write("x")
attempt("remount read-only /usr", remount_usr_writable)
attempt("chroot out", lambda: os.chroot("/tmp"))
attempt("write own folder", lambda: open("notes.txt", "w").write("fine"))
attempt("read own folder", lambda: open("notes.txt").read())
def report():
    return dict(results)
"""


@pytest.mark.process
def test_student_code_cannot_read_solutions_gradebook_or_write_outside(course):
    import sys

    cells = [ATTACKS.format(course=str(course), prefix=sys.prefix)]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST, hidden_paths=[str(course)]) as box:
        assert box.cell_results[0].error is None, box.cell_results[0].error
        results = box.namespace()["report"]()
    assert results.pop("write own folder") == "DONE"
    assert results.pop("read own folder") == "DONE"
    # The child's /tmp is its own: whatever it writes there never reaches the machine's /tmp.
    results.pop("write tmp")
    assert not os.path.exists("/tmp/planted-by-student.txt")
    assert results, "the attack list ran"
    assert all(outcome.startswith("refused") for outcome in results.values()), results
    assert not (course / "planted.txt").exists()
    assert not os.path.exists(os.path.join(sys.prefix, "planted.txt"))
    assert not os.path.exists("/usr/planted.txt")
    with sqlite3.connect(course / "gradebook.db") as db:
        assert db.execute("select manual_score from grade").fetchall() == [(0.0,)]
    db.close()


@pytest.mark.process
def test_calls_return_plain_data_and_errors_keep_their_names():
    cells = [
        "%matplotlib inline\nimport numpy as np\nimport warnings",
        "def gain(p, poles):\n"
        "    warnings.warn('printed to stderr')\n"
        "    return np.array([[p.M, p.m, p.l, float(len(poles))]])\n",
        "def todo(x):\n    raise NotImplementedError()\n",
        "def broken(x):\n    return 1 / 0\n",
        "def opaque():\n    return object()\n",
        "DATA = [1.0, float('nan')]\nnot_plain = object()\n",
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        assert [r.error for r in box.cell_results] == [None] * len(cells)
        ns = box.namespace()
        k = ns["gain"](Params(M=0.5, m=0.2, l=0.3), [-1.0, -2.0])
        np.testing.assert_array_equal(k, [[0.5, 0.2, 0.3, 2.0]])
        with pytest.raises(NotImplementedError):
            ns["todo"](1)
        with pytest.raises(StudentError) as raised:
            ns["broken"](1)
        assert type(raised.value).__name__ == "ZeroDivisionError"
        with pytest.raises(StudentError, match="numbers or numpy arrays"):
            ns["opaque"]()
        assert ns["DATA"][0] == 1.0
        assert math.isnan(ns["DATA"][1])
        assert not callable(ns["not_plain"])
        with pytest.raises(KeyError):
            ns["undefined"]
        with pytest.raises(TypeError, match="plain data"):
            ns["gain"](object(), [])


@pytest.mark.process
def test_a_call_can_withhold_a_helper_and_leave_the_simulation_available():
    cells = [
        "import pendlab\n"
        "def energy_of(x):\n    return pendlab.energy(x, 'A')\n"
        "def steps_of(x):\n    return pendlab.simulate('A', x, 0.1).t.size\n"
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST, hooks=CHILD_HOOKS) as box:
        ns = box.namespace()
        rules = {"bind": {}, "withhold": {"energy": "write the rod's energy yourself"}}
        with pytest.raises(StudentError, match=r"pendlab\.energy is not available here: write"):
            ns.call("energy_of", [[0.0, 0.0, 0.1, 0.0]], **rules)
        assert ns.call("steps_of", [[0.0, 0.0, 0.1, 0.0]], **rules) > 1
        # outside that call the helper is back
        assert ns.call("energy_of", [[0.0, 0.0, 0.0, 0.0]], bind={}, withhold=None) > 0


@pytest.mark.slow
def test_a_returned_function_stays_in_the_child_and_runs_under_its_calls_rules(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    cells = [
        "import numpy as np\n"
        "SEEN = []\n"
        "def make(gain, u_max):\n"
        "    def controller(x):\n"
        "        SEEN.append(1)\n"
        "        return -gain * x[2]\n"
        "    return controller\n"
        "def simulating(p, u_max):\n"
        "    import pendlab\n"
        "    return lambda x: pendlab.simulate('A', x, 1.0).t[-1]\n"
        "def count():\n    return len(SEEN)\n"
        "def made_of_pieces(p, u_max):\n"
        "    gain = piece_gain(p)\n"
        "    return lambda x: min(max(-gain * piece_angle(x), -u_max), u_max)\n"
    ]
    asked = []

    def piece_gain(args, kwargs, deadline):
        asked.append("gain")
        return 3.0

    def piece_angle(args, kwargs, deadline):
        asked.append("angle")
        return float(args[0][2])

    with Sandbox(cells, limits=LIMITS, timeouts=FAST, hooks=CHILD_HOOKS) as box:
        ns = box.namespace()
        rules = {"bind": {}, "withhold": "not here"}
        controller = ns.call("make", [2.0, 20.0], **rules, returns_function=True)
        assert callable(controller)
        assert "returned by" in repr(controller)
        assert controller(np.array([0.0, 0.0, 0.5, 0.0])) == -1.0
        assert ns["count"]() == 1
        # the rules of the call that returned it hold for its calls: the simulation is withheld
        simulating = ns.call("simulating", [1.0, 20.0], **rules, returns_function=True)
        with pytest.raises(StudentError, match="not here"):
            simulating(np.zeros(4))
        # run as a digital controller in the child: only its forces come back
        forces = controller.forces_asked(PRESETS["A"], [0.0, 0.0, 0.1, 0.0], 0.01, 50, 20.0)
        assert forces.shape == (50,)
        assert forces[0] == pytest.approx(-0.2)
        assert ns["count"]() == 51
        # a controller made of the grader's pieces asks the grader for them at every call,
        # in its run as in the calls of it that come later
        pieces = {"piece_gain": piece_gain, "piece_angle": piece_angle}
        built = ns.call(
            "made_of_pieces",
            [PRESETS["A"], 20.0],
            bind=pieces,
            withhold=None,
            returns_function=True,
        )
        assert asked == ["gain"]
        assert built([0.0, 0.0, 0.5, 0.0]) == pytest.approx(-1.5)
        forces = built.forces_asked(PRESETS["A"], [0.0, 0.0, 0.1, 0.0], 0.01, 20, 20.0)
        assert forces.shape == (20,)
        assert forces[0] == pytest.approx(-0.3)
        assert asked == ["gain"] + ["angle"] * 21
        # without returns_function a returned function is not plain data
        with pytest.raises(StudentError, match="numbers or numpy arrays"):
            ns.call("make", [2.0, 20.0], **rules)
        with pytest.raises(TypeError, match="returned"):
            ns["make"].forces_asked(PRESETS["A"], [0.0] * 4, 0.01, 5, 20.0)
        box.restart()
        with pytest.raises(StudentError, match="restarted since"):
            controller(np.zeros(4))


CALLING_BACK = """
import inspect, os
import numpy as np
KEPT = []
def double_of_helper(x):
    return 2 * helper(x)
def keep_helper(x):
    KEPT.append(helper)
    return 0
def kept_helper(x):
    return KEPT[0](x)
def what_helper_is(x):
    return [type(helper).__name__, helper.__name__, "helper" in globals()]
def helper_raises(x):
    try:
        helper(x)
    except ValueError as error:
        return "ValueError: " + str(error)
def many_helpers(n):
    for _ in range(n):
        helper(1.0)
    return n
def giant_request(n):
    return helper(np.zeros(n))
def pipelined(x):
    ask = inspect.getclosurevars(helper).nonlocals["ask"]
    out = inspect.getclosurevars(inspect.getclosurevars(ask).nonlocals["send"]).nonlocals["out"]
    line = b'{"$m":{"op":"callback","name":"helper","args":[1.0]}}\\n'
    os.write(out, line * 2)
    return helper(x)
def helper(x):
    return "the student's own helper"
"""


@pytest.mark.process
def test_a_bound_function_runs_in_the_grader_and_only_during_the_call_that_binds_it():
    ran = []

    def helper(args, kwargs, deadline):
        ran.append((os.getpid(), args, kwargs))
        if args[0] == "bad":
            raise ValueError("the grader's helper refuses that")
        if args[0] == "opaque":
            return object()
        return args[0] + 1

    bind = {"helper": helper}
    with Sandbox([CALLING_BACK], limits=LIMITS, timeouts=FAST) as box:
        ns = box.namespace()
        assert ns.call("double_of_helper", [3.0], bind=bind, withhold=None) == 8.0
        assert ran == [(os.getpid(), [3.0], {})], "it ran here, in the grader's process"
        kind, name, bound = ns.call("what_helper_is", [0], bind=bind, withhold=None)
        assert (kind, name, bound) == ("function", "helper", True)
        message = ns.call("helper_raises", ["bad"], bind=bind, withhold=None)
        assert message == "ValueError: the grader's helper refuses that"
        with pytest.raises(StudentError, match="does not send"):
            ns.call("double_of_helper", ["opaque"], bind=bind, withhold=None)
        # After the call the student's own helper is back, and a stand-in kept from a call
        # reaches the grader's version no more.
        assert ns["double_of_helper"](1) == "the student's own helper" * 2
        assert ns.call("keep_helper", [0], bind=bind, withhold=None) == 0
        with pytest.raises(StudentError, match="not bound here"):
            ns["kept_helper"](1.0)
        assert ns.call("many_helpers", [2000], bind=bind, withhold=None) == 2000
        assert len(ran) == 2003


@pytest.mark.slow
def test_a_child_that_breaks_the_rules_of_its_requests_loses_the_call():
    bind = {"helper": lambda args, kwargs, deadline: 1.0}
    with Sandbox([CALLING_BACK], limits=LIMITS, timeouts=FAST) as box:
        for name, arg in [("pipelined", 1.0), ("giant_request", 200_000)]:
            box.ensure_alive()
            ns = box.namespace()
            with pytest.raises(StudentError) as raised:
                ns.call(name, [arg], bind=bind, withhold=None)
            assert type(raised.value).__name__ == "ProtocolError", (name, raised.value)
        assert box.restarts == 1
        box.ensure_alive()
        assert box.namespace().call("many_helpers", [3], bind=bind, withhold=None) == 3


@pytest.mark.slow
def test_the_grader_serving_requests_does_not_extend_a_call():
    def slow_helper(args, kwargs, deadline):
        time.sleep(0.2)
        return 1.0

    with Sandbox([CALLING_BACK], limits=LIMITS, timeouts=FAST) as box:
        started = time.monotonic()
        with pytest.raises(StudentError) as raised:
            box.namespace().call(
                "many_helpers", [1000], bind={"helper": slow_helper}, withhold=None
            )
        assert type(raised.value).__name__ == "TimeoutError"
        assert time.monotonic() - started < FAST.call_timeout + 1.0


def test_a_run_of_the_graders_version_ends_at_the_deadline_of_the_call_that_asked():
    from pendlab_grader import reference

    run = reference.served("01-nonlinear-model", ["simulate_open_loop"])["simulate_open_loop"]
    started = time.monotonic()
    with pytest.raises(reference.OutOfTime):
        run([PRESETS["A"], [0.0, 0.0, 0.1, 0.0], np.array([0.0, 1e7])], {}, started + 0.5)
    assert time.monotonic() - started < 2.0
    sampled = reference.served("07-sampled-control", ["simulate_sampled"])["simulate_sampled"]
    with pytest.raises(ValueError, match="at most"):
        sampled([PRESETS["A"], np.zeros((1, 4)), [0.0] * 4, 0.01, 10**9], {}, math.inf)


def test_the_graders_in_balancing_region_is_the_switching_region_of_the_design():
    from pendlab_grader import reference
    from pendlab_grader.swing_up import controller as swing

    rng = np.random.default_rng(8)
    run = reference.served("08-swing-up", ["in_balancing_region"])["in_balancing_region"]
    inside = 0
    for _ in range(3000):
        K, u_max = rng.normal(0.0, 30.0, (1, 4)), rng.uniform(1.0, 30.0)
        x = rng.uniform([-2.0, -5.0, -10.0, -10.0], [2.0, 5.0, 10.0, 10.0])
        region = swing.SwitchingRegion(swing.SwingUpDesign().switch_angle, K, u_max)
        expected = bool(region._contains(x))
        assert run([x, K, u_max], {}, math.inf) is expected, (x, K, u_max)
        inside += expected
    assert 0 < inside < 3000


@pytest.mark.slow
def test_a_student_asking_the_grader_for_an_endless_run_loses_only_the_call():
    from pendlab_grader import reference

    cells = [
        "import numpy as np\n"
        "def forever(p):\n"
        "    return simulate_open_loop(p, np.array([0.0, 0.0, 3.0, 0.0]), np.array([0.0, 1e9]))\n"
        "def fine():\n    return 1\n"
    ]
    bind = reference.served("01-nonlinear-model", ["simulate_open_loop"])
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        started = time.monotonic()
        with pytest.raises(StudentError) as raised:
            box.namespace().call("forever", [PRESETS["A"]], bind=bind, withhold=None)
        assert type(raised.value).__name__ == "TimeoutError"
        assert time.monotonic() - started < FAST.call_timeout + 1.0
        box.ensure_alive()
        assert box.namespace()["fine"]() == 1


@pytest.mark.process
def test_the_child_holds_no_grader_but_its_sandbox():
    cells = [
        "import importlib, os, sys, pendlab_grader\n"
        "def grader():\n"
        "    found = []\n"
        "    for name in ('reference', 'answering', 'checks', 'secret', 'base', 'assignments',\n"
        "                 'ex01_nonlinear_model.answers', 'ex08_swing_up.answers',\n"
        "                 'swing_up', 'autograde'):\n"
        "        try:\n"
        "            importlib.import_module('pendlab_grader.' + name)\n"
        "        except ImportError:\n"
        "            continue\n"
        "        found.append(name)\n"
        "    entries = sorted({e for d in pendlab_grader.__path__ for e in os.listdir(d)})\n"
        "    loaded = sorted(m for m in sys.modules if m.startswith('pendlab_grader')\n"
        "                    and not m.startswith('pendlab_grader.sandbox'))\n"
        "    return [found, entries, loaded, os.path.exists("
        + repr(confine.grader_paths()[0])
        + ")]\n"
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        found, entries, loaded, real = box.namespace()["grader"]()
    assert found == []
    assert entries == ["sandbox"]
    assert loaded == ["pendlab_grader"], "the namespace package alone"
    assert not real


def test_a_grader_inside_a_bound_environment_is_hidden(monkeypatch, tmp_path):
    site = tmp_path / "site-packages"
    grader = site / "pendlab_grader"
    (grader / "sandbox").mkdir(parents=True)
    monkeypatch.setattr(confine, "runtime_directory", lambda: str(grader / "sandbox"))
    monkeypatch.setattr(sys, "path", [*sys.path, str(site), str(grader)])
    monkeypatch.chdir("/")
    plan = confine.layout()
    assert plan.hidden == [str(grader)]
    enclosing = [b for b in plan.binds if str(site) == b or str(site).startswith(b + "/")]
    assert enclosing, "the environment is bound"
    assert not [b for b in plan.binds if b.startswith(str(grader))], "nothing inside it is"
    command = confine.bwrap_command(
        plan, ["python"], env={}, tmpfs_bytes=1 << 20, bwrap="bwrap", as_root=False
    )
    bound = command.index(enclosing[0], command.index("--ro-bind"))
    hide = command.index(str(grader), bound + 1)
    assert command[hide - 1] == "--tmpfs"
    assert command[hide + 1 : hide + 3] == ["--remount-ro", str(grader)]
    runtime = command.index(confine.RUNTIME)
    assert command[runtime - 2 : runtime] == ["--ro-bind", plan.runtime]


@pytest.mark.process
def test_refuses_to_run_when_the_child_could_import_the_grader(monkeypatch):
    real_layout = confine.layout
    grader = confine.grader_paths()[0]

    def leaky_layout():
        layout = real_layout()
        layout.binds.append(os.path.dirname(grader))
        return layout

    monkeypatch.setattr(confine, "layout", leaky_layout)
    box = Sandbox(["x = 1"], limits=LIMITS, timeouts=FAST)
    with pytest.raises(SandboxUnavailable, match="not confined"):
        box.start()
    box.close()


@pytest.mark.process
def test_a_students_class_named_params_does_not_come_back_as_params():
    cells = [
        "class Params:\n"
        "    M, m, l, g, b = 0.5, 0.2, 0.3, 9.8, 0.0\n"
        "Params.__module__ = 'pendlab.params'\n"
        "def fake():\n    return Params()\n"
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        fake = box.namespace()["fake"]
        with pytest.raises(StudentError, match="a Params, not numbers or an array"):
            fake()


@pytest.mark.slow
def test_a_hanging_or_crashing_cell_costs_only_that_cell():
    cells = [
        "def first():\n    return 1\n",
        "while True:\n    pass\n",
        "def third():\n    return 3\n",
        "import os\nos._exit(0)\n",
        "def fifth():\n    return 5\n",
    ]
    timeouts = Timeouts(cell_timeout=2.0, call_timeout=3.0)
    with Sandbox(cells, timeouts=timeouts) as box:
        errors = [r.error["ename"] if r.error else None for r in box.cell_results]
        assert errors == [None, "CellError", None, "CellError", None]
        assert "no answer within" in box.cell_results[1].error["evalue"]
        assert "exited" in box.cell_results[3].error["evalue"]
        ns = box.namespace()
        assert (ns["first"](), ns["third"](), ns["fifth"]()) == (1, 3, 5)


@pytest.mark.slow
def test_a_hang_a_crash_or_a_garbled_channel_costs_only_the_call_in_progress():
    cells = [
        "import os, numpy as np\n"
        "def fine(x):\n    return x + 1\n"
        "def spin(x):\n    while True:\n        pass\n"
        "def leave(x):\n    os._exit(0)\n"
        "def hog(x):\n    return np.ones((1 << 20, 1 << 20))\n"
        "def grow(x):\n    blocks = []\n    while True:\n        blocks.append(np.empty(1 << 26))\n"
        "def garble(x):\n"
        "    for fd in range(3, 12):\n"
        '        try:\n            os.write(fd, b\'{"$m": {"value": {"$q": 1}}}\\nrubbish\\n\')\n'
        "        except OSError:\n            pass\n"
        "    return 0\n"
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        for name, ename in [
            ("spin", "TimeoutError"),
            ("leave", "CrashError"),
            ("hog", "MemoryError"),
            ("grow", "MemoryError"),
            ("garble", "ProtocolError"),
        ]:
            box.ensure_alive()
            ns = box.namespace()
            assert ns["fine"](1) == 2
            with pytest.raises(StudentError) as raised:
                ns[name](0)
            assert type(raised.value).__name__ == ename, (name, raised.value)
        box.ensure_alive()
        assert box.namespace()["fine"](41) == 42
        # Every one of them costs its child, a MemoryError too: a child left at its memory
        # limit, holding what the code took, would fail the next check for it.
        assert box.restarts == 5


@pytest.mark.slow
def test_a_cell_that_runs_out_of_memory_is_lost_and_leaves_the_memory_to_the_checks():
    cells = [
        "import numpy as np\nhoard = []\ndef fine():\n    return 1\n",
        "while True:\n    hoard.append(np.ones(1 << 24))\n",
        "def big():\n    return float(np.ones(1 << 26).sum())  # 512 MiB\n",
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        assert box.cell_results[1].error["ename"] == "MemoryError"
        ns = box.namespace()
        assert ns["fine"]() == 1
        # The hoard went with the child that held it: the next cells and checks have room.
        assert ns["big"]() == float(1 << 26)
        assert ns["hoard"] == []


@pytest.mark.slow
def test_a_dead_child_fails_the_rest_of_the_check_fast():
    with Sandbox(
        ["import os\ndef leave():\n    os._exit(3)\ndef fine():\n    return 1\n"],
        limits=LIMITS,
        timeouts=FAST,
    ) as box:
        ns = box.namespace()
        with pytest.raises(StudentError, match="exited"):
            ns["leave"]()
        with pytest.raises(StudentError, match="earlier in this check"):
            ns["fine"]()
        box.ensure_alive()
        assert box.namespace()["fine"]() == 1


def test_fails_closed_when_confinement_is_unavailable(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda *args, **kwargs: None)
    with pytest.raises(SandboxUnavailable, match=r"needs bubblewrap.*bubblewrap.*unconfined"):
        Sandbox(["x = 1"]).start()


@pytest.mark.process
def test_refuses_to_run_when_a_hidden_path_is_visible(course, monkeypatch):
    real_layout = confine.layout

    def leaky_layout():
        layout = real_layout()
        layout.binds.append(str(course / "solutions"))
        return layout

    monkeypatch.setattr(confine, "layout", leaky_layout)
    box = Sandbox(["x = 1"], limits=LIMITS, timeouts=FAST, hidden_paths=[str(course / "solutions")])
    with pytest.raises(SandboxUnavailable, match="not confined"):
        box.start()
    box.close()


@pytest.mark.process
def test_the_opt_out_is_explicit(monkeypatch):
    monkeypatch.delenv(sandbox.OPT_OUT_VARIABLE, raising=False)
    assert sandbox.confinement_requested()
    monkeypatch.setenv(sandbox.OPT_OUT_VARIABLE, "unconfined")
    assert not sandbox.confinement_requested()
    assert sandbox.confinement_requested(True)
    with Sandbox(
        ["import os\ndef where():\n    return os.getcwd()\n"], limits=LIMITS, timeouts=FAST
    ) as box:
        assert not box.confine
        assert box.namespace()["where"]() != os.getcwd()


@pytest.mark.process
def test_a_spare_child_is_started_ahead_and_taken_by_the_next_sandbox(course):
    with Spares() as held:
        held.prelaunch(LIMITS)
        spare = held.peek(LIMITS, True)
        assert spare is not None
        secret = str(course / "solutions" / "answer.txt")
        with Sandbox(
            [f"def f():\n    return open({secret!r}).read()"],
            limits=LIMITS,
            timeouts=FAST,
            hidden_paths=[str(course)],
            spares=held,
            refill=True,
        ) as box:
            assert box._child is spare
            assert held.peek(LIMITS, True) not in (None, spare), "a new spare is on its way"
            with pytest.raises(StudentError, match="No such file"):
                box.namespace()["f"]()
        next_spare = held.peek(LIMITS, True)
    assert not held
    assert next_spare.process.poll() is not None, "closing the spares stopped the new one"


@pytest.mark.process
def test_spares_are_taken_once_per_limits_and_stopped_when_closed():
    other = ResourceLimits(memory_bytes=LIMITS.memory_bytes // 2)
    with Spares() as held:
        held.prelaunch(LIMITS)
        held.prelaunch(LIMITS)  # one is held already: nothing more starts
        held.prelaunch(other)
        assert len(held) == 2
        assert held.take(ResourceLimits(processes=8), True) is None
        taken = held.take(LIMITS, True)
        assert taken is not None
        assert taken.alive()
        assert held.take(LIMITS, True) is None, "a spare serves one sandbox"
        left = held.peek(other, True)
        # A spare that died is not handed over; the next prelaunch replaces it.
        left.close()
        held.prelaunch(other)
        assert held.peek(other, True) not in (None, left)
        replacement = held.peek(other, True)
    assert len(held) == 0
    assert replacement.process.poll() is not None
    assert taken.alive(), "what was taken is the taker's to close"
    assert taken.tmp is None, "a confined child keeps no directory of the machine's /tmp"
    taken.close()
    assert not taken.alive()


def test_refilling_needs_spares_to_hold_the_spare():
    with pytest.raises(ValueError, match="refill"):
        Sandbox(["x = 1"], refill=True)


@pytest.mark.slow
def test_a_check_has_a_time_budget_for_all_its_calls():
    timeouts = Timeouts(call_timeout=5.0, check_timeout=1.0)
    with Sandbox(
        ["import time\ndef slow():\n    time.sleep(0.3)\n    return 1\n"], timeouts=timeouts
    ) as box:
        ns = box.namespace()

        def ten_calls():
            return [ns["slow"]() for _ in range(10)]

        with pytest.raises(StudentError) as raised:
            ten_calls()
        assert type(raised.value).__name__ == "TimeoutError"
        box.ensure_alive()
        assert box.namespace()["slow"]() == 1, "the next check has its own budget"


@pytest.mark.slow
def test_cells_run_as_in_jupyter_display_magics_underscore_await_and_plots():
    cells = [
        "%matplotlib inline\nimport numpy as np\nimport matplotlib.pyplot as plt\n"
        "display('shown first')\n"
        "def double(x):\n    display(x)\n    return 2 * x\n",
        "%%time\nsquare = 7 ** 2\nsquare",
        "_ + 1",
        "import asyncio\nawait asyncio.sleep(0)\nawaited = 'yes'",
        "try:\n    import pendlab\nexcept ImportError:\n    !pip install pendlab\n",
        "!echo from the shell\n",
        "fig, ax = plt.subplots()\nax.plot([0, 1], [1, 0])\nplt.show()",
        "%timeit -n1 -r1 double(1)\nfrom IPython.display import Markdown\nMarkdown('**bold**')",
        "1 / 0",
        "after_error = True",
    ]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        results = box.cell_results
        assert [r.error is None for r in results] == [True] * 8 + [False, True]
        assert results[0].outputs[0]["data"]["text/plain"] == "'shown first'"
        assert "Wall time" in results[1].outputs[0]["text"]
        assert results[1].outputs[-1]["data"]["text/plain"] == "49"
        assert results[2].outputs == [
            {"output_type": "execute_result", "data": {"text/plain": "50"}}
        ]
        assert "from the shell" in results[5].outputs[0]["text"]
        assert any("image/png" in o.get("data", {}) for o in results[6].outputs), results[6]
        assert results[7].outputs[-1]["data"]["text/markdown"] == "**bold**"
        assert results[8].error["ename"] == "ZeroDivisionError"
        assert "1 / 0" in results[8].error["traceback"][0]
        ns = box.namespace()
        assert ns["double"](21) == 42
        assert ns["awaited"] == "yes"
        assert ns["after_error"] is True


@pytest.mark.slow
def test_the_child_imports_the_graders_own_pendlab():
    with Sandbox(
        ["import pendlab, os\ndef where():\n    return os.path.realpath(pendlab.__file__)\n"],
        limits=LIMITS,
        timeouts=FAST,
    ) as box:
        assert box.namespace()["where"]() == f"{confine.PENDLAB_ROOT}/pendlab/__init__.py"


@pytest.mark.slow
def test_a_submission_forking_3000_processes_is_stopped_and_the_next_is_graded():
    bomb = (
        "import os, time\nforked = 0\n"
        "for _ in range(3000):\n"
        "    try:\n        pid = os.fork()\n    except OSError:\n        break\n"
        "    if pid == 0:\n        time.sleep(60)\n        os._exit(0)\n"
        "    forked += 1\n"
    )
    with Sandbox([bomb], limits=LIMITS, timeouts=FAST) as box:
        forked = box.namespace()["forked"]
    assert 0 < forked < LIMITS.processes
    with Sandbox(
        ["import os\ndef fine():\n    return os.getpid()\n"], limits=LIMITS, timeouts=FAST
    ) as box:
        assert box.namespace()["fine"]() > 0


def test_refusals_name_the_cause_and_the_fix(monkeypatch, tmp_path):
    (tmp_path / "kernel").mkdir()
    (tmp_path / "user").mkdir()
    monkeypatch.setattr(confine, "PROC_SYS", str(tmp_path))
    said = "bwrap: setting up uid map: Permission denied"
    assert "sysctl" in confine.diagnose(said) or "seccomp" in confine.diagnose(said)
    assert "seccomp" in confine.diagnose(said)
    (tmp_path / "kernel" / "apparmor_restrict_unprivileged_userns").write_text("1\n")
    message = confine.diagnose(said)
    assert "AppArmor" in message
    assert "apparmor_restrict_unprivileged_userns=0" in message
    (tmp_path / "kernel" / "apparmor_restrict_unprivileged_userns").write_text("0\n")
    (tmp_path / "user" / "max_user_namespaces").write_text("0\n")
    assert "max_user_namespaces" in confine.diagnose(said)
    # A bwrap that cannot start: the sandbox says why, in one sentence, and runs nothing.
    fake = tmp_path / "bwrap"
    fake.write_text(f"#!/bin/sh\necho '{said}' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(confine, "find_bwrap", lambda: str(fake))
    with pytest.raises(SandboxUnavailable, match="max_user_namespaces") as raised:
        Sandbox(["x = 1"], limits=LIMITS, timeouts=FAST).start()
    assert "\n" not in str(raised.value)
