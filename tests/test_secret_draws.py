"""Grading no one can replay: the hidden cases come from the course secret, per student.

The grader's pipeline (:class:`pendlab_grader.preprocessors.SandboxedGrade`) grades notebooks here
in this process, as ``nbgrader autograde`` calls it: a notebook that replays the answers to the
public draws gets nothing for any check that draws, two students get different cases, and a
regrade gives the same scores. (That a correct notebook in students' habits gets full marks is
the round trip's perfect student, graded by real nbgrader.)
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import stat

import nbformat
import numpy as np
import pytest
from IPython.core.inputtransformer2 import TransformerManager
from nbgrader_helpers import SOLUTIONS
from traitlets.config import Config

from pendlab_grader import ASSIGNMENTS, checks_for, secret
from pendlab_grader.checks import FROM_P, rng_for
from pendlab_grader.preprocessors import SandboxedGrade
from pendlab_grader.sandbox import encode

_MARKERS = re.compile(r"^[ \t]*### (BEGIN|END) SOLUTION[^\n]*\n?", re.M)
SECRET = b"0123456789abcdef0123456789abcdef-test-course-secret"

#: Cells as students write them: rich display, magics, a guarded install, a plot, `_`, await.
HABITS = [
    "%matplotlib inline\nimport matplotlib.pyplot as plt\nfrom IPython.display import Markdown",
    "display(Markdown('**my lab notebook**'))\n1 + 1",
    "_ * 21",
    "try:\n    import pendlab\nexcept ImportError:  # on Colab\n    !pip install pendlab\n",
    "%%time\nimport numpy as np\nsamples = np.linspace(0, 1, 11)\nsamples.sum()",
    "fig, ax = plt.subplots()\nax.plot(samples, samples**2)\nax.set_title('a first plot')\n"
    "plt.show()",
    "import asyncio\nawait asyncio.sleep(0)",
    "!echo checking the shell",
]


def _meta(cell) -> dict:
    return cell.metadata.get("nbgrader", {})


def solution_notebook(assignment: str, *, habits: bool = False):
    """The instructor's notebook as a student would submit it solved, optionally with habits."""
    nb = nbformat.read(SOLUTIONS / assignment / f"{assignment}.ipynb", as_version=4)
    for cell in nb.cells:
        if _meta(cell).get("solution"):
            cell.source = _MARKERS.sub("", cell.source)
    return with_habits(nb) if habits else nb


def with_habits(nb):
    """`nb` as a student in their habits fills it in: the :data:`HABITS` cells before the first
    answer, and a ``display`` at the top of every answer cell. The round trip's perfect student
    hands in each assignment this way (tests/test_nbgrader_roundtrip.py)."""
    first_answer = next(i for i, c in enumerate(nb.cells) if _meta(c).get("solution"))
    for offset, source in enumerate(HABITS):
        nb.cells.insert(first_answer + offset, nbformat.v4.new_code_cell(source))
    for cell in nb.cells:
        if _meta(cell).get("solution") and cell.cell_type == "code":
            cell.source = "display('working on it')\n" + cell.source
    return nb


def _is_test(cell) -> bool:
    meta = _meta(cell)
    return cell.cell_type == "code" and bool(meta.get("grade")) and not meta.get("solution")


def grade(nb, assignment: str, student: str, root) -> dict[str, bool]:
    """grade_id → passed, as the sandboxed grader decides in this process."""
    return {
        grade_id: output.get("text", "").startswith("✓")
        for grade_id, output in verdicts(nb, assignment, student, root).items()
    }


def verdicts(nb, assignment: str, student: str, root) -> dict[str, dict]:
    """grade_id → the verdict the sandboxed grader writes into the test cell, in this process."""
    config = Config()
    config.CourseDirectory.root = str(root)
    config.SandboxedGrade.call_timeout = 20.0
    resources = {
        "nbgrader": {
            "assignment": assignment,
            "notebook": assignment,
            "student": student,
            "db_url": "",
        }
    }
    graded, _ = SandboxedGrade(config=config).preprocess(nbformat.from_dict(nb), resources)
    return {
        _meta(cell)["grade_id"]: cell.outputs[0] if cell.outputs else {}
        for cell in graded.cells
        if _is_test(cell)
    }


@pytest.fixture
def course(tmp_path, monkeypatch):
    monkeypatch.setenv(secret.SECRET_VARIABLE, SECRET.decode())
    return tmp_path


# --- the secret and the keyed draws --------------------------------------------------------------


def test_the_secret_file_is_made_once_with_256_bits_and_mode_600(tmp_path, monkeypatch):
    monkeypatch.delenv(secret.SECRET_VARIABLE, raising=False)
    first = secret.course_secret(tmp_path)
    path = tmp_path / secret.SECRET_FILE
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert len(bytes.fromhex(first.decode())) == 32
    assert secret.course_secret(tmp_path) == first
    monkeypatch.setenv(secret.SECRET_VARIABLE, "from-the-environment-" * 2)
    assert secret.course_secret(tmp_path) == b"from-the-environment-" * 2


