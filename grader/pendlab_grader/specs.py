"""The types of an assignment's spec: what its graded cells are worth and what they prove.

Each slice ``pendlab_grader.ex0N_*`` has a ``spec`` module, the one place where its id, its graded
cells (points, the names a check needs, what it proves), the functions that build a loop and the
course's design constants it uses are written. The registry (:mod:`pendlab_grader.assignments`),
the checks, the release step, the public record and the exercise pages read it.
"""

from __future__ import annotations

from dataclasses import dataclass

from pendlab import criteria

__all__ = ["ByHand", "Cell", "Check", "caught_in_words"]


@dataclass(frozen=True)
class Cell:
    """One autograded test cell of an assignment.

    Attributes
    ----------
    points : float
        What the cell is worth; the release step writes it into the source notebook.
    names : tuple of str
        The names the student's notebook must define for the cell's check.
    description : str
        What the check proves, in a sentence: the self-check prints it when it passes.
    """

    points: float
    names: tuple[str, ...]
    description: str

    def __post_init__(self) -> None:
        if not (isinstance(self.points, int | float) and self.points > 0):
            raise ValueError(f"a cell's points must be a positive number, not {self.points!r}")
        if not self.names or not all(isinstance(name, str) for name in self.names):
            raise ValueError(f"a cell names the functions it checks, not {self.names!r}")


@dataclass(frozen=True)
class Check:
    """What one autograded test cell's check runs, in the words of its exercise page.

    Attributes
    ----------
    visible : tuple of str
        The presets the self-check (the visible test) uses.
    hidden_presets : tuple of str
        The presets only the grader adds.
    unseen : int
        How many parameter sets the grader draws besides the presets, per student.
    runs : str
        What the self-check calls and on which cases (poles, starts, limits, noise).
    hidden : str
        The cases the grader adds besides presets and parameter sets ("" if none).
    against : str
        What the answer is compared with, or which property it must have.
    uses : tuple of str
        Other graded functions that the graded one typically calls; the grader's versions of
        them stand in while it is graded.
    """

    visible: tuple[str, ...]
    hidden_presets: tuple[str, ...]
    unseen: int
    runs: str
    hidden: str
    against: str
    uses: tuple[str, ...] = ()


@dataclass(frozen=True)
class ByHand:
    """A cell a person grades."""

    what: str


def caught_in_words(seconds: float = criteria.CATCH_HORIZON) -> str:
    """The course's one sense of "caught", in the words of the exercise pages."""
    return (
        f"caught in the course's one sense: the rod never falls and after {seconds:g} s it is "
        f"upright and still (|φ| < {criteria.UPRIGHT_ANGLE:g} rad, "
        f"|ω| < {criteria.STILL_RATE:g} rad/s)"
    )
