"""The students' self-checks (:mod:`pendlab.selfcheck`), which hold no answer.

Every solution's answers pass every self-check and every blank release fails where the student
writes; the typical mistakes of the round trip fail their own self-check, with the checks'
messages, and where a function calls a graded function that fails, its self-check names that
one to fix first. The public cases the self-checks compare with are what the grader records
now, and the course package imports nothing of the grader.

The answers are the answer cells of ``solutions/`` (or of ``exercises/``) executed into one
namespace, as a notebook holds them (``notebook_answers.py``).
"""

from __future__ import annotations

import ast
import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
import swing_up_answers
from graded_course import MISTAKES
from nbgrader_helpers import ROOT
from notebook_answers import answers, outcome

import pendlab
from pendlab.selfcheck import CheckFailed, records, run_check
from pendlab.selfcheck import reading as course_readers
from pendlab.selfcheck.runner import HIDDEN_NOTICE
from pendlab_grader import ASSIGNMENTS, public_cases
from pendlab_grader import CheckFailed as GraderCheckFailed
from pendlab_grader import checks as grader_readers

CHECKS = [(a, check["grade_id"]) for a in ASSIGNMENTS for check in records.load(a)["checks"]]


def description(assignment: str, grade_id: str) -> str:
    (check,) = [c for c in records.load(assignment)["checks"] if c["grade_id"] == grade_id]
    return check["description"]


# -- solutions pass, blanks are not written yet ------------------------------------------------


@pytest.mark.parametrize(("assignment", "grade_id"), CHECKS)
def test_a_solution_passes_every_self_check(assignment, grade_id):
    namespace = answers(assignment)
    passed = f"✓ {description(assignment, grade_id)}\n"
    assert outcome(assignment, grade_id, namespace) == passed
    # The source notebook's hidden line: the public cases again, and a sentence on the hidden.
    assert outcome(assignment, grade_id, namespace, hidden=True) == passed + HIDDEN_NOTICE + "\n"


@pytest.mark.parametrize(("assignment", "grade_id"), CHECKS)
def test_a_blank_release_is_not_written_yet(assignment, grade_id):
    said = outcome(assignment, grade_id, answers(assignment, blank=True))
    assert re.fullmatch(
        r"CheckFailed: `\w+` is not written yet: replace `raise NotImplementedError\(\)` in its "
        r"answer cell with your code, then run that cell",
        said,
    ), said


# -- the typical mistakes ----------------------------------------------------------------------

#: Mistakes of the round trip that the public cases cannot show, and why: the grader's hidden
#: cases find them.
ONLY_HIDDEN = {
    # The public case asks for Q = I, R = 1: the weights this lqr_gain uses whatever it is given.
    "wrong-weights",
    # Gains copied for preset A: the public cases are preset A's.
    "preset-a-numbers",
}


def _blamed(message: str) -> str | None:
    found = re.match(r"CheckFailed: fix `(\w+)` first: its own self-check fails \(", message)
    return found and found[1]


#: The round trip's students, those who build the loops from python-control blocks marked slow:
#: ``input_output_response`` takes seconds for exercise 4's bisection.
STUDENTS = [
    pytest.param(student, marks=pytest.mark.slow) if student.startswith("blocks-") else student
    for student in sorted(MISTAKES)
]


@pytest.mark.parametrize("student", STUDENTS)
def test_a_typical_mistake_fails_its_own_self_check_and_is_named_first_elsewhere(student):
    assignment, replace, failing = MISTAKES[student]
    namespace = answers(assignment, replace=replace)
    checks = {c["grade_id"]: c for c in records.load(assignment)["checks"]}
    wrong = set() if student in ONLY_HIDDEN else set(failing)
    wrong_functions = {name for grade_id in wrong for name in checks[grade_id]["names"]}
    for grade_id, check in checks.items():
        said = outcome(assignment, grade_id, namespace)
        if grade_id in wrong:
            assert said.startswith("CheckFailed: "), (grade_id, said)
            assert _blamed(said) is None, (grade_id, said)
        elif said.startswith("CheckFailed: "):
            # Another check fails only by naming the mistaken function as the one to fix first.
            assert _blamed(said) in wrong_functions, (grade_id, said)
        else:
            assert said == f"✓ {check['description']}\n", (grade_id, said)


