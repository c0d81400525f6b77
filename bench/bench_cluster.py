"""Grading on a Dask cluster, measured side by side in one run on this machine.

1. The class of ``bench_grading.py`` (honest submissions, every third student's first answer
   wrong) graded through ``python -m pendlab_grader.batch --scheduler`` on a ``LocalCluster``
   of 1 worker process and of 2 (one thread each), over TLS with certificates made for the
   run, as a course's cluster runs. Goal on 2 cores: ≥ 1.6×, same scores.
2. The scheduler's own cost per task: empty tasks submitted and gathered one by one on the same
   2-worker cluster, and the 1-worker cluster's time per notebook against the local batch's
   (``--jobs 1``) on the same class.
3. The model ``T(N, W) = T0 + N · (t / W + c)`` of the time to grade N notebooks on W workers,
   from these figures: t the time a notebook takes one worker (its task), T0 the rest of the
   batch (connecting, checking the workers, the gradebook), c the scheduler's cost per task;
   it predicts the 2-worker run from the 1-worker one, and the time of a larger class.

Run: ``python bench/bench_cluster.py [--full] [--students N] [--tasks M] [--assignments ID ...]``;
a class of 2 students (``make bench``), of 6 with ``--full`` (``make bench-full``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_grading as grading


def _nothing() -> None:
    return None


def _cluster(workers: int, tls: Path):
    from distributed import Client, LocalCluster

    from pendlab_grader.classgrading.security import ROLES, course_security

    every_role = course_security(tls, ROLES)
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        protocol="tls",
        host="127.0.0.1",
        security=every_role,
    )
    return cluster, Client(cluster, security=every_role, set_as_default=False)


def scheduler_cost(client, tasks: int) -> float:
    """Seconds per empty task, submitted and gathered one at a time (a round trip each)."""
    client.submit(_nothing, pure=False).result()
    started = time.perf_counter()
    for _ in range(tasks):
        client.submit(_nothing, pure=False).result()
    return (time.perf_counter() - started) / tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--students", type=int, default=None, help="class size (2; full: 6)")
    parser.add_argument("--full", action="store_true", help="the class of 48 notebooks")
    parser.add_argument("--tasks", type=int, default=200, help="empty tasks for the overhead")
    parser.add_argument("--assignments", nargs="*", default=[], help="only these (default: all)")
    args = parser.parse_args()
    args.students = args.students or (6 if args.full else 2)
    grading.ONLY.extend(args.assignments)
    from pendlab_grader.classgrading import grade_class
    from pendlab_grader.classgrading.certificates import make_certificates

    with tempfile.TemporaryDirectory(prefix="pendlab-bench-") as tmp:
        course = grading.make_course(Path(tmp) / "class", plain=False)
        tls = Path(tmp) / "tls"
        make_certificates(tls)
        for index in range(args.students):
            for assignment in grading.assignments():
                nb = grading.honest(course, assignment, wrong=index % 3 == 1)
                grading.submit(course, f"s{index:02d}", assignment, nb)
        notebooks = args.students * len(grading.assignments())
        shutil.rmtree(course / "autograded", ignore_errors=True)
        local = grade_class(course, jobs=1, progress=None)
        results, costs = {}, {}
        for workers in (1, 2):
            cluster, client = _cluster(workers, tls)
            try:
                shutil.rmtree(course / "autograded", ignore_errors=True)
                started = time.perf_counter()
                results[workers] = grade_class(
                    course, scheduler=cluster.scheduler_address, tls=tls, progress=None
                )
                results[workers].seconds = time.perf_counter() - started
                if workers == 2:
                    costs[workers] = scheduler_cost(client, args.tasks)
            finally:
                client.close()
                cluster.close()
    one, two = results[1], results[2]
    same = local.scores() == one.scores() == two.scores()
    # t: a notebook's time in its task, averaged (the first of a worker includes its start:
    # nbgrader's API, the template's imports); T0: the rest of the batch (connecting,
    # checking the workers, opening the gradebook, reading the scores back).
    per_notebook = sum(g.seconds for g in one.graded) / notebooks
    start = max(0.0, one.seconds - per_notebook * notebooks)
    cost = costs[2]
    predicted = start + notebooks * (per_notebook / 2 + cost)
    print(f"a class of {args.students} students × {len(grading.assignments())} assignments:")
    print(f"  local batch, 1 worker:   {local.seconds:6.1f} s")
    print(
        f"  Dask cluster, 1 worker:  {one.seconds:6.1f} s "
        f"({one.seconds / notebooks:.2f} s a notebook)"
    )
    print(f"  Dask cluster, 2 workers: {two.seconds:6.1f} s")
    print(f"  speed-up 2 workers / 1: {one.seconds / two.seconds:.2f}× (goal ≥ 1.6 on 2 cores)")
    print(f"  same scores as the local batch: {same}")
    print(
        f"  the scheduler's cost per task: {cost * 1000:.1f} ms (empty tasks, one at a time); "
        f"the 1-worker cluster against the local batch: "
        f"{(one.seconds - local.seconds) / notebooks * 1000:+.0f} ms a notebook"
    )
    print(
        f"  model T(N, W) = T0 + N (t / W + c): T0 = {start:.1f} s, t = {per_notebook:.2f} s, "
        f"c = {cost * 1000:.1f} ms; predicts {predicted:.1f} s for the 2-worker run "
        f"(measured {two.seconds:.1f} s)"
    )
    for n, w in ((1000, 16), (10_000, 64)):
        print(f"    N = {n}, W = {w}: {(start + n * (per_notebook / w + cost)) / 60:.1f} min")
    if not same:
        raise SystemExit("the cluster gave other scores than the local batch")


if __name__ == "__main__":
    main()
