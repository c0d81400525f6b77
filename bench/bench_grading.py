"""How fast the sandboxed grader is, measured side by side with plain nbgrader in one run.

1. One student's notebooks (every assignment that exists) autograded with the course's
   pipeline — answer cells in the sandbox, every check with its hidden cases — against plain
   nbgrader 0.9 on the same notebooks whose test cells are trivial (``assert True``), i.e.
   nbgrader's own cost of running the notebook in a kernel, notebook by notebook. Goals: ratio
   ≤ 1.5 in all; one exercise-8 submission (whose controller the grader runs for 5 × 20 s at
   100 Hz) in at most 10 s.
2. A class graded three ways from the same submissions: one ``nbgrader autograde`` process per
   submission (how the batch first worked), and ``pendlab_grader.batch`` with one worker and
   with one per core (nbgrader's API in each worker process, children forked from a template
   that has imported the course). Goals: one worker ≥ 3× faster than a process per
   submission; on 2 cores ≥ 1.6× faster than one worker; the same scores all three ways.

Run: ``python bench/bench_grading.py [--full] [--students N] [--baseline-students B]
[--repeat R] [--assignments ID ...] [--no-class]``. By default (``make bench``) the one student
is graded once each way, the class has 2 students and the process-per-submission baseline
grades 1 of them, compared a notebook at a time; ``--full`` (``make bench-full``) takes the best
of 2 for the one student and grades the class of 6 students, 48 notebooks, every way.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
#: Exercise 8 has its own goal: one submission graded in at most 10 s on 2 cores.
SWING_UP = "08-swing-up"
_MARKERS = re.compile(r"^[ \t]*### (BEGIN|END) SOLUTION[^\n]*\n?", re.M)

PLAIN_CONFIG = """
c = get_config()
c.CourseDirectory.course_id = "pendlab-plain"
c.CourseDirectory.root = "."
c.CourseDirectory.source_directory = "solutions"
c.CourseDirectory.release_directory = "exercises"
c.ExecutePreprocessor.timeout = 120
"""


def env() -> dict[str, str]:
    environment = dict(os.environ)
    environment["PATH"] = f"{BIN}{os.pathsep}{environment.get('PATH', '')}"
    environment["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"
    return environment


def nbgrader(course: Path, *args: str) -> float:
    started = time.perf_counter()
    done = subprocess.run(
        [str(BIN / "nbgrader"), *args], cwd=course, env=env(), capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"nbgrader {' '.join(args)} failed:\n{done.stdout}\n{done.stderr}")
    SANDBOX_SECONDS.extend(float(s) for s in _SANDBOX_LINE.findall(done.stdout + done.stderr))
    return time.perf_counter() - started


#: The pipeline's own account of each notebook: "Graded <a>/<nb> in the sandbox in X s", the
#: answer cells and every check, without nbgrader's start-up and bookkeeping around them.
_SANDBOX_LINE = re.compile(r"Graded [^ ]+ in the sandbox in ([0-9.]+) s")
SANDBOX_SECONDS: list[float] = []


#: The assignments measured (``--assignments``); all of them by default.
ONLY: list[str] = []


def assignments() -> list[str]:
    every = sorted(p.name for p in (ROOT / "solutions").iterdir() if p.is_dir())
    return [a for a in every if a in ONLY] if ONLY else every


def make_course(where: Path, *, plain: bool) -> Path:
    where.mkdir(parents=True)
    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, where / name)
    if plain:
        (where / "nbgrader_config.py").write_text(PLAIN_CONFIG)
        for path in (where / "solutions").glob("*/*.ipynb"):
            nb = nbformat.read(path, as_version=4)
            for cell in nb.cells:
                meta = cell.metadata.get("nbgrader", {})
                if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution"):
                    cell.source = "assert True"
            nbformat.write(nb, path)
    else:
        shutil.copy2(ROOT / "nbgrader_config.py", where / "nbgrader_config.py")
    for assignment in assignments():
        nbgrader(where, "generate_assignment", assignment, "--force")
    return where


def honest(course: Path, assignment: str, *, wrong: bool = False):
    """The release notebook with the solution in every answer cell (or a wrong first answer)."""
    release = nbformat.read(course / "exercises" / assignment / f"{assignment}.ipynb", 4)
    source = nbformat.read(course / "solutions" / assignment / f"{assignment}.ipynb", 4)
    answers = {
        c.metadata["nbgrader"]["grade_id"]: _MARKERS.sub("", c.source)
        for c in source.cells
        if c.metadata.get("nbgrader", {}).get("solution")
    }
    first = True
    for cell in release.cells:
        grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
        if grade_id in answers:
            cell.source = answers[grade_id]
            if wrong and first and cell.cell_type == "code" and "def " in cell.source:
                cell.source += "\n\n" + _break_first_function(cell.source)
                first = False
    return release


def _break_first_function(source: str) -> str:
    name = re.search(r"def (\w+)\(", source)
    return f"{name[1]} = lambda *args: 0.0\n" if name else ""


def submit(course: Path, student: str, assignment: str, nb) -> None:
    folder = course / "submitted" / student / assignment
    folder.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, folder / f"{assignment}.ipynb")


def one_student(tmp: Path, repeat: int) -> None:
    ours = make_course(tmp / "ours", plain=False)
    plain = make_course(tmp / "plain", plain=True)
    for course in (ours, plain):
        for assignment in assignments():
            # Both graders get the very same notebook: the one filled in from our release.
            submit(course, "student", assignment, honest(ours, assignment))
    times = {label: {a: [] for a in assignments()} for label in ("ours", "plain")}
    sandbox: dict[str, list[float]] = {a: [] for a in assignments()}
    for _ in range(repeat):
        for assignment in assignments():  # the two graders alternate, notebook by notebook
            for label, course in (("plain", plain), ("ours", ours)):
                SANDBOX_SECONDS.clear()
                times[label][assignment].append(
                    nbgrader(course, "autograde", assignment, "--student", "student", "--force")
                )
                if label == "ours":
                    sandbox[assignment].append(sum(SANDBOX_SECONDS))
    best = {label: {a: min(v) for a, v in by.items()} for label, by in times.items()}
    total = {label: sum(by.values()) for label, by in best.items()}
    n = len(assignments())
    print(f"one student, {n} notebooks, best of {repeat} (seconds of `nbgrader autograde`):")
    print(f"  {'assignment':26s} {'plain':>6s} {'ours':>6s} {'ratio':>6s} {'in the sandbox':>15s}")
    for assignment in assignments():
        plain_s, ours_s = best["plain"][assignment], best["ours"][assignment]
        inside = min(sandbox[assignment])
        print(
            f"  {assignment:26s} {plain_s:6.1f} {ours_s:6.1f} {ours_s / plain_s:6.2f} "
            f"{inside:15.1f}"
        )
    print(
        f"  {'all':26s} {total['plain']:6.1f} {total['ours']:6.1f} "
        f"{total['ours'] / total['plain']:6.2f}  (goal ≤ 1.5)"
    )
    if SWING_UP in best["ours"]:
        print(
            f"  one exercise-8 submission graded in the sandbox (answer cells and every check): "
            f"{min(sandbox[SWING_UP]):.1f} s (goal ≤ 10 s); the whole `nbgrader autograde` "
            f"{best['ours'][SWING_UP]:.1f} s, of which plain nbgrader's own run takes "
            f"{best['plain'][SWING_UP]:.1f} s"
        )


def one_process_per_submission(
    course: Path, students: int
) -> tuple[float, dict[tuple[str, str], float]]:
    """The batch as it was first written: one ``nbgrader autograde`` process per submission, for
    the first `students` students of the class (the baseline costs seconds a notebook, so a
    quick run times a part of the class and compares per notebook)."""
    from nbgrader.api import Gradebook

    graded = sorted(p.name for p in (course / "submitted").iterdir())[:students]
    started = time.perf_counter()
    for student in graded:
        for assignment in assignments():
            nbgrader(course, "autograde", assignment, "--student", student, "--force")
    seconds = time.perf_counter() - started
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        scores = {
            (a, s.student.id): float(s.score)
            for a in assignments()
            for s in gb.find_assignment(a).submissions
            if s.student.id in graded
        }
    return seconds, scores


def class_batch(tmp: Path, students: int, baseline: int) -> None:
    """The class three ways, on one machine: a process per submission (for the first `baseline`
    students), the batch on 1 and on every core. The goals: the batch on one worker ≥ 3× faster
    a notebook than a process per submission, and on 2 cores ≥ 1.6× faster than on one, all
    with the same scores."""
    from pendlab_grader.classgrading import grade_class

    course = make_course(tmp / "class", plain=False)
    for index in range(students):
        for assignment in assignments():
            submit(
                course,
                f"s{index:02d}",
                assignment,
                honest(course, assignment, wrong=index % 3 == 1),
            )
    notebooks = students * len(assignments())
    shutil.rmtree(course / "autograded", ignore_errors=True)
    baseline = min(baseline, students)
    separate, separate_scores = one_process_per_submission(course, baseline)
    separate_notebooks = baseline * len(assignments())
    results = {}
    for jobs in (1, os.cpu_count() or 1):
        shutil.rmtree(course / "autograded", ignore_errors=True)
        results[jobs] = grade_class(course, jobs=jobs, progress=None)
    one, many = results[1], results[max(results)]
    same = one.scores() == many.scores() and all(
        one.scores().get(key) == score for key, score in separate_scores.items()
    )
    print(
        f"a class of {students} students × {len(assignments())} assignments "
        f"({notebooks} notebooks):"
    )
    print(
        f"  one `nbgrader autograde` per submission ({separate_notebooks} notebooks): "
        f"{separate:6.1f} s, {separate / separate_notebooks:5.2f} s a notebook"
    )
    for jobs, result in results.items():
        inside = sum(g.sandbox_seconds for g in result.graded)
        per_worker = result.seconds * jobs / notebooks
        overhead = (result.seconds * jobs - inside) / notebooks
        print(
            f"  the batch, {jobs} worker{'s' if jobs > 1 else ' '}: {result.seconds:6.1f} s, "
            f"{per_worker:5.2f} s a notebook per worker, of which {overhead:4.2f} s outside "
            f"the sandbox's cells and checks; graded {len(result.graded) - len(result.failed)}, "
            f"failed {len(result.failed)}"
        )
    ratio = (separate / separate_notebooks) / (one.seconds / notebooks)
    print(f"  one worker against a process per submission, a notebook: {ratio:.2f}× (goal ≥ 3)")
    print(f"  speed-up {one.seconds / many.seconds:.2f}× on {max(results)} cores (goal ≥ 1.6 on 2)")
    by_assignment = {}
    for graded in one.graded:
        by_assignment.setdefault(graded.assignment, []).append(graded)
    print("  one worker, seconds a notebook by assignment (all / in the sandbox):")
    for assignment, rows in sorted(by_assignment.items()):
        total = sum(g.seconds for g in rows) / len(rows)
        inside = sum(g.sandbox_seconds for g in rows) / len(rows)
        print(f"    {assignment:26s} {total:5.2f} / {inside:5.2f}")
    print(f"  same scores: {same}")
    if not same:
        raise SystemExit("the three ways gave different scores")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--students", type=int, default=None, help="class size (2; full: 6)")
    parser.add_argument(
        "--baseline-students",
        type=int,
        default=None,
        help="students graded a process per submission (1; full: the whole class)",
    )
    parser.add_argument(
        "--repeat", type=int, default=None, help="the one student, best of R runs (1; full: 2)"
    )
    parser.add_argument("--assignments", nargs="*", default=[], help="only these (default: all)")
    parser.add_argument("--no-class", action="store_true", help="skip the class batch")
    parser.add_argument("--full", action="store_true", help="the class of 48 notebooks, all ways")
    args = parser.parse_args()
    students = args.students or (6 if args.full else 2)
    baseline = args.baseline_students or (students if args.full else 1)
    args.repeat = args.repeat or (2 if args.full else 1)
    ONLY.extend(args.assignments)
    with tempfile.TemporaryDirectory(prefix="pendlab-bench-") as tmp:
        one_student(Path(tmp), args.repeat)
        if not args.no_class:
            class_batch(Path(tmp), students, baseline)


if __name__ == "__main__":
    main()
