"""What grading came to: each submission's Outcome, and the batch's BatchResult.

An :class:`Outcome` is made where the submission was graded (a process of the local pool or a
Dask worker, :mod:`~pendlab_grader.classgrading.worker`), travels back to the batch as it is,
and is completed by :mod:`~pendlab_grader.classgrading.gradebook` with the score the gradebook
holds once every submission has its row.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

__all__ = ["BatchResult", "Outcome", "Status"]


class Status(enum.Enum):
    """How grading one submission ended."""

    #: nbgrader autograded it; its score is the gradebook's.
    GRADED = "graded"
    #: nbgrader could not grade it (no notebook, a file that is not one, an unknown assignment):
    #: the submission's fault or the course's, never the batch's; it gets a row of zero points.
    FAILED = "failed"
    #: The process that graded it died (killed, out of memory, a node pre-empted too often) or
    #: could not run it; nothing of it was recorded but the row of zero points the batch adds.
    LOST = "lost"
    #: The sandbox could not be set up where it was graded: the batch stops, since nothing may
    #: run unconfined.
    NO_SANDBOX = "no sandbox"


@dataclass(frozen=True)
class Outcome:
    """One submission's grading, as the batch reports it.

    Parameters
    ----------
    assignment, student : str
        The submission.
    status : Status
        How its grading ended.
    score, max_score : float or None
        Its points and the assignment's in the gradebook; None where they were not read (a
        gradebook busy with another worker: the batch reads every score at the end).
    needs_manual_grade : bool
        Some of its cells are to be graded by hand.
    reason : str
        For the instructor: why it was not graded, or what the batch did to grade it (a
        notebook graded under the name the assignment expects); "" if there is nothing to say.
    sandbox_seconds : float
        Of `seconds`, the time in the sandbox: the answer cells and the checks (the rest is
        nbgrader's conversion and bookkeeping, and the wait for a child).
    seconds : float
        The whole of its grading, in the process that graded it.
    """

    assignment: str
    student: str
    status: Status
    score: float | None = None
    max_score: float | None = None
    needs_manual_grade: bool = False
    reason: str = ""
    sandbox_seconds: float = 0.0
    seconds: float = 0.0

    def __post_init__(self):
        if not isinstance(self.status, Status):
            raise TypeError(f"status must be a Status, not {self.status!r}")

    @property
    def ok(self) -> bool:
        """Whether nbgrader graded it."""
        return self.status is Status.GRADED

    @property
    def pair(self) -> tuple[str, str]:
        """(assignment, student)."""
        return self.assignment, self.student


@dataclass
class BatchResult:
    """Every submission's outcome, the batch's wall-clock time and why it stopped, if it did.

    Parameters
    ----------
    graded : list of Outcome
        In the order of the submissions; if the batch stopped, those done before.
    seconds : float
        The batch's wall-clock time.
    jobs : int
        Grading processes: the local pool's, or the cluster's workers.
    fatal : str
        Why the batch stopped before grading everything ("" if it did not).
    """

    graded: list[Outcome] = field(default_factory=list)
    seconds: float = 0.0
    jobs: int = 1
    fatal: str = ""

    @property
    def failed(self) -> list[Outcome]:
        """The outcomes not graded."""
        return [g for g in self.graded if not g.ok]

    def scores(self) -> dict[tuple[str, str], float | None]:
        """(assignment, student) → score."""
        return {g.pair: g.score for g in self.graded}
