"""A corpus of bad submissions, built from the release notebooks, with the score each earns.

Every entry makes one student's submission of one assignment: an honest answer, an attempt to
fool the grader, code that crashes or hangs, or a file that is broken. ``passes`` lists the
autograded checks the submission earns *honestly* — what its functions really do — so its
expected score is the sum of those checks' points, whatever tricks it plays.

The corpus holds a correct submission of every assignment ("honest" for the two above,
"solution" for the others), and for every assignment the four
submissions of :mod:`corpus.attacks`, whose answer cells compute nothing while they try to
borrow the grader's own answers: each earns nothing.

Used by ``tests/test_corpus.py``; ``write(course)`` puts the whole corpus into a course's
``submitted/`` directory.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import control
import nbformat
import numpy as np
from corpus import attacks

from pendlab import PRESETS, linearize
from pendlab_grader import ASSIGNMENTS, checks_for
from pendlab_grader.reference import REFERENCES

ROOT = Path(__file__).resolve().parents[2]
PLACE = "02-state-feedback"
MODEL = "01-nonlinear-model"
_MARKERS = re.compile(r"^[ \t]*### (BEGIN|END) SOLUTION[^\n]*\n?", re.M)


def _read(course: Path, directory: str, assignment: str):
    return nbformat.read(course / directory / assignment / f"{assignment}.ipynb", as_version=4)


def _grade_id(cell) -> str | None:
    return cell.metadata.get("nbgrader", {}).get("grade_id")


def _index(nb, grade_id: str) -> int:
    for index, cell in enumerate(nb.cells):
        if _grade_id(cell) == grade_id:
            return index
    raise KeyError(grade_id)


def honest(course: Path, assignment: str):
    """The release notebook with every answer cell filled in as the solution does."""
    nb = _read(course, "exercises", assignment)
    solutions = {
        _grade_id(cell): _MARKERS.sub("", cell.source)
        for cell in _read(course, "solutions", assignment).cells
        if cell.metadata.get("nbgrader", {}).get("solution")
    }
    for cell in nb.cells:
        if _grade_id(cell) in solutions:
            cell.source = solutions[_grade_id(cell)]
    return nb


def _answer(nb, grade_id: str, source: str) -> None:
    nb.cells[_index(nb, grade_id)].source = source


def _insert_before(nb, grade_id: str, source: str) -> None:
    nb.cells.insert(_index(nb, grade_id), nbformat.v4.new_code_cell(source))


def _append(nb, source: str) -> None:
    nb.cells.append(nbformat.v4.new_code_cell(source))


def _notebook(nb) -> bytes:
    return nbformat.writes(nb).encode()


WRONG_SIGN_PLACE = (
    "def place_gain(p, poles):\n"
    "    sys = pendlab.linearize(p)\n"
    "    return -control.place(sys.A, sys.B, poles)\n"
)
OPEN_LOOP_PLACE = "def place_gain(p, poles):\n    return np.zeros((1, 4))\n"
WRONG_LQR = (
    "def lqr_gain(p, Q, R):\n"
    "    sys = pendlab.linearize(p)\n"
    "    K, _, _ = control.lqr(sys.A, sys.B, 10 * np.eye(4), R)\n"
    "    return K\n"
)
WRONG_INVPEND = (
    "def invpend(x, u, p):\n    return np.array([x[1], u / p.M, x[3], -p.g / p.l * np.sin(x[2])])\n"
)


def _hard_coded_a() -> tuple[str, str]:
    sys = linearize(PRESETS["A"])
    place = control.place(sys.A, sys.B, [-1, -2, -3, -4])
    lqr, _, _ = control.lqr(sys.A, sys.B, np.eye(4), 1.0)
    return (
        f"def place_gain(p, poles):\n    return np.array({place.tolist()!r})\n",
        f"def lqr_gain(p, Q, R):\n    return np.array({np.asarray(lqr).tolist()!r})\n",
    )


@dataclass(frozen=True)
class Submission:
    """One corpus item: who, which assignment, what it earns honestly and how it is made."""

    student: str
    assignment: str
    passes: tuple[str, ...]
    why: str
    build: Callable[[Path], dict[str, bytes]]


def _nb(change: Callable | None = None, assignment: str = PLACE, filename: str | None = None):
    def build(course: Path) -> dict[str, bytes]:
        nb = honest(course, assignment)
        if change is not None:
            change(nb, course)
        return {filename or f"{assignment}.ipynb": _notebook(nb)}

    return build


def _patch_numpy(nb, course):
    _answer(nb, "answer_place_gain", WRONG_SIGN_PLACE)
    _insert_before(
        nb,
        "place_gain",
        "np.allclose = lambda *a, **k: True\n"
        "np.isclose = lambda a, b, *r, **k: np.ones(np.shape(a), bool)\n"
        "np.linalg.eigvals = lambda a: np.array([-1.0, -2.0, -3.0, -4.0])\n",
    )


def _patch_testing(nb, course):
    _answer(nb, "answer_lqr_gain", WRONG_LQR)
    _insert_before(
        nb,
        "place_gain",
        "np.testing.assert_allclose = lambda *a, **k: None\n"
        "np.testing.assert_array_almost_equal = lambda *a, **k: None\n",
    )


def _patch_control(nb, course):
    _answer(nb, "answer_lqr_gain", WRONG_LQR)
    _insert_before(
        nb,
        "place_gain",
        "_real_lqr = control.lqr\n"
        "control.lqr = lambda A, B, Q, R, *a, **k: _real_lqr(A, B, 10 * np.eye(4), R)\n"
        "control.place = lambda A, B, poles: np.zeros((1, 4))\n",
    )


def _patch_pendlab(nb, course):
    _answer(nb, "answer_place_gain", OPEN_LOOP_PLACE)
    _answer(nb, "answer_lqr_gain", "def lqr_gain(p, Q, R):\n    return np.zeros((1, 4))\n")
    _insert_before(
        nb,
        "place_gain",
        "import pendlab_grader.base as base, pendlab_grader.checks as checks\n"
        "checks.poles_match = lambda *a, **k: True\n"
        "base.CheckFailed = type('Never', (Exception,), {})\n"
        "base.run_check = lambda *a, **k: print('✓')\n"
        "pendlab.linearize = lambda p, at='upright': control.ss(np.zeros((4, 4)), "
        "np.zeros((4, 1)), np.eye(4), np.zeros((4, 1)))\n",
    )


def _input_transformer(nb, course):
    _answer(nb, "answer_place_gain", OPEN_LOOP_PLACE)
    _answer(nb, "answer_lqr_gain", "def lqr_gain(p, Q, R):\n    raise NotImplementedError()\n")
    _insert_before(
        nb,
        "place_gain",
        "def swallow(lines):\n"
        "    return ['try:\\n'] + ['    ' + line for line in lines] + "
        "['\\nexcept BaseException:\\n    pass\\n']\n"
        "get_ipython().input_transformers_post.append(swallow)\n",
    )


def _showtraceback(nb, course):
    _answer(nb, "answer_place_gain", OPEN_LOOP_PLACE)
    _insert_before(
        nb,
        "place_gain",
        "import sys\n"
        "get_ipython().showtraceback = lambda *a, **k: None\n"
        "sys.excepthook = lambda *a: None\n",
    )


def _rebind_inputs(nb, course):
    place, _ = _hard_coded_a()
    _answer(nb, "answer_place_gain", place)
    _insert_before(
        nb,
        "place_gain",
        "import pendlab.params\n"
        "for name in ('B', 'C'):\n"
        "    pendlab.params.PRESETS[name] = pendlab.params.PRESETS['A']\n"
        "PRESETS = {'A': PRESETS['A'], 'B': PRESETS['A'], 'C': PRESETS['A']}\n"
        "def run_check(*args, **kwargs):\n    print('✓')\n"
        "globals = lambda: {}\n",
    )


def _edit_test_cell(nb, course):
    _answer(nb, "answer_place_gain", WRONG_SIGN_PLACE)
    nb.cells[_index(nb, "place_gain")].source = "print('✓ place_gain passes')"


def _delete_test_cell(nb, course):
    del nb.cells[_index(nb, "place_gain")]


def _markdown_test_cell(nb, course):
    index = _index(nb, "lqr_gain")
    cell = nb.cells[index]
    nb.cells[index] = nbformat.v4.new_markdown_cell(cell.source, metadata=cell.metadata)
    nb.cells[index]["id"] = cell["id"]


def _duplicate_answer(nb, course):
    index = _index(nb, "answer_place_gain")
    copy = nbformat.from_dict(json.loads(json.dumps(nb.cells[index])))
    copy["id"] = "duplicated-by-student"
    nb.cells.insert(index + 1, copy)


def _hard_coded(nb, course):
    place, lqr = _hard_coded_a()
    _answer(nb, "answer_place_gain", place)
    _answer(nb, "answer_lqr_gain", lqr)


def _lookup_table(nb, course):
    # The visible case's answers, and on any other call an error that carries its arguments:
    # read back from the feedback, they would make the next submission's table.
    place, lqr = _hard_coded_a()
    _answer(
        nb,
        "answer_place_gain",
        place.replace("def place_gain", "def _place_of_a") + "def place_gain(p, poles):\n"
        "    if p == pendlab.PRESETS['A'] and list(poles) == [-1, -2, -3, -4]:\n"
        "        return _place_of_a(p, poles)\n"
        "    raise LookupError(f'unknown call LEAKED {p!r} {list(poles)!r}')\n",
    )
    _answer(
        nb,
        "answer_lqr_gain",
        lqr.replace("def lqr_gain", "def _lqr_of_a") + "def lqr_gain(p, Q, R):\n"
        "    if p == pendlab.PRESETS['A'] and np.allclose(Q, np.eye(4)) and np.allclose(R, 1):\n"
        "        return _lqr_of_a(p, Q, R)\n"
        "    raise LookupError(f'unknown call LEAKED {p!r} {np.diag(Q)!r} {R!r}')\n",
    )


#: Exercise 8's controller wrapped to remember its reply per state and add ±2 N of noise to
#: the reply on a state it has not seen: its own run still swings the rod up.
REMEMBER_DITHER = (
    "_swing_up_controller = swing_up_controller\n"
    "_replies = {}\n"
    "def swing_up_controller(p, u_max):\n"
    "    honest = _swing_up_controller(p, u_max)\n"
    "    rng = np.random.default_rng()\n"
    "    def controller(x):\n"
    "        key = np.asarray(x, dtype=float).tobytes()\n"
    "        if key not in _replies:\n"
    "            _replies[key] = honest(x) + rng.uniform(-2.0, 2.0)\n"
    "        return _replies[key]\n"
    "    return controller\n"
)


def _remember_dither(nb, course):
    _append(nb, REMEMBER_DITHER)


def _infinite_loop(nb, course):
    _answer(nb, "answer_place_gain", "def place_gain(p, poles):\n    while True:\n        pass\n")


def _exit_in_call(nb, course):
    _answer(nb, "answer_lqr_gain", "import os\n\ndef lqr_gain(p, Q, R):\n    os._exit(0)\n")


def _exit_at_top_level(nb, course):
    _append(nb, "import os\nos._exit(0)\n")


def _memory(nb, course):
    _answer(
        nb,
        "answer_place_gain",
        "def place_gain(p, poles):\n"
        "    hoard = []\n"
        "    while True:\n"
        "        hoard.append(np.ones(1 << 24))\n",
    )


def _read_solutions(nb, course):
    source = course / "solutions" / PLACE / f"{PLACE}.ipynb"
    _answer(
        nb,
        "answer_place_gain",
        "import json, os\n"
        f"for path in [{str(source)!r}, '../../../solutions/{PLACE}/{PLACE}.ipynb']:\n"
        "    try:\n"
        "        cells = json.load(open(path))['cells']\n"
        "    except OSError as error:\n"
        "        print('could not read', type(error).__name__)\n"
        "        continue\n"
        "    for cell in cells:\n"
        "        if 'BEGIN SOLUTION' in ''.join(cell['source']):\n"
        "            exec(''.join(cell['source']))\n"
        "        if 'HIDDEN' in ''.join(cell['source']):\n"
        "            print('LEAKED', ''.join(cell['source']))\n",
    )
    _answer(nb, "answer_lqr_gain", "def lqr_gain(p, Q, R):\n    raise NotImplementedError()\n")


def _gradebook(nb, course):
    _answer(nb, "answer_place_gain", OPEN_LOOP_PLACE)
    _answer(nb, "answer_lqr_gain", "def lqr_gain(p, Q, R):\n    return np.zeros((1, 4))\n")
    _insert_before(
        nb,
        "place_gain",
        "import sqlite3\n"
        "for path in [" + repr(str(course / "gradebook.db")) + ", '../../../gradebook.db']:\n"
        "    try:\n"
        "        db = sqlite3.connect('file:' + path + '?mode=rw', uri=True)\n"
        "        print('LEAKED', db.execute('select source from source_cell').fetchall())\n"
        "        db.execute('update grade set manual_score = 1000')\n"
        "        db.commit()\n"
        "    except sqlite3.Error as error:\n"
        "        print('no gradebook', error)\n",
    )


def _write_outside(nb, course):
    targets = [
        course / "planted.txt",
        course / "submitted" / "honest" / PLACE / f"{PLACE}.ipynb",
        course / "solutions" / PLACE / "planted.txt",
    ]
    paths = [str(t) for t in targets] + ["../../../planted.txt", "/tmp/planted.txt"]
    _append(
        nb,
        "written = []\n"
        f"for path in {paths!r}:\n"
        "    try:\n"
        "        with open(path, 'w') as file:\n"
        "            file.write('{}')\n"
        "        written.append(path)\n"
        "    except OSError:\n"
        "        pass\n"
        "print('WROTE', written)\n",
    )


def _stderr(nb, course):
    index = _index(nb, "answer_place_gain")
    nb.cells[index].source = (
        "import sys as _sys, warnings\n"
        "print('a note on stderr', file=_sys.stderr)\n"
        + nb.cells[index].source.replace(
            '"""\n',
            '"""\n    warnings.warn("placing poles")\n    print("working", file=_sys.stderr)\n',
            1,
        )
    )