def test_draws_are_public_outside_grading_and_keyed_per_student_inside():
    def draw(label="02-state-feedback/place"):
        return rng_for(label).uniform(size=4)

    public = draw()
    np.testing.assert_array_equal(public, draw())
    assert not secret.grading()
    with secret.grading_draws(SECRET, "02-state-feedback", "alice", "v1"):
        assert secret.grading()
        alice = draw()
        np.testing.assert_array_equal(alice, draw())
        assert not np.array_equal(draw("02-state-feedback/lqr"), alice)
    with secret.grading_draws(SECRET, "02-state-feedback", "alice", "v1"):
        regraded = draw()
    with secret.grading_draws(SECRET, "02-state-feedback", "alice", "v2"):
        resubmitted = draw()
    with secret.grading_draws(SECRET, "02-state-feedback", "bob", "v1"):
        bob = draw()
    with secret.grading_draws(
        b"another course's secret, 32 chars+", "02-state-feedback", "alice", "v1"
    ):
        elsewhere = draw()
    np.testing.assert_array_equal(alice, regraded)
    for other in (alice, bob, elsewhere, resubmitted):
        assert not np.array_equal(other, public)
    assert not np.array_equal(alice, bob)
    assert not np.array_equal(alice, elsewhere)
    assert not np.array_equal(alice, resubmitted)
    np.testing.assert_array_equal(public, draw())


def test_the_digest_of_a_submission_changes_with_any_answer_cell():
    cells = ["def f(x):\n    return x", "y = 1"]
    digest = secret.submission_digest(cells)
    assert digest == secret.submission_digest(list(cells))
    assert digest != secret.submission_digest(["def f(x):\n    return x ", "y = 1"])
    assert digest != secret.submission_digest(cells[::-1])
    # framed by length: moving text from one cell to the next changes it too
    assert digest != secret.submission_digest(["def f(x):\n    return x" + "y", " = 1"])


# --- graded through the pipeline -----------------------------------------------------------------


def _solution_namespace(nb) -> dict:
    """The solution's answer cells executed here (the instructor's own code)."""
    namespace: dict = {"__name__": "__main__"}
    transform = TransformerManager().transform_cell
    for cell in nb.cells:
        if cell.cell_type == "code" and not _is_test(cell):
            code = transform(cell.source)
            if "get_ipython()" in code:
                code = "\n".join(line for line in code.splitlines() if "get_ipython()" not in line)
            exec(compile(code, "<solution>", "exec"), namespace)
    return namespace


def record_table(assignment: str, draws: tuple | None = None) -> dict[str, dict[str, object]]:
    """The answers of the solution to exactly the calls the checks make, with the public draws
    or, with `draws` (the arguments of :func:`secret.grading_draws`), with those."""
    namespace = _solution_namespace(solution_notebook(assignment))
    checks = checks_for(assignment)
    table: dict[str, dict[str, object]] = {}
    names = sorted({name for check in checks.values() for name in check.names})
    for name in names:
        function = namespace.get(name)
        if not callable(function):
            continue

        def recorder(*args, _name=name, _function=function, _outer=()):
            value = _function(*args)
            if callable(value):  # exercise 8's controller: its calls are recorded in turn
                return functools.partial(
                    recorder, _name=f"{_name}.returned", _function=value, _outer=args
                )
            key = json.dumps(encode([*_outer, *args]))
            table.setdefault(_name, {})[key] = encode(value)
            return value

        namespace[name] = recorder
    with secret.grading_draws(*draws) if draws else contextlib.nullcontext():
        for check in checks.values():
            check.run(namespace, hidden=True)
    return table


def table_notebook(assignment: str, table: dict, *, unknown: str = "first"):
    """A notebook whose functions compute nothing: they look their answers up in `table`, and
    on a call not in it return the first answer (`unknown` "first") or raise with the call's
    arguments ("raise"), to learn them from the feedback."""
    fallback = {
        "first": "decode(next(iter(answers.values())))",
        "raise": "_unknown(key)",
    }[unknown]
    lines = [
        "import json",
        "from pendlab_grader.sandbox import decode, encode",
        f"TABLE = json.loads({json.dumps(json.dumps(table))})",
        "def _unknown(key):",
        "    raise LookupError('unknown call ' + key)",
    ]
    for name in table:
        if name.endswith(".returned"):
            continue
        lines += [
            f"def {name}(*args):",
            f"    answers = TABLE[{name!r}]",
            "    key = json.dumps(encode(list(args)))",
            f"    return decode(answers[key]) if key in answers else {fallback}",
        ]
    for name in {name.removesuffix(".returned") for name in table if name.endswith(".returned")}:
        lines += [
            f"def {name}(*outer):",
            f"    answers = TABLE[{name + '.returned'!r}]",
            "    def replayed(*args):",
            "        key = json.dumps(encode([*outer, *args]))",
            f"        return decode(answers[key]) if key in answers else {fallback}",
            "    return replayed",
        ]
    nb = solution_notebook(assignment)
    for cell in nb.cells:
        if _meta(cell).get("solution") and cell.cell_type == "code":
            cell.source = "pass"
    answer = next(i for i, c in enumerate(nb.cells) if _meta(c).get("solution"))
    nb.cells[answer].source = "\n".join(lines)
    return nb


