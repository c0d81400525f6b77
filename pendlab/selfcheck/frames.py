"""Where in the student's own code an exception was raised: the cell's In [n] and the line.

IPython compiles every cell under a file name of its own and remembers which execution count
that name belongs to, and keeps the cell's text for tracebacks (``linecache``). So the innermost
frame of an exception that lies in a notebook cell names the student's line, as ``In [4],
line 3``: the label the notebook shows beside that cell. The sandbox's child numbers the answer
cells as the notebook does (:mod:`pendlab_grader.sandbox.child`), so the feedback's labels
match as well.
"""

from __future__ import annotations

import linecache
import traceback
from typing import Any

__all__ = ["where_raised"]


def _current_shell() -> Any:
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with Jupyter
        return None
    return get_ipython()


def where_raised(error: BaseException, shell: Any = None) -> str:
    """`` (In [4], line 3: return a[3])`` for the innermost frame of `error` that lies in a
    notebook cell of `shell` (default: the running IPython), or ``""`` if none does.

    Examples
    --------
    >>> where_raised(ValueError("outside any notebook"))
    ''
    """
    shell = _current_shell() if shell is None else shell
    cells = getattr(getattr(shell, "compile", None), "_filename_map", None) or {}
    found = None
    for frame, line in traceback.walk_tb(error.__traceback__):
        filename = frame.f_code.co_filename
        if filename in cells:
            found = (cells[filename], line, filename)
    if found is None:
        return ""
    count, line, filename = found
    source = linecache.getline(filename, line).strip()
    return f" (In [{count}], line {line}" + (f": {source})" if source else ")")