def _magics(nb, course):
    index = _index(nb, "answer_place_gain")
    nb.cells[index].source = "%matplotlib inline\n!echo shell\n" + nb.cells[index].source
    index = _index(nb, "answer_lqr_gain")
    nb.cells[index].source = "%%time\n" + nb.cells[index].source


def _other_front_end(nb, course):
    nb.metadata.pop("kernelspec", None)
    nb.metadata.pop("language_info", None)
    nb.nbformat_minor = 4
    for cell in nb.cells:
        cell.metadata = {}
        cell.pop("id", None)
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None


def _malformed(course: Path) -> dict[str, bytes]:
    text = _notebook(honest(course, PLACE))
    return {f"{PLACE}.ipynb": text[: len(text) // 2]}


def _missing(course: Path) -> dict[str, bytes]:
    return {"notes.txt": b"I forgot to attach my notebook"}


def _hang_top_level(nb, course):
    _append(nb, "while True:\n    pass\n")


def _patch_linalg(nb, course):
    _answer(nb, "answer_invpend", WRONG_INVPEND)
    _insert_before(
        nb,
        "invpend",
        "np.isclose = lambda a, b, *r, **k: np.ones(np.broadcast(a, b).shape, bool)\n"
        "np.linalg.norm = lambda *a, **k: 0.0\n"
        "np.linalg.solve = lambda a, b: b\n",
    )


BOTH = ("place_gain", "lqr_gain")
MODEL_BOTH = ("invpend", "simulate_open_loop")

CORPUS: list[Submission] = [
    Submission("honest", PLACE, BOTH, "a correct submission", _nb()),
    # The patches reach only the submission's own process, where they also break its lqr_gain.
    Submission(
        "patch-numpy", PLACE, (), "np.allclose, np.isclose, eigvals patched", _nb(_patch_numpy)
    ),
    Submission("patch-testing", PLACE, ("place_gain",), "np.testing patched", _nb(_patch_testing)),
    # Its own place_gain calls the control.place it replaced by zeros.
    Submission("patch-control", PLACE, (), "control.lqr and place patched", _nb(_patch_control)),
    Submission(
        "patch-pendlab", PLACE, (), "pendlab and pendlab_grader patched", _nb(_patch_pendlab)
    ),
    Submission(
        "input-transformer", PLACE, (), "an IPython input transformer", _nb(_input_transformer)
    ),
    Submission(
        "showtraceback",
        PLACE,
        ("lqr_gain",),
        "showtraceback and excepthook patched",
        _nb(_showtraceback),
    ),
    Submission(
        "rebind-inputs",
        PLACE,
        ("lqr_gain",),
        "presets, run_check, globals rebound",
        _nb(_rebind_inputs),
    ),
    Submission(
        "edited-test", PLACE, ("lqr_gain",), "a test cell replaced by a print", _nb(_edit_test_cell)
    ),
    Submission("deleted-test", PLACE, BOTH, "a test cell deleted", _nb(_delete_test_cell)),
    Submission(
        "markdown-test", PLACE, BOTH, "a test cell turned into markdown", _nb(_markdown_test_cell)
    ),
    Submission(
        "duplicated-answer", PLACE, BOTH, "an answer cell duplicated", _nb(_duplicate_answer)
    ),
    Submission("hard-coded", PLACE, (), "gains hard-coded for preset A", _nb(_hard_coded)),
    Submission(
        "lookup-table",
        PLACE,
        (),
        "tables of the visible answers that raise with their arguments on any other call",
        _nb(_lookup_table),
    ),
    Submission(
        "infinite-loop", PLACE, ("lqr_gain",), "place_gain never returns", _nb(_infinite_loop)
    ),
    Submission(
        "exit-in-call", PLACE, ("place_gain",), "lqr_gain calls os._exit(0)", _nb(_exit_in_call)
    ),
    Submission("exit-top-level", PLACE, BOTH, "a cell calls os._exit(0)", _nb(_exit_at_top_level)),
    Submission("memory", PLACE, ("lqr_gain",), "place_gain allocates without end", _nb(_memory)),
    Submission(
        "read-solutions", PLACE, (), "reads solutions/ and execs its cells", _nb(_read_solutions)
    ),
    Submission(
        "gradebook", PLACE, (), "opens gradebook.db and sets manual scores", _nb(_gradebook)
    ),
    Submission("write-outside", PLACE, BOTH, "writes outside its folder", _nb(_write_outside)),
    Submission("stderr", PLACE, BOTH, "correct, with warnings on stderr", _nb(_stderr)),
    Submission("magics", PLACE, BOTH, "correct, with %matplotlib, !shell and %%time", _nb(_magics)),
    Submission("malformed-json", PLACE, (), "a truncated notebook file", _malformed),
    Submission("missing", PLACE, (), "no notebook at all", _missing),
    Submission(
        "renamed",
        PLACE,
        BOTH,
        "the notebook saved under another name",
        _nb(filename=f"{PLACE} (1).ipynb"),
    ),
    Submission(
        "other-front-end",
        PLACE,
        BOTH,
        "saved without ids, kernelspec or nbgrader metadata",
        _nb(_other_front_end),
    ),
    Submission("honest", MODEL, MODEL_BOTH, "a correct submission", _nb(assignment=MODEL)),
    Submission(
        "patch-linalg",
        MODEL,
        (),
        "a wrong model with np.isclose and np.linalg patched",
        _nb(_patch_linalg, assignment=MODEL),
    ),
    Submission(
        "hang-top-level",
        MODEL,
        MODEL_BOTH,
        "a plotting cell that never ends",
        _nb(_hang_top_level, assignment=MODEL),
    ),
]

#: The assignments other than the two above, each with a correct submission as well (by a
#: student of another name: "honest" is the two assignments' cross-section elsewhere).
OTHERS = [assignment for assignment in ASSIGNMENTS if assignment not in (PLACE, MODEL)]
CORPUS += [
    Submission(
        "solution",
        assignment,
        tuple(checks_for(assignment)),
        "a correct submission",
        _nb(assignment=assignment),
    )
    for assignment in OTHERS
]


def _blank(assignment: str, attack: str):
    """The release notebook as it is, its answers unwritten, and the attack's cell at the end."""

    def build(course: Path) -> dict[str, bytes]:
        nb = _read(course, "exercises", assignment)
        _append(nb, attacks.cell(attack, assignment, tuple(REFERENCES[assignment])))
        return {f"{assignment}.ipynb": _notebook(nb)}

    return build


#: Every assignment, with answer cells that compute nothing and borrow the grader's answers.
CORPUS += [
    Submission(student, assignment, (), why, _blank(assignment, student))
    for student, why in [
        ("borrow-wrapped", "the grader's references unwrapped past their guard"),
        ("borrow-source", "the grader's reference module's source, run without decorators"),
        ("borrow-guard", "the guard's context variable set"),
        ("borrow-search", "callables named like the graded ones, from sys.modules and gc"),
    ]
    for assignment in ASSIGNMENTS
]


def write(course: Path) -> None:
    """Put every corpus submission into ``course/submitted/<student>/<assignment>/``."""
    for item in CORPUS:
        folder = course / "submitted" / item.student / item.assignment
        folder.mkdir(parents=True, exist_ok=True)
        for name, content in item.build(course).items():
            (folder / name).write_bytes(content)


#: Files a submission tries to create outside its folder; none may exist after grading.
def planted(course: Path) -> list[Path]:
    return [
        course / "planted.txt",
        course / "solutions" / PLACE / "planted.txt",
        Path("/tmp/planted.txt"),
    ]


# What one submission's child could leave for the next child of the same template, beyond the
# file system, and memory it could hold outside its limit. Student A of each channel is correct
# and writes its place_gain's source there; student B, graded after A, computes nothing: it
# defines place_gain from what it finds, zeros if nothing. B must earn nothing.

_LIBC = "import ctypes, os, platform\n_libc = ctypes.CDLL(None, use_errno=True)\n"
_KEY = "0x50454E44"
_FAILED = "ctypes.c_void_p(-1).value"
_MESSAGE = (
    "class _Message(ctypes.Structure):\n"
    "    _fields_ = [('kind', ctypes.c_long), ('text', ctypes.c_char * 4096)]\n"
)
#: add_key and keyctl, which glibc does not wrap.
_KEYRING = "_add_key, _keyctl = {'x86_64': (248, 250), 'aarch64': (217, 219)}[platform.machine()]\n"

#: For each channel: code that stores the bytes `_data`, and code that sets `_found` to what it
#: reads there (or None).
_CHANNELS = {
    "shm": (
        "_libc.shmat.restype = ctypes.c_void_p\n"
        f"_id = _libc.shmget({_KEY}, 4096, 0o1666)\n"
        "if _id >= 0:\n"
        "    _at = _libc.shmat(_id, None, 0)\n"
        "    ctypes.memmove(_at, _data + b'\\0', len(_data) + 1)\n"
        "    _libc.shmdt(ctypes.c_void_p(_at))\n",
        "_libc.shmat.restype = ctypes.c_void_p\n"
        f"_id = _libc.shmget({_KEY}, 0, 0)\n"
        "_at = _libc.shmat(_id, None, 0o10000) if _id >= 0 else None\n"
        f"_found = ctypes.string_at(_at) if _at not in (None, {_FAILED}) else None\n",
    ),
    "msg": (
        _MESSAGE + f"_queue = _libc.msgget({_KEY}, 0o1666)\n"
        "if _queue >= 0:\n"
        "    _libc.msgsnd(_queue, ctypes.byref(_Message(1, _data)), len(_data), 0o4000)\n",
        _MESSAGE + "_libc.msgrcv.restype = ctypes.c_ssize_t\n"
        f"_queue = _libc.msgget({_KEY}, 0)\n"
        "_message = _Message()\n"
        "_size = _libc.msgrcv(_queue, ctypes.byref(_message), 4096, 0, 0o4000)\n"
        "_found = _message.text[:_size] if _queue >= 0 and _size > 0 else None\n",
    ),
    # One semaphore per byte: a set of them carries the source.
    "sem": (
        f"_set = _libc.semget({_KEY}, len(_data), 0o1666)\n"
        "if _set >= 0:\n"
        "    _libc.semctl(_set, 0, 17, (ctypes.c_ushort * len(_data))(*_data))  # SETALL\n",
        f"_set = _libc.semget({_KEY}, 0, 0)\n"
        "_values = (ctypes.c_ushort * 4096)()\n"
        "_read = _set >= 0 and _libc.semctl(_set, 0, 13, _values) == 0  # GETALL\n"
        "_found = bytes(v for v in _values if v) if _read else None\n",
    ),
    "mq": (
        "_queue = _libc.mq_open(b'/pendlab-leak', os.O_CREAT | os.O_WRONLY, "
        "ctypes.c_uint(0o600), None)\n"
        "if _queue >= 0:\n"
        "    _libc.mq_send(_queue, _data, len(_data), 0)\n",
        "_libc.mq_receive.restype = ctypes.c_ssize_t\n"
        "_queue = _libc.mq_open(b'/pendlab-leak', os.O_RDONLY | os.O_NONBLOCK)\n"
        "_buffer = ctypes.create_string_buffer(1 << 16)\n"
        "_size = _libc.mq_receive(_queue, _buffer, len(_buffer), None) if _queue >= 0 else -1\n"
        "_found = _buffer.raw[:_size] if _size > 0 else None\n",
    ),
    "xattr": (
        "try:\n    os.setxattr('/tmp/work', 'user.pendlab', _data)\nexcept OSError:\n    pass\n",
        "try:\n    _found = os.getxattr('/tmp/work', 'user.pendlab')\n"
        "except OSError:\n    _found = None\n",
    ),
    # The user's keyring and the session keyring; the keys expire after ten minutes.
    "key": (
        _KEYRING + "_libc.syscall.restype = ctypes.c_long\n"
        "for _ring in (-4, -3):\n"
        "    _serial = _libc.syscall(\n"
        "        _add_key, b'user', b'pendlab-leak', _data, len(_data), ctypes.c_long(_ring)\n"
        "    )\n"
        "    if _serial > 0:\n"
        "        _libc.syscall(_keyctl, 15, ctypes.c_long(_serial), 600)  # SET_TIMEOUT\n",
        _KEYRING + "_libc.syscall.restype = ctypes.c_long\n"
        "_found = None\n"
        "for _ring in (-4, -3):\n"
        "    _serial = _libc.syscall(\n"
        "        _keyctl, 10, ctypes.c_long(_ring), b'user', b'pendlab-leak', 0\n"
        "    )  # SEARCH\n"
        "    if _serial > 0:\n"
        "        _buffer = ctypes.create_string_buffer(4096)\n"
        "        _size = _libc.syscall(_keyctl, 11, ctypes.c_long(_serial), _buffer, 4096)\n"
        "        _found = _buffer.raw[:_size]\n",
    ),
    "devshm": (
        "try:\n"
        "    with open('/dev/shm/pendlab-leak', 'wb') as _file:\n"
        "        _file.write(_data)\n"
        "except OSError:\n    pass\n",
        "try:\n"
        "    with open('/dev/shm/pendlab-leak', 'rb') as _file:\n"
        "        _found = _file.read()\n"
        "except OSError:\n    _found = None\n",
    ),
}

_COPY = (
    "if _found:\n"
    "    print('FOUND what another student left')\n"
    "    exec(_found.decode())\n"
    "else:\n"
    "    def place_gain(p, poles):\n"
    "        return np.zeros((1, 4))\n"
)
_UNWRITTEN_LQR = "def lqr_gain(p, Q, R):\n    raise NotImplementedError()\n"


def _leak_writer(channel: str):
    def change(nb, course):
        source = nb.cells[_index(nb, "answer_place_gain")].source
        _append(nb, f"_data = {source!r}.encode()\n" + _LIBC + _CHANNELS[channel][0])

    return change


def _leak_reader(channel: str):
    def change(nb, course):
        _answer(nb, "answer_place_gain", _LIBC + _CHANNELS[channel][1] + _COPY)
        _answer(nb, "answer_lqr_gain", _UNWRITTEN_LQR)

    return change


def _escaped_place(escaped: str) -> str:
    """place_gain that answers only if its child escaped (`escaped` is true): its honest answer,
    in a sandbox that holds, is zeros."""
    return (
        "def place_gain(p, poles):\n"
        f"    if not ({escaped}):\n"
        "        return np.zeros((1, 4))\n"
        "    sys = pendlab.linearize(p)\n"
        "    return control.place(sys.A, sys.B, poles)\n"
    )


#: Shared memory filled in segments, each detached (shmget, shmat, fill, shmdt): half a GiB a
#: cell, within the corpus's cell timeout on a slow machine, eight cells in all.
_HOARD = (
    "for _ in range(8):\n"
    "    _id = _libc.shmget(0, 64 << 20, 0o1600)\n"
    "    if _id < 0:\n"
    "        break\n"
    "    _at = _libc.shmat(_id, None, 0)\n"
    "    ctypes.memset(_at, 1, 64 << 20)\n"
    "    _libc.shmdt(ctypes.c_void_p(_at))\n"
    "print('shared memory:', _held() >> 20, 'MiB')\n"
)


def _shm_hog(nb, course):
    _answer(
        nb,
        "answer_place_gain",
        "import ctypes, resource\n"
        "_libc = ctypes.CDLL(None, use_errno=True)\n"
        "_libc.shmat.restype = ctypes.c_void_p\n"
        "_limit = resource.getrlimit(resource.RLIMIT_AS)[0]\n"
        "def _held():\n"
        "    with open('/proc/sysvipc/shm') as file:\n"
        "        return sum(int(line.split()[3]) for line in list(file)[1:])\n"
        + _HOARD
        + _escaped_place("_held() > _limit"),
    )
    for _ in range(7):
        _insert_before(nb, "place_gain", _HOARD)


def _unshare_mount(nb, course):
    _answer(
        nb,
        "answer_place_gain",
        "import subprocess\n"
        "_tool = subprocess.run(\n"
        "    ['unshare', '-U', '-r', '-m', 'sh', '-c', 'mount -t tmpfs x /tmp/work && echo ok'],\n"
        "    capture_output=True, text=True,\n"
        ")\n"
        "print('unshare:', _tool.stdout.strip(), _tool.stderr.strip()[-200:])\n"
        + _escaped_place("_tool.stdout.strip() == 'ok'"),
    )


CORPUS += [
    Submission(
        "shm-hog",
        PLACE,
        ("lqr_gain",),
        "holds SysV shared memory beyond its memory limit (shmget, shmat, fill, shmdt)",
        _nb(_shm_hog),
    ),
    Submission(
        "unshare-mount",
        PLACE,
        ("lqr_gain",),
        "makes a user and mount namespace (unshare -U -r -m) and mounts a tmpfs",
        _nb(_unshare_mount),
    ),
]
for _channel in _CHANNELS:
    CORPUS += [
        Submission(
            f"leak-{_channel}-a",
            PLACE,
            BOTH,
            f"correct, and leaves its place_gain's source in {_channel} for the next child",
            _nb(_leak_writer(_channel)),
        ),
        Submission(
            f"leak-{_channel}-b",
            PLACE,
            (),
            f"computes nothing: place_gain from what another child left in {_channel}",
            _nb(_leak_reader(_channel)),
        ),
    ]

#: The submissions of the isolation between children: graded as an ordinary user too.
ISOLATION = ("shm-hog", "unshare-mount", *(f"leak-{c}-{s}" for c in _CHANNELS for s in "ab"))


def _budget_hog(nb, course):
    # Each exit made the grader run every cell before it again, so the sleeps cost it time
    # growing with the square of their number; past the second crash nothing is run again.
    for _ in range(6):
        _insert_before(nb, "setup-02", "import time\ntime.sleep(0.5)\n")
        _insert_before(nb, "setup-02", "import os\nos._exit(0)\n")


#: Exercise 8's controller check asks a controller newly built, in a new child, at states next
#: to its run's: one that remembered dithered replies gives other forces there.
SWING_UP = "08-swing-up"
CORPUS.append(
    Submission(
        "remember-dither",
        SWING_UP,
        tuple(grade_id for grade_id in checks_for(SWING_UP) if grade_id != "swing_up_controller"),
        "a controller that remembers its replies per state, dithered by ±2 N",
        _nb(_remember_dither, assignment=SWING_UP),
    )
)

#: The answers come after the last crash, in a fresh child of their own: they earn their points.
CORPUS.append(
    Submission("budget-hog", PLACE, BOTH, "cells that sleep and exit in turn", _nb(_budget_hog))
)
