"""Computed numbers for the book's prose: myst-nb's ``glue`` where it is installed, else nothing.

A sentence of the book that states a number about a computation takes it from the computation:
the code cell glues the value under a name, and the sentence pastes it with a role such as
``{glue:text}`name:.3f```. The book is built with myst-nb, which provides ``glue``; a student
runs the same chapters in plain Jupyter, where myst-nb is not installed. :func:`glue` works in
both: it records the value where myst-nb is there and otherwise does nothing, and it returns the
value either way, so a cell can glue and compute in one line.
"""

from __future__ import annotations

from typing import Any

__all__ = ["glue"]


def _plain(value: Any) -> Any:
    """A NumPy scalar (or 0-d array) as the Python number it holds; anything else unchanged.

    myst-nb formats ``{glue:text}`name:.3f``` from the value's text representation, and NumPy 2
    writes a scalar as ``np.float64(0.25)``, which it cannot read as a number.
    """
    item = getattr(value, "item", None)
    if callable(item) and getattr(value, "ndim", None) == 0:
        return item()
    return value


def glue(name: str, value: Any, display: bool = False) -> Any:
    """Glue `value` under `name` for the book's text, and return it.

    Parameters
    ----------
    name : str
        The name the text pastes it by, unique within the page.
    value : object
        What to paste: a number (NumPy scalars are turned into Python numbers first), or
        anything else myst-nb can display.
    display : bool, default False
        Also show the value as the cell's output (myst-nb's own default is True).

    Returns
    -------
    object
        `value`, a NumPy scalar as a Python number.
    """
    value = _plain(value)
    try:
        from myst_nb import glue as myst_glue
    except ImportError:  # a student's Jupyter: nothing to glue into
        return value
    myst_glue(name, value, display=display)
    return value
