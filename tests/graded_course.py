"""The course graded once, as the round trip grades it, for the end-to-end tests to share.

Into a temporary copy of the course, hand in, as students would, the complete solutions (written
in students' habits: magics, displays, a plot), the blank releases and submissions with typical
mistakes (:data:`MISTAKES`), one of them through an LMS-style zip; then grade them all with
``scripts/grade-class.sh`` (zip_collect, autograde, generate_feedback, export). ``conftest.py``
makes it once per test session (:func:`conftest.graded_course`).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import block_diagrams
import control
import numpy as np
import swing_up_answers
from nbformat import write
from nbgrader_helpers import (
    EXERCISES,
    ROOT,
    SOLUTIONS,
    autograded_tests,
    kernel_env,
    nbgrader,
    nbgrader_cells,
    notebook_path,
    read,
)
from test_secret_draws import with_habits

import pendlab
from pendlab_grader import ASSIGNMENTS

SOLUTION_REGION = re.compile(r"^[ \t]*### (BEGIN|END) SOLUTION\n?", re.MULTILINE)


def _hard_coded(K) -> str:
    """A gain as a student copies it from a printout: six significant digits."""
    return "[[" + ", ".join(f"{value:.6g}" for value in np.ravel(K)) + "]]"


def _mistakes() -> dict[str, tuple[str, dict[str, str], set[str]]]:
    """student → (assignment, answer cells replaced, grade_ids the mistake must fail)."""
    sys_a = pendlab.linearize("A")
    K_place = control.place(sys_a.A, sys_a.B, [-1, -2, -3, -4])
    K_lqr = control.lqr(sys_a.A, sys_a.B, np.eye(4), 1.0)[0]
    return {
        "wrong-sign": (
            "02-state-feedback",
            {
                "answer_place_gain": (
                    "def place_gain(p, poles):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    return -control.place(sys.A, sys.B, poles)\n"
                )
            },
            {"place_gain"},
        ),
        "wrong-weights": (
            "02-state-feedback",
            {
                "answer_lqr_gain": (
                    "def lqr_gain(p, Q, R):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    return control.lqr(sys.A, sys.B, np.eye(4), 1)[0]\n"
                )
            },
            {"lqr_gain"},
        ),
        "preset-a-numbers": (
            "02-state-feedback",
            {
                "answer_place_gain": (
                    f"def place_gain(p, poles):\n    return np.array({_hard_coded(K_place)})\n"
                ),
                "answer_lqr_gain": (
                    f"def lqr_gain(p, Q, R):\n    return np.array({_hard_coded(K_lqr)})\n"
                ),
            },
            {"place_gain", "lqr_gain"},
        ),
        "slow-poles": (
            "03-feedback-on-nonlinear",
            {
                "answer_catching_gain": (
                    "def catching_gain(p):\n"
                    "    # slow poles: a gentle controller\n"
                    "    return place_gain(p, [-0.5, -0.6, -0.7, -0.8])\n"
                )
            },
            {"catching_gain"},
        ),
        "transposed-l": (
            "05-observer",
            {
                "answer_observer_gain": (
                    "def observer_gain(p, poles):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    return control.place(sys.A.T, sys.C.T, poles)\n"
                )
            },
            {"observer_gain"},
        ),
        "open-loop-poles": (
            "05-observer",
            {
                "answer_observer_gain": (
                    "def observer_gain(p, poles):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    open_loop = np.linalg.eigvals(sys.A)\n"
                    "    return control.place(sys.A.T, sys.C.T, open_loop).T\n"
                )
            },
            {"observer_gain"},
        ),
        # A check grades one function: a wrong invpend costs invpend's points only.
        "wrong-invpend": (
            "01-nonlinear-model",
            {
                "answer_invpend": (
                    "def invpend(x, u, p):\n"
                    "    return pendlab.dynamics(x, -u, p)  # the force pushes the wrong way\n"
                    "\n"
                    "import pendlab\n"
                )
            },
            {"invpend"},
        ),
        "delegates-the-loop": (
            "04-saturation",
            {
                "answer_simulate_saturated": (
                    "from pendlab import simulate\n"
                    "\n"
                    "def simulate_saturated(p, K, x0, u_max, t):\n"
                    "    run = simulate(p, x0, t[-1], K=K, u_max=u_max, t_eval=t, rtol=1e-8,"
                    " atol=1e-10)\n"
                    "    return run.x, run.u\n"
                )
            },
            {"simulate_saturated"},
        ),
        "saturates-after-the-plant": (
            "04-saturation",
            {
                "answer_simulate_saturated": (
                    "def simulate_saturated(p, K, x0, u_max, t):\n"
                    "    K = np.asarray(K).reshape(1, 4)\n"
                    "    rhs = lambda _t, x: pendlab.dynamics(x, -(K @ x).item(), p)\n"
                    "    falls = lambda _t, x: np.pi / 2 - abs(x[2])\n"
                    "    falls.terminal = True\n"
                    "    X = solve_ivp(\n"
                    "        rhs, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8, atol=1e-10,\n"
                    "        events=falls,\n"
                    "    ).y\n"
                    "    return X, np.clip(-(K @ X)[0], -u_max, u_max)\n"
                )
            },
            {"simulate_saturated"},
        ),
        "observer-without-noise": (
            "06-output-feedback",
            {"answer_simulate_output_feedback": _observed_loop(observer_y="C @ x")},
            {"simulate_output_feedback"},
        ),
        "gain-on-the-state": (
            "06-output-feedback",
            {"answer_simulate_output_feedback": _observed_loop(feedback="x")},
            {"simulate_output_feedback"},
        ),
        "noise-on-the-state": (
            "06-output-feedback",
            {"answer_simulate_output_feedback": _observed_loop(noisy_state=True)},
            {"simulate_output_feedback"},
        ),
        "transposed-l-in-the-design": (
            "06-output-feedback",
            {
                "answer_output_feedback_gains": (
                    "def output_feedback_gains(p):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    K = control.place(sys.A, sys.B, [-1, -2, -3, -4])\n"
                    "    return K, control.place(sys.A.T, sys.C.T, [-5, -6, -7, -8])\n"
                )
            },
            {"output_feedback_gains"},
        ),
        # Exercise 7: the pole mapping, the discrete gain, the hold and its timing, each on its own.
        "pole-mapping-1-plus-st": (
            "07-sampled-control",
            {
                "answer_discrete_place_gain": (
                    "def discrete_place_gain(p, T, poles):\n"
                    "    Phi, Gamma = discretize(p, T)\n"
                    "    return control.place(Phi, Gamma, 1 + np.asarray(poles) * T)\n"
                )
            },
            {"discrete_place_gain"},
        ),
        "continuous-gain-as-discrete": (
            "07-sampled-control",
            {
                "answer_discrete_lqr_gain": (
                    "def discrete_lqr_gain(p, T, Q, R):\n"
                    "    sys = pendlab.linearize(p)\n"
                    "    return control.lqr(sys.A, sys.B, Q, R)[0]\n"
                )
            },
            {"discrete_lqr_gain"},
        ),
        "force-one-sample-late": (
            "07-sampled-control",
            {"answer_simulate_sampled": _sampled_loop(late=True)},
            {"simulate_sampled"},
        ),
        "force-not-held": (
            "07-sampled-control",
            {"answer_simulate_sampled": _sampled_loop(held=False)},
            {"simulate_sampled"},
        ),
        # The second route, python-control blocks: full marks.
        "blocks-04": (
            "04-saturation",
            {
                "answer_simulate_saturated": block_diagrams.SIMULATE_SATURATED,
                # input_output_response has no events: a lost rod is followed to the end, so the
                # ungraded comparison is kept to one small start.
                "answer_compare": (
                    'print(largest_angle(PRESETS["B"], gains(PRESETS["B"])["lqr"], 2.0))\n'
                ),
            },
            set(),
        ),
        "blocks-06": (
            "06-output-feedback",
            {"answer_simulate_output_feedback": block_diagrams.SIMULATE_OUTPUT_FEEDBACK},
            set(),
        ),
    }


def _observed_loop(*, feedback="xhat", observer_y="y", noisy_state=False) -> str:
    """Exercise 6's loop as a student writes it, with one of the typical mistakes."""
    perturb = "        x = x + np.array([e[0], 0.0, e[1], 0.0])\n" if noisy_state else ""
    measured = "C @ x" if noisy_state else "C @ x + e"
    return (
        "def simulate_output_feedback(p, K, L, x0, t, w, eta):\n"
        "    sys = pendlab.linearize(p)\n"
        "    A, B, C = sys.A, sys.B, sys.C\n"
        "    K = np.asarray(K).reshape(1, 4)\n"
        "\n"
        "    def rhs(time, z):\n"
        "        x, xhat = z[:4], z[4:]\n"
        "        e = np.array([np.interp(time, t, eta[0]), np.interp(time, t, eta[1])])\n"
        f"{perturb}"
        f"        u = -(K @ {feedback}).item()\n"
        f"        y = {measured}\n"
        f"        y_observer = {observer_y}\n"
        "        xhat_dot = A @ xhat + B[:, 0] * u + L @ (y_observer - C @ xhat)\n"
        "        force = u + np.interp(time, t, w)\n"
        "        return np.concatenate([pendlab.dynamics(x, force, p), xhat_dot])\n"
        "\n"
        "    z = solve_ivp(rhs, (t[0], t[-1]), np.r_[x0, np.zeros(4)], t_eval=t, rtol=1e-7,"
        " atol=1e-9).y\n"
        f"    U = -(K @ z[{'4:' if feedback == 'xhat' else ':4'}])[0] + w\n"
        "    return z[:4], z[4:], U\n"
    )


