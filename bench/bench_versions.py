"""This checkout's grader against another revision's, side by side in one run, notebook by notebook.

Each revision grades the same honest submission of each assignment (the solution in every answer
cell, from this checkout's release) with its own nbgrader pipeline, sandbox and checks; the two
alternate, notebook by notebook, and the best of ``--repeat`` runs is compared. The other
revision is checked out with ``git worktree`` into a temporary folder and imported from there
(its course package, and its grader where it has one of its own), with this environment's
nbgrader and libraries. The goal of the grader's move out of the child (the grader's answers run
in the grading process when the child asks): each notebook within 1.2 × the time before it.

Run: ``python bench/bench_versions.py [REVISION] [--full] [--assignments ID ...] [--repeat R]``;
the revision defaults to the last one before the grader left the course package; one run each
(``make bench``), the best of 3 with ``--full`` (``make bench-full``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_grading as grading

ROOT = grading.ROOT
#: The last revision whose grader lived in the course package and ran its answers in the child.
BEFORE_THE_SPLIT = "a5e4b9e"


def worktree(revision: str, where: Path) -> Path:
    """The tree of `revision`, checked out (detached) into `where`."""
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", "--force", str(where), revision],
        check=True,
        capture_output=True,
    )
    return where


def course_of(tree: Path, where: Path, assignments: list[str]) -> Path:
    """A course made from `tree`'s solutions, releases and configuration."""
    where.mkdir(parents=True)
    for name in ("solutions", "exercises"):
        shutil.copytree(tree / name, where / name)
    shutil.copy2(tree / "nbgrader_config.py", where / "nbgrader_config.py")
    for assignment in assignments:
        run(where, tree, "generate_assignment", assignment, "--force")
    return where


def environment(tree: Path) -> dict[str, str]:
    """This environment, importing the course package (and the grader) from `tree` first."""
    env = grading.env()
    paths = [str(tree)] + ([str(tree / "grader")] if (tree / "grader").is_dir() else [])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


def run(course: Path, tree: Path, *args: str) -> float:
    started = time.perf_counter()
    done = subprocess.run(
        [str(grading.BIN / "nbgrader"), *args],
        cwd=course,
        env=environment(tree),
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"nbgrader {' '.join(args)} failed:\n{done.stdout}\n{done.stderr}")
    return time.perf_counter() - started


def score(course: Path, assignment: str) -> float:
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gradebook:
        return float(gradebook.find_submission(assignment, "student").score)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "revision", nargs="?", default=BEFORE_THE_SPLIT, help=f"default {BEFORE_THE_SPLIT}"
    )
    parser.add_argument("--assignments", nargs="*", default=[])
    parser.add_argument("--repeat", type=int, default=None, help="best of R runs (1; full: 3)")
    parser.add_argument("--full", action="store_true", help="best of 3")
    options = parser.parse_args()
    options.repeat = options.repeat or (3 if options.full else 1)
    grading.ONLY[:] = options.assignments
    assignments = grading.assignments()
    with tempfile.TemporaryDirectory(prefix="pendlab-versions-") as tmp:
        tmp = Path(tmp)
        old_tree = worktree(options.revision, tmp / "tree")
        try:
            courses = {
                "before": (course_of(old_tree, tmp / "before", assignments), old_tree),
                "now": (course_of(ROOT, tmp / "now", assignments), ROOT),
            }
            for course, _ in courses.values():
                for assignment in assignments:
                    # Both get the very same notebook: the one filled in from this release.
                    submitted = grading.honest(courses["now"][0], assignment)
                    grading.submit(course, "student", assignment, submitted)
            times = {label: {a: [] for a in assignments} for label in courses}
            for _ in range(options.repeat):
                for assignment in assignments:  # the two revisions alternate, notebook by notebook
                    for label, (course, tree) in courses.items():
                        seconds = run(
                            course, tree, "autograde", assignment, "--student", "student", "--force"
                        )
                        times[label][assignment].append(seconds)
            print(
                f"`nbgrader autograde` of one honest notebook, best of {options.repeat} [s]: "
                f"{options.revision} against this checkout"
            )
            print(f"  {'assignment':26s} {'before':>7s} {'now':>7s} {'ratio':>6s}  scores")
            for assignment in assignments:
                before, now = (min(times[label][assignment]) for label in ("before", "now"))
                scores = [score(courses[label][0], assignment) for label in ("before", "now")]
                print(
                    f"  {assignment:26s} {before:7.1f} {now:7.1f} {now / before:6.2f}  "
                    f"{scores[0]:g} / {scores[1]:g}"
                )
            print("  goal: each ratio ≤ 1.2, the same scores")
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_tree)],
                capture_output=True,
            )


if __name__ == "__main__":
    main()