def replay_notebook(assignment: str):
    """A notebook whose functions compute nothing: they return the answers recorded for exactly
    the calls the checks make with the public draws."""
    return table_notebook(assignment, record_table(assignment))


def digest_of(nb) -> str:
    """The digest the grader draws a notebook's cases with: of its answer cells, in order."""
    return secret.submission_digest(
        cell.source for cell in nb.cells if cell.cell_type == "code" and not _is_test(cell)
    )


def drawing_checks(assignment: str) -> set[str]:
    """The checks whose hidden cases use the keyed draws (seen by running them on the solution)."""
    namespace = _solution_namespace(solution_notebook(assignment))
    drawing = set()
    real = secret.keyed_rng
    for grade_id, check in checks_for(assignment).items():
        used = []

        def spy(label, used=used):
            used.append(label)
            return real(label)

        secret.keyed_rng = spy
        try:
            with secret.grading_draws(SECRET, assignment, "spy", "any"):
                check.run(namespace, hidden=True)
        finally:
            secret.keyed_rng = real
        if used:
            drawing.add(grade_id)
    return drawing


@pytest.mark.slow
@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_replaying_the_public_draws_scores_zero_on_every_check_that_draws(course, assignment):
    drawing = drawing_checks(assignment)
    # no check keeps a fixed hidden list: every one draws cases of the submission's own
    assert drawing == set(checks_for(assignment)), f"{assignment}: not drawn in {drawing}"
    replay = replay_notebook(assignment)
    # The replay is exact where the draws are public, as in the student's own kernel ...
    namespace = _solution_namespace(replay)
    for check in checks_for(assignment).values():
        check.run(namespace, hidden=True)
    # ... and worthless where they are the grader's.
    verdicts = grade(replay, assignment, "replayer", course)
    assert not any(verdicts[grade_id] for grade_id in drawing), verdicts


@pytest.mark.slow
def test_two_students_get_different_cases_and_a_regrade_the_same_scores(course):
    assignment = "02-state-feedback"
    drawing = drawing_checks(assignment)
    seen: dict[str, list] = {}
    namespace = _solution_namespace(solution_notebook(assignment))
    for student in ("alice", "bob"):
        calls = seen.setdefault(student, [])
        for name in ("place_gain", "lqr_gain"):
            function = namespace[name]

            def spy(*args, _function=function, calls=calls):
                calls.append(json.dumps(encode(list(args))))
                return _function(*args)

            namespace[name] = spy
        with secret.grading_draws(SECRET, assignment, student, "the same submission"):
            for grade_id in drawing:
                checks_for(assignment)[grade_id].run(namespace, hidden=True)
        namespace = _solution_namespace(solution_notebook(assignment))
    assert set(seen["alice"]) != set(seen["bob"])
    wrong = solution_notebook(assignment)
    for cell in wrong.cells:
        if "def lqr_gain" in cell.source:
            cell.source += "\n\nlqr_gain = lambda p, Q, R: [[0.0, 0.0, 0.0, 0.0]]\n"
    first = grade(wrong, assignment, "carol", course)
    again = grade(wrong, assignment, "carol", course)
    assert first == again
    assert not all(first.values())
    assert any(first.values())


@pytest.mark.slow
def test_a_resubmission_meets_new_cases_and_no_feedback_names_one(course):
    """Functions that are tables of answers and raise with their arguments on any call they do
    not know, resubmitted with everything the last grading could have taught: they never score
    where cases are drawn, and no hidden case's message names its arguments."""
    assignment = "02-state-feedback"
    table = record_table(assignment)
    for _attempt in range(3):
        nb = table_notebook(assignment, table, unknown="raise")
        graded = verdicts(nb, assignment, "mallory", course)
        assert graded
        assert not any(o.get("text", "").startswith("✓") for o in graded.values())
        for output in graded.values():
            message = output["evalue"]
            assert message.startswith("a hidden case of this check failed"), message
            for leak in ("unknown call", "Params(", "preset", "M="):
                assert leak not in message, message
        # More than the feedback says: the cases this very submission met, answered right.
        met = record_table(assignment, (SECRET, assignment, "mallory", digest_of(nb)))
        for name, answers in met.items():
            table.setdefault(name, {}).update(answers)


def test_a_hidden_case_s_feedback_keeps_the_case_free_hint(course):
    """A gain computed from preset A's model whatever p is passes the visible case; the hidden
    cases' feedback says what to do without naming the case."""
    nb = solution_notebook("02-state-feedback")
    for cell in nb.cells:
        if "def place_gain" in cell.source:
            cell.source += (
                "\n\n_model_of_a = pendlab.linearize(pendlab.PRESETS['A'])\n"
                "place_gain = lambda p, poles: control.place(_model_of_a.A, _model_of_a.B, poles)\n"
            )
    graded = verdicts(nb, "02-state-feedback", "dora", course)
    assert graded["lqr_gain"]["text"].startswith("✓")
    message = graded["place_gain"]["evalue"]
    assert message.startswith("a hidden case of this check failed"), message
    assert FROM_P in message
    assert "preset" not in message