def _sampled_loop(*, late=False, held=True) -> str:
    """Exercise 7's loop as a student writes it, the force applied one sample `late` or not
    `held` (computed from the state inside the right-hand side)."""
    force = "u" if held else "-(K @ x).item()"
    delay = "        u, previous = previous, u\n" if late else ""
    return (
        "def simulate_sampled(p, K, x0, T, n):\n"
        "    K = np.asarray(K, dtype=float).reshape(1, 4)\n"
        "    X, U, previous = [np.asarray(x0, dtype=float)], [], 0.0\n"
        "    for k in range(n):\n"
        "        u = -(K @ X[-1]).item()\n"
        f"{delay}"
        f"        plant = lambda _t, x, u: pendlab.dynamics(x, {force}, p)\n"
        "        X.append(solve_ivp(plant, (k * T, (k + 1) * T), X[-1], args=(u,),"
        " rtol=1e-8, atol=1e-10).y[:, -1])\n"
        "        U.append(u)\n"
        "    return np.array(X).T, np.array(U)\n"
    )


MISTAKES = _mistakes()
#: Beside the course: what grading it printed.
GRADING_LOG = "grade-class.log"
#: The student whose submission arrives in an LMS zip rather than in a folder.
ZIP_STUDENT, ZIP_ASSIGNMENT = "zoe", "02-state-feedback"


