"""The course's preprocessors of nbgrader's pipeline, one per module, as nbgrader's own are.

:func:`pendlab_grader.autograde.configure` installs them:

- *sanitize* step of ``nbgrader autograde``: :class:`RepairSubmission`
  (:mod:`~pendlab_grader.preprocessors.repair_submission`) rebuilds the submission's nbgrader
  metadata, and its test cells' hidden tests, from the source notebook
  (:mod:`~pendlab_grader.preprocessors.source_notebook`), and
  :class:`SanitizeCells` (:mod:`~pendlab_grader.preprocessors.sanitize_cells`) leaves its
  Markdown only what shows;
- *autograde* step: :class:`SandboxedGrade` (:mod:`~pendlab_grader.preprocessors.sandboxed_grade`)
  takes the place of nbgrader's ``Execute``: the answer cells run in the sandbox, the test cells
  are scored by their checks in this process;
- ``nbgrader generate_feedback``: :class:`FeedbackHiddenTests`
  (:mod:`~pendlab_grader.preprocessors.feedback_hidden_tests`) removes the hidden tests and
  :class:`FeedbackGrades` (:mod:`~pendlab_grader.preprocessors.feedback_grades`) takes the place
  of nbgrader's ``GetGrades``;
- nbconvert's HTML exporters (the feedback's and the Formgrader's): :class:`SanitizeCells` again.
"""

from .feedback_grades import FeedbackGrades
from .feedback_hidden_tests import FeedbackHiddenTests
from .repair_submission import RepairSubmission
from .sandboxed_grade import SPARES, SandboxedGrade
from .sanitize_cells import SanitizeCells

__all__ = [
    "SPARES",
    "FeedbackGrades",
    "FeedbackHiddenTests",
    "RepairSubmission",
    "SandboxedGrade",
    "SanitizeCells",
]
