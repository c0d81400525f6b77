"""nbgrader integration: authoritative scores from the sandbox, recorded by plain ``nbgrader``.

``nbgrader autograde`` normally runs the whole submission — the test cells included — in a
kernel the student's own code has prepared, which the student can tamper with, and nbgrader's
Formgrader shows whatever HTML the submission made to the instructor's logged-in browser. The
course's ``nbgrader_config.py`` calls :func:`configure`, which installs the course's
preprocessors (:mod:`pendlab_grader.preprocessors`, one per module) into nbgrader's pipeline:

- *sanitize* step: ``RepairSubmission`` rebuilds every cell's nbgrader metadata from the
  instructor's source notebook, and puts a released test cell's hidden tests back, right after
  nbgrader's ``DeduplicateIds``, and ``SanitizeCells`` leaves the submission's Markdown only what
  shows;
- *autograde* step: ``SandboxedGrade`` takes the place of nbgrader's ``Execute``: the answer
  cells run in the sandbox, whose outputs are kept only if they only show
  (:mod:`pendlab_grader.sandbox.outputs`), and each test cell gets the verdict of its check;
- *feedback*: ``FeedbackHiddenTests`` and ``FeedbackGrades`` in nbgrader's ``GetGrades`` place,
  on the page of :class:`~pendlab_grader.feedback_pages.FeedbackExporter`;
- *every HTML exporter* the configuration reaches — the feedback's and the Formgrader's, which
  reads this configuration too — sanitises what it renders: nbconvert's ``sanitize_html``, its
  ``clean_html`` filter being :func:`~pendlab_grader.sandbox.outputs.safe_html`, and
  ``SanitizeCells`` as its first preprocessor, for the Markdown that nbgrader's templates render
  without ``clean_html``.

Manual grading, the Formgrader's workings and the export are nbgrader's own.
"""

from __future__ import annotations

import sys
import warnings
from typing import Any

from nbgrader.preprocessors import DeduplicateIds, Execute, GetGrades
from sqlalchemy.exc import SAWarning

from .feedback_pages import FeedbackExporter
from .preprocessors import (
    SPARES,
    FeedbackGrades,
    FeedbackHiddenTests,
    RepairSubmission,
    SandboxedGrade,
    SanitizeCells,
)
from .sandbox.outputs import safe_html

__all__ = ["configure"]


def configure(c: Any) -> None:
    """Install the sandboxed, sanitising pipeline into an nbgrader config object ``c``.

    Call it from ``nbgrader_config.py``::

        from pendlab_grader.autograde import configure
        configure(c)
    """
    from nbgrader.converters import Autograde, GenerateFeedback

    sanitize = list(Autograde.sanitize_preprocessors.default())
    after = sanitize.index(DeduplicateIds) + 1
    # Before nbgrader's OverwriteCells, which puts the instructor's locked cells back as they are.
    sanitize[after:after] = [RepairSubmission, SanitizeCells]
    autograde = list(Autograde.autograde_preprocessors.default())
    autograde[autograde.index(Execute)] = SandboxedGrade
    c.Autograde.sanitize_preprocessors = sanitize
    c.Autograde.autograde_preprocessors = autograde
    # The feedback pages: no hidden tests, and a cell not graded by hand yet says so.
    feedback = list(GenerateFeedback.preprocessors.default())
    feedback[feedback.index(GetGrades)] = FeedbackGrades
    feedback.insert(1, FeedbackHiddenTests)
    c.GenerateFeedback.preprocessors = feedback
    c.GenerateFeedback.exporter_class = FeedbackExporter
    _sanitising_html_exporters(c)
    # A missing submission is "missing" in grades.csv, not a zero (pendlab_grader.export).
    c.ExportApp.plugin_class = "pendlab_grader.export.CourseCsvExport"
    # nbgrader's gradebook adds a new student's first submission in a way SQLAlchemy 2 reports
    # as "Object of type <SubmittedAssignment> not in session" while it autoflushes: the rows
    # are written all the same (the round trip reads them back), so the warning is only noise.
    warnings.filterwarnings(
        "ignore", message=r"Object of type <Submitted\w+> not in session", category=SAWarning
    )
    if sys.argv[1:2] == ["autograde"]:
        # Start the first child interpreter while nbgrader sets itself up.
        SPARES.prelaunch()


def _sanitising_html_exporters(c: Any) -> None:
    """Make every nbconvert ``HTMLExporter`` that reads ``c`` render sanitised HTML only.

    That is the feedback's (:class:`~pendlab_grader.feedback_pages.FeedbackExporter`, a
    subclass) and the Formgrader's: nbgrader's server extension loads ``nbgrader_config.py`` and
    makes its ``HTMLExporter(config=...)`` from it. nbconvert's own ``clean_html`` keeps too
    little of a table or a paragraph, so the course's :func:`safe_html` takes its place; and
    nbgrader's templates render Markdown cells without ``clean_html``, so ``SanitizeCells`` runs
    first, also over notebooks autograded before the course sanitised them.
    """
    c.HTMLExporter.sanitize_html = True
    filters = dict(c.HTMLExporter.get("filters", {}))
    filters["clean_html"] = safe_html
    c.HTMLExporter.filters = filters
    preprocessors = list(c.HTMLExporter.get("preprocessors", []))
    if SanitizeCells not in preprocessors:
        preprocessors.insert(0, SanitizeCells)
    c.HTMLExporter.preprocessors = preprocessors