@pytest.mark.parametrize("mistake", sorted(swing_up_answers.MISTAKES))
def test_exercise_8s_mistakes_are_named_as_its_checks_name_them(mistake):
    edit, grade_id, match = swing_up_answers.MISTAKES[mistake]
    said = outcome("08-swing-up", grade_id, answers("08-swing-up", edit=edit))
    assert re.search(match, said), said


#: Edits of a solution's answer cell, the check they fail and what its message must say: the
#: checks' hints, for the public cases.
MESSAGES = [
    ("01-nonlinear-model", "invpend", ("- 4 * p.b * v", ""), "it agrees without friction"),
    (
        "01-nonlinear-model",
        "simulate_open_loop",
        ("rtol=1e-8,\n        atol=1e-8,\n", ""),
        "integrator is too coarse",
    ),
    (
        "01-nonlinear-model",
        "simulate_open_loop",
        ("return solution.y\n", "return solution.y.T\n"),
        "did you transpose",
    ),
    (
        "01-nonlinear-model",
        "simulate_open_loop",
        ("return solution.y\n", "return solution\n"),
        r"solve_ivp result; return its array `\.y`",
    ),
    ("02-state-feedback", "lqr_gain", ("return K\n", "return -K\n"), r"u = \+Kx"),
    (
        "02-state-feedback",
        "place_gain",
        ("return control.place(sys.A, sys.B, poles)", "return np.zeros((1, 4))"),
        "poles of the open loop",
    ),
    (
        "02-state-feedback",
        "lqr_gain",
        ("    return K\n", "    return control.lqr(sys.A, sys.B, Q, R)\n"),
        r"whole result \(K, S, E\)",
    ),
    (
        "03-feedback-on-nonlinear",
        "simulate_feedback",
        (
            "return pendlab.dynamics(x, u, p)",
            "sys = pendlab.linearize(p)\n        return sys.A @ x + sys.B[:, 0] * u",
        ),
        "is the linearised closed loop",
    ),
    (
        "03-feedback-on-nonlinear",
        "gains_on_nonlinear",
        ("return control.place(sys.A, sys.B, poles)", "return -control.place(sys.A, sys.B, poles)"),
        "K from place_gain does not stabilise the linearised model of preset A — −K would",
    ),
    (
        "03-feedback-on-nonlinear",
        "catching_gain",
        (
            "return lqr_gain(p, np.diag([1.0, 1.0, 1.0, 1000.0]), 1.0)",
            "return place_gain(p, [-1, -2, -3, -4])",
        ),
        "preset A from φ0 = 1.1 rad: the rod falls",
    ),
    (
        "03-feedback-on-nonlinear",
        "catching_gain",
        (
            "return lqr_gain(p, np.diag([1.0, 1.0, 1.0, 1000.0]), 1.0)",
            "return lqr_gain(p, np.eye(4), 1.0)",
        ),
        "preset A from φ0 = 1.1 rad: the rod falls",
    ),
    (
        "04-saturation",
        "simulate_saturated",
        ("t_eval=t, rtol=1e-8, atol=1e-10, events=falls)", "t_eval=t, rtol=1e-8, atol=1e-10)"),
        "the rod falls for preset A, the place gain and u_max = 2 N, but your run goes on to the "
        "end of t",
    ),
    (
        "04-saturation",
        "simulate_saturated",
        ("return np.pi / 2 - abs(x[2])", "return 1.0 - abs(x[2])"),
        "does not stop where the rod falls",
    ),
    (
        "04-saturation",
        "simulate_saturated",
        ("return np.clip(-(K @ x), -u_max, u_max)", "return -(K @ x)"),
        "the applied force exceeds u_max",
    ),
    (
        "04-saturation",
        "largest_angle",
        ("while high - low > 1e-3:", "while high - low > 0.2:"),
        "still catches the rod from angles larger than yours",
    ),
    (
        "05-observer",
        "observability_matrix",
        (
            "return control.obsv(sys.A, sys.C)",
            "O = control.obsv(sys.A, sys.C)\n    return np.vstack([O[2:4], O[0:2], O[4:]])",
        ),
        "rows 1–2 should be C but are CA — stack the blocks in the order C, CA, CA², CA³",
    ),
    (
        "05-observer",
        "observability_matrix",
        ("return control.obsv(sys.A, sys.C)", "return control.obsv(sys.A, sys.C).T"),
        r"shape \(4, 8\); expected \(8, 4\) — did you transpose",
    ),
    (
        "05-observer",
        "observer_gain",
        (
            "return control.place(sys.A.T, sys.C.T, poles).T",
            "return -control.place(sys.A.T, sys.C.T, poles).T",
        ),
        r"those of A \+ LC",
    ),
    (
        "05-observer",
        "observer_poles",
        ("return [3 * fastest - k for k in range(4)]", "return [-5.0, -6.0, -7.0, -0.5]"),
        r"your poles \[-5, -6, -7, -0.5\] for the controller poles \[-1, -2, -3, -4\]",
    ),
    (
        "05-observer",
        "observer_poles",
        ("return [3 * fastest - k for k in range(4)]", "return [1.0] * 4"),
        "some observer poles are not stable",
    ),
    (
        "06-output-feedback",
        "output_feedback_gains",
        ("[-5.0, -6.0, -7.0, -8.0]", "[-0.5, -0.6, -0.7, -0.8]"),
        "observer is slower than the controller for preset A: every observer pole lies to the "
        "left of every controller pole",
    ),
    (
        "06-output-feedback",
        "kalman_gain",
        (
            "control.lqe(sys.A, sys.B, sys.C, QN, RN)",
            "control.lqe(sys.A, sys.B, sys.C, QN * 100, RN)",
        ),
        "not the steady-state Kalman gain",
    ),
    (
        "07-sampled-control",
        "discretize",
        ("return sampled.A, sampled.B", "return np.eye(4) + pendlab.linearize(p).A * T, sampled.B"),
        "I \\+ A T, Euler's approximation",
    ),
    (
        "07-sampled-control",
        "discretize",
        ("return sampled.A, sampled.B", "return sampled"),
        r"return its two matrices, \(sampled\.A, sampled\.B\)",
    ),
    (
        "07-sampled-control",
        "simulate_sampled",
        ("u = -(K @ X[-1]).item()", "u = (K @ X[-1]).item()"),
        r"the rod falls in your sampled loop .* check the sign",
    ),
    (
        "07-sampled-control",
        "largest_sample_period",
        ("    return low\n", "    return high + 0.3\n"),
        "does not catch the rod at your T",
    ),
    (
        "08-swing-up",
        "rod_energy",
        ("(2.0 / 3.0) * p.m * p.l**2 * omega**2", "0.5 * p.m * p.l**2 * omega**2"),
        r"J = \(4/3\) m l².*: yours -?[\d.]+, expected",
    ),
    (
        "08-swing-up",
        "pumping_acceleration",
        ("return 0.5 * p.g * min(max(", "return 5.0 * p.g * min(max("),
        "more than g",
    ),
    (
        "08-swing-up",
        "swing_up_force",
        ("- w_c**2 * x[0] - 2.0 * w_c * x[1]", "+ w_c**2 * x[0] + 2.0 * w_c * x[1]"),
        "push the cart away",
    ),
    (
        "08-swing-up",
        "swing_up_force",
        ("return min(max((a - free) / per_newton, -u_max), u_max)", "return (p.M + p.m) * a"),
        r"\(M \+ m\) a is not the force",
    ),
    ("08-swing-up", "balancing_gain", ("    return K\n", "    return -K\n"), "negate K"),
    (
        "08-swing-up",
        "in_balancing_region",
        ("return bool(abs(x[2]) < 0.5 and", "return 0.5 * bool(abs(x[2]) < 0.5 and"),
        "True or False; got 0.5",
    ),
    (
        "08-swing-up",
        "swing_up_controller",
        ("        return swing_up_force(x, p, u_max)\n", "        return 50.0\n"),
        "asked for up to 50 N; the grader clipped it to ±20 N",
    ),
    (
        "08-swing-up",
        "swing_up_controller",
        ("    return controller\n", "    return 3.0\n"),
        "should return a function controller",
    ),
    (
        "08-swing-up",
        "swing_up_controller",
        ("        return swing_up_force(x, p, u_max)\n", "        return 1 / 0\n"),
        r"your controller failed for preset A, u_max = 20 N: ZeroDivisionError at t = 0 s, "
        r"x = \(0, 0, 3.142, 0\): division by zero",
    ),
]


