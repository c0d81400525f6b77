"""The command line of the class batch: ``python -m pendlab_grader.batch``."""

from __future__ import annotations

import argparse

from .run import grade_class

__all__ = ["main"]

DESCRIPTION = "Autograde a whole class, in parallel, so that no submission can stop the batch."

EPILOG = """\
Run from the course directory (where nbgrader_config.py is). A line is printed as each
submission is done and a summary at the end. With --scheduler the submissions are graded on a
Dask cluster, one task each, over TLS with the course's certificates (make cluster-certificates);
a plain tcp:// scheduler is refused unless --insecure-plain-tcp is given. Exit status 2 if the
batch stopped (no sandbox, a cluster refused, unreachable or lost).
"""


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m pendlab_grader.batch [ASSIGNMENT ...] [--jobs N]``.

    Returns
    -------
    int
        0, or 2 if the batch stopped before grading everything.
    """
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.batch", description=DESCRIPTION, epilog=EPILOG
    )
    parser.add_argument("assignments", nargs="*", help="assignment ids (default: all)")
    parser.add_argument("--student", action="append", dest="students", help="only this student")
    parser.add_argument("--jobs", "-j", type=int, default=None, help="worker processes")
    parser.add_argument("--course", default=".", help="the course directory")
    parser.add_argument(
        "--scheduler", help="grade on the Dask cluster of this scheduler (tls://host:8786)"
    )
    parser.add_argument(
        "--tls",
        metavar="DIR",
        help="the cluster's certificates (default: .pendlab-cluster-tls in the course)",
    )
    parser.add_argument(
        "--insecure-plain-tcp",
        action="store_true",
        help="accept a tcp:// scheduler: unencrypted, and nobody is authenticated",
    )
    args = parser.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be a positive number of processes, not {args.jobs}")
    result = grade_class(
        args.course,
        args.assignments or None,
        students=args.students,
        jobs=args.jobs,
        scheduler=args.scheduler,
        tls=args.tls,
        insecure_plain_tcp=args.insecure_plain_tcp,
    )
    return 2 if result.fatal else 0
