"""Autograde a whole class, in parallel, so that no submission can stop the batch.

Run from the course directory (where ``nbgrader_config.py`` is)::

    python -m pendlab_grader.batch                       # every assignment, every student
    python -m pendlab_grader.batch 02-state-feedback --jobs 2
    python -m pendlab_grader.batch --scheduler tls://scheduler-host:8786

The command of :mod:`pendlab_grader.classgrading`, which does the work
(:func:`~pendlab_grader.classgrading.grade_class` from Python).
"""

from __future__ import annotations

import sys

from .classgrading.command import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