@pytest.mark.parametrize(("assignment", "grade_id", "edit", "match"), MESSAGES)
def test_a_mistake_is_told_what_the_check_tells_it(assignment, grade_id, edit, match):
    said = outcome(assignment, grade_id, answers(assignment, edit=edit))
    assert said.startswith("CheckFailed: "), said
    assert re.search(match, said), said


# -- a graded function that another calls ------------------------------------------------------


def test_a_failing_function_that_another_calls_is_named_first_with_its_message():
    namespace = answers("04-saturation", replace=MISTAKES["saturates-after-the-plant"][1])
    own = outcome("04-saturation", "simulate_saturated", namespace)
    assert outcome("04-saturation", "largest_angle", namespace) == (
        "CheckFailed: fix `simulate_saturated` first: its own self-check fails "
        f"({own.removeprefix('CheckFailed: ')})"
    )


def test_the_first_of_a_chain_of_calls_that_fails_is_named():
    # swing_up_controller → swing_up_force → pumping_acceleration → rod_energy
    edit = ("p.m * p.g * p.l * math.cos(phi)", "-p.m * p.g * p.l * math.cos(phi)")
    namespace = answers("08-swing-up", edit=edit)
    for grade_id in ("pumping_acceleration", "swing_up_force", "swing_up_controller"):
        said = outcome("08-swing-up", grade_id, namespace)
        assert said.startswith("CheckFailed: fix `rod_energy` first: its own self-check fails (")
        assert "the potential energy has the wrong sign" in said


