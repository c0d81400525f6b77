"""The types of an assignment's spec: what its graded cells are worth and what they prove.

Each slice ``pendlab_grader.ex0N_*`` has a ``spec`` module, the one place where its id, its graded
cells (points, the names a check needs, what it proves), the functions that build a loop and the
course's design constants it uses are written. The registry (:mod:`pendlab_grader.assignments`),
the checks, the release step and the public record read it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Cell"]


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