def _swing_up_mistakes() -> dict[str, tuple[str, dict[str, str], set[str]]]:
    """Exercise 8's typical mistakes (``swing_up_answers.MISTAKES``), each made in the one
    answer cell of the solution that holds the edited line."""
    answers = {
        cell.metadata["nbgrader"]["grade_id"]: SOLUTION_REGION.sub("", cell.source)
        for cell in read(notebook_path(SOLUTIONS, SWING_UP)).cells
        if cell.metadata.get("nbgrader", {}).get("solution") and cell.cell_type == "code"
    }
    mistakes = {}
    for student, ((old, new), grade_id, _) in swing_up_answers.MISTAKES.items():
        (cell,) = [name for name, source in answers.items() if source.count(old) == 1]
        mistakes[student] = (SWING_UP, {cell: answers[cell].replace(old, new)}, {grade_id})
    return mistakes


SWING_UP = "08-swing-up"
MISTAKES.update(_swing_up_mistakes())


def submission(assignment: str, *, filled: bool, replace: dict[str, str] | None = None):
    """The release notebook, with the answer cells filled in from the solution if `filled`."""
    release = read(notebook_path(EXERCISES, assignment))
    solution = {
        cell.metadata["nbgrader"]["grade_id"]: cell
        for cell in read(notebook_path(SOLUTIONS, assignment)).cells
        if "nbgrader" in cell.metadata
    }
    for cell in release.cells:
        meta = cell.metadata.get("nbgrader", {})
        if not meta.get("solution"):
            continue
        grade_id = meta["grade_id"]
        if replace and grade_id in replace:
            cell.source = replace[grade_id]
        elif filled:
            cell.source = SOLUTION_REGION.sub("", solution[grade_id].source)
    return release