def test_a_graded_function_that_is_not_defined_is_named_first():
    namespace = answers("01-nonlinear-model")
    del namespace["invpend"]
    said = outcome("01-nonlinear-model", "simulate_open_loop", namespace)
    assert said.startswith(
        "CheckFailed: fix `invpend` first: its own self-check fails (your notebook does not "
        "define `invpend`"
    )


def test_a_broken_function_that_is_not_called_is_not_blamed():
    broken = (
        "return control.lqr(sys.A, sys.B, Q, R)[0]",
        "return -control.lqr(sys.A, sys.B, Q, R)[0]",
    )
    namespace = answers("03-feedback-on-nonlinear", edit=broken)
    # The solution's catching_gain calls lqr_gain: fix that one first.
    assert _blamed(outcome("03-feedback-on-nonlinear", "catching_gain", namespace)) == "lqr_gain"
    # One that designs its own gain is judged on its own.
    exec(
        "def catching_gain(p):\n"
        "    sys = pendlab.linearize(p)\n"
        "    return control.lqr(sys.A, sys.B, np.diag([1.0, 1.0, 1.0, 1000.0]), 1.0)[0]\n",
        namespace,
    )
    assert outcome("03-feedback-on-nonlinear", "catching_gain", namespace).startswith("✓")


# -- the runner --------------------------------------------------------------------------------


def test_unknown_assignments_and_grade_ids_are_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown assignment '09-double'; expected one of \['01"):
        run_check("09-double", "invpend", {})
    with pytest.raises(
        ValueError,
        match=r"02-state-feedback has no graded check 'nope'; expected one of "
        r"\['place_gain', 'lqr_gain'\]",
    ):
        run_check("02-state-feedback", "nope", {})


def test_a_missing_answer_names_what_to_write():
    with pytest.raises(CheckFailed, match=r"^your notebook does not define `place_gain` — write"):
        run_check("02-state-feedback", "place_gain", {})


def test_a_self_check_refuses_to_score_inside_nbgraders_autograde_kernel(monkeypatch):
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    with pytest.raises(RuntimeError, match=r"did not install pendlab's sandboxed grader"):
        run_check("02-state-feedback", "place_gain", answers("02-state-feedback"))


def test_a_loop_built_with_pendlab_simulate_is_told_to_build_it():
    delegated = "    return pendlab.simulate(p, x0, t[-1], t_eval=t).x\n    solution = solve_ivp("
    namespace = answers("01-nonlinear-model", edit=("    solution = solve_ivp(", delegated))
    namespace["pendlab"] = pendlab
    said = outcome("01-nonlinear-model", "simulate_open_loop", namespace)
    assert "pendlab.simulate is not available here: exercise 1 asks you to build this loop" in said


def test_the_readers_are_the_course_packages_and_the_grader_raises_its_own_failure():
    for readers, failure in ((course_readers, CheckFailed), (grader_readers, GraderCheckFailed)):
        with pytest.raises(failure, match=r"shape \(2, 4\); expected \(4, 2\) — did you transpose"):
            readers.as_observer_gain(np.ones((2, 4)))
        with pytest.raises(failure, match=r"^K has shape \(3,\); expected \(1, 4\)"):
            readers.gain_answer([1.0, 2.0, 3.0])
    assert grader_readers.call.__wrapped__ is course_readers.call


# -- the recorded cases ------------------------------------------------------------------------


@pytest.mark.parametrize("assignment", list(ASSIGNMENTS))
def test_the_recorded_public_cases_are_what_the_grader_records_now(assignment):
    # `python -m pendlab_grader.public_cases` (or make release) rewrites them; this fails until
    # it has been run.
    assert public_cases.stale(assignment) == []
    assert set(records.assignments()) == set(ASSIGNMENTS)


def test_a_recorded_file_that_differs_is_found_and_rewritten(tmp_path):
    shutil.copytree(records.CASES_DIR, tmp_path, dirs_exist_ok=True)
    path = records.path_of("02-state-feedback", tmp_path)
    data = json.loads(path.read_text(encoding="utf-8"))
    data["checks"][1]["cases"][0]["args"][2] = 1.0 + 1e-12  # within the platforms' rounding
    path.write_text(json.dumps(data), encoding="utf-8")
    assert public_cases.stale("02-state-feedback", tmp_path) == []
    data["checks"][1]["cases"][0]["args"][2] = 2.0
    path.write_text(json.dumps(data), encoding="utf-8")
    records.path_of("05-observer", tmp_path).unlink()
    assert public_cases.stale("02-state-feedback", tmp_path) == ["/checks/1/cases/0/args/2"]
    changes = public_cases.write(["02-state-feedback", "05-observer"], tmp_path, check=True)
    assert [
        line.split(": the public cases")[0].endswith(name)
        for line, name in zip(changes, ("02-state-feedback.json", "05-observer.json"), strict=True)
    ] == [True, True]
    assert "(missing)" in changes[1]
    public_cases.write(["02-state-feedback", "05-observer"], tmp_path)
    for assignment in ASSIGNMENTS:
        assert public_cases.stale(assignment, tmp_path) == []


def _parameters(value):
    """Every parameter set a record names: its ``{"params": …}`` markers."""
    if isinstance(value, dict):
        if set(value) == {"params"}:
            yield value["params"]
        else:
            for item in value.values():
                yield from _parameters(item)
    elif isinstance(value, list):
        for item in value:
            yield from _parameters(item)


def test_only_the_presets_are_recorded_never_a_drawn_parameter_set():
    # The hidden cases draw parameter sets; the public cases are the presets'.
    for assignment in ASSIGNMENTS:
        named = set(_parameters(records.load(assignment)))
        assert named <= {"A", "B", "C"}, (assignment, named)


def test_the_recorded_cases_are_package_data_of_the_course():
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "cases/*.json" in config["tool"]["setuptools"]["package-data"]["pendlab.selfcheck"]


# -- the course package stands alone -----------------------------------------------------------

_GRADER_IMPORT = re.compile(
    r"\bimport\s+pendlab_grader|\bfrom\s+pendlab_grader\b|import_module\(\s*[\"']pendlab_grader"
)


def _imports(tree: ast.AST) -> set[str]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.add(node.args[0].value)
    return found


def test_the_course_package_imports_nothing_of_the_grader():
    files = [
        p for p in (ROOT / "pendlab").rglob("*") if p.is_file() and "__pycache__" not in p.parts
    ]
    assert {".json", ".py"} <= {p.suffix for p in files}
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert not _GRADER_IMPORT.search(text), path
        if path.suffix == ".py":
            imported = _imports(ast.parse(text))
            assert not [name for name in imported if name.split(".")[0] == "pendlab_grader"], path


@pytest.mark.slow
def test_the_self_checks_run_where_the_grader_cannot_be_imported():
    # As in a student's environment: pendlab_grader is not there to import.
    code = (
        "import sys\n"
        "sys.modules['pendlab_grader'] = None\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "import notebook_answers\n"
        "notebook_answers.run_every_solution()\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(ROOT / "tests")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("✓") == len(CHECKS), done.stdout