def build(base: Path) -> Path:
    """Grade a copy of the course in `base`: releases generated, submissions graded by the script.

    Returns the course directory, ``base / "course"``.
    """
    course = base / "course"
    course.mkdir()
    shutil.copy2(ROOT / "nbgrader_config.py", course)
    for name in ("solutions", "scripts"):
        shutil.copytree(ROOT / name, course / name)
    # One nbgrader run generates them all: the assignment id may be a glob.
    nbgrader(course, "generate_assignment", "--force", "[0-9][0-9]-*")

    incoming = base / "incoming"
    students = {"perfect": dict.fromkeys(ASSIGNMENTS, True), "blank": dict.fromkeys(ASSIGNMENTS)}
    for student, by_assignment in students.items():
        for assignment, filled in by_assignment.items():
            nb = submission(assignment, filled=bool(filled))
            if filled:  # written in students' habits: magics, displays, a plot, `!` and await
                nb = with_habits(nb)
            path = incoming / student / assignment / f"{assignment}.ipynb"
            path.parent.mkdir(parents=True)
            write(nb, path)
    for student, (assignment, replace, _) in MISTAKES.items():
        path = incoming / student / assignment / f"{assignment}.ipynb"
        path.parent.mkdir(parents=True)
        write(submission(assignment, filled=True, replace=replace), path)

    lms = base / "lms-download.zip"
    with zipfile.ZipFile(lms, "w") as archive:
        nb = submission(ZIP_ASSIGNMENT, filled=True)
        path = base / f"{ZIP_STUDENT}_attempt_2026-12-01_{ZIP_ASSIGNMENT}.ipynb"
        write(nb, path)
        archive.write(path, f"submissions/{path.name}")

    result = subprocess.run(
        ["bash", str(course / "scripts" / "grade-class.sh"), str(incoming), str(lms)],
        cwd=base,
        env=kernel_env(),
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert result.returncode == 0, result.stdout + result.stderr[-5000:]
    (base / GRADING_LOG).write_text(result.stdout + result.stderr, encoding="utf-8")
    return course


def grading_log(course: Path) -> str:
    """What ``scripts/grade-class.sh`` printed as it graded `course` (nbgrader's log included)."""
    return (course.parent / GRADING_LOG).read_text(encoding="utf-8")


def scores(course: Path, assignment: str, student: str) -> dict[str, float]:
    """grade_id → autograded score of one student's notebook, read from the gradebook."""
    from nbgrader.api import Gradebook

    grade_ids = autograded_tests(read(notebook_path(SOLUTIONS, assignment)))
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gradebook:
        return {
            grade_id: gradebook.find_grade(grade_id, assignment, assignment, student).score
            for grade_id in grade_ids
        }


def full_marks(assignment: str) -> dict[str, float]:
    return autograded_tests(read(notebook_path(SOLUTIONS, assignment)))


def max_points(assignment: str) -> float:
    """The points of every graded cell, the manually graded ones included."""
    nb = read(notebook_path(SOLUTIONS, assignment))
    return sum(float(cell.metadata.nbgrader["points"]) for cell in nbgrader_cells(nb, grade=True))
