"""What one notebook may cost the grader, whatever its cells do.

A cell that kills the child made the grader run all the earlier cells again in a fresh one, so
cells that sleep alternating with cells that exit cost time growing with the square of their
number: 94 s with 5 s sleeps against 0.2 s for an honest notebook, and about a day of a batch
worker for fifty cells near the cell timeout. Now a notebook has one wall-clock budget for its
cells, their replays and its checks' calls (``Timeouts.notebook_timeout``); what runs out of it
is stopped, what it earned before is kept. The cells before a crash are replayed for the first
two crashing cells only, and at most ``MAX_CELLS`` answer cells run.
"""

from __future__ import annotations

import collections
import time

import pytest
from nbgrader_helpers import SOLUTIONS, nbgrader_cells, notebook_path, read

from pendlab_grader import ASSIGNMENTS
from pendlab_grader.sandbox import ResourceLimits, Sandbox, StudentError, Timeouts
from pendlab_grader.sandbox.forkserver import Forkserver
from pendlab_grader.sandbox.parent import LOSSES_REPLAYED, MAX_CELLS

LIMITS = ResourceLimits(memory_bytes=2 * 1024**3)
SLEEP = "import time\ntime.sleep(0.5)\n"
EXIT = "import os\nos._exit(0)\n"
#: What a notebook may overrun its budget by: the last child's start and stop.
MARGIN = 3.0


@pytest.fixture(scope="module")
def forks():
    """Children forked from a template that has imported the course, as the grader has them."""
    with Forkserver() as held:
        held.take(LIMITS, True).close()  # the template's own start is not any notebook's
        yield held


def timeouts(budget: float) -> Timeouts:
    return Timeouts(cell_timeout=5.0, call_timeout=20.0, notebook_timeout=budget)


@pytest.mark.process
def test_sleeps_and_crashes_in_turn_end_within_the_budget(forks):
    cells = ["def earned():\n    return 1\n", *[SLEEP, EXIT] * 20]
    started = time.monotonic()
    with Sandbox(cells, limits=LIMITS, timeouts=timeouts(4.0), spares=forks) as box:
        errors = [(result.error or {}).get("evalue", "") for result in box.cell_results[1:]]
        stopped = [n for n, error in enumerate(errors) if "it was stopped here" in error]
        assert len(stopped) == 1, errors
        budget = "this notebook used its budget of 4 s for its cells, their runs again"
        assert errors[stopped[0]].startswith(budget)
        assert all(error.startswith(f"not run: {budget}") for error in errors[stopped[0] + 1 :])
        with pytest.raises(StudentError, match=f"not called: {budget}"):
            box.namespace()["earned"]()
    assert time.monotonic() - started < 4.0 + MARGIN


class Counted(Sandbox):
    """A sandbox that counts how often each cell is sent to a child."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.runs: collections.Counter[int] = collections.Counter()
        self.replays: collections.Counter[int] = collections.Counter()

    def _exec(self, index: int, *, replay: bool = False) -> dict:
        self.runs[index] += 1
        self.replays[index] += replay
        return super()._exec(index, replay=replay)


@pytest.mark.process
def test_the_cells_before_a_crash_are_replayed_for_two_crashes_then_no_more(forks):
    cells = [
        "x = 1",
        EXIT,
        "y = x + 1",
        EXIT,
        "z = y + 1",
        EXIT,
        "w = z + 1",
        "def later():\n    return 7\n",
        "def leave():\n    import os\n    os._exit(0)\n",
    ]
    with Counted(cells, limits=LIMITS, timeouts=timeouts(60.0), spares=forks) as box:
        names = [result.error["ename"] if result.error else None for result in box.cell_results]
        crashed = "CellError"
        assert names == [None, crashed, None, crashed, None, crashed, "NameError", None, None]
        assert LOSSES_REPLAYED == 2
        # Run, then replayed after the first two crashes, not after the third and fourth.
        assert [box.runs[index] for index in (0, 2, 4, 6, 7, 8)] == [3, 2, 1, 1, 1, 1]
        # every run but the first is a replay, whose outputs (and figures) are not kept
        assert [box.replays[index] for index in (0, 2, 4, 6, 7, 8)] == [2, 1, 0, 0, 0, 0]
        why = box.cell_results[6].error["evalue"]
        assert why.startswith("name 'z' is not defined — your code stopped the grader's Python")
        assert "3 times (In [2], In [4], In [6])" in why
        assert "no longer runs the cells before a stop again" in why
        assert "what they defined is gone" in box.cell_results[6].error["traceback"][-1]
        ns = box.namespace()
        with pytest.raises(StudentError, match=r"`z` is not defined here: your code stopped"):
            ns["z"]
        # A call that loses the child counts no crash: each check's fresh child runs the cells
        # after the last crashing cell again, as the cells left it, and never those before.
        for _ in range(3):
            box.ensure_alive()
            ns = box.namespace()
            assert ns["later"]() == 7
            with pytest.raises(StudentError, match="exited"):
                ns["leave"]()
        assert box.restarts == 2
        assert [box.runs[index] for index in (0, 2, 4, 7, 8)] == [3, 2, 1, 3, 3]


@pytest.mark.process
def test_a_check_past_the_budget_is_stopped_and_what_was_earned_before_is_kept(forks):
    cells = ["import time\ndef quick():\n    return 1\ndef slow():\n    time.sleep(30)\n"]
    with Sandbox(cells, limits=LIMITS, timeouts=timeouts(3.0), spares=forks) as box:
        assert box.namespace()["quick"]() == 1
        box.ensure_alive()
        started = time.monotonic()
        with pytest.raises(StudentError, match=r"used its budget of 3 s.*stopped") as raised:
            box.namespace()["slow"]()
        assert type(raised.value).__name__ == "TimeoutError"
        assert time.monotonic() - started < 3.0 + MARGIN  # not the call timeout, 20 s
        # The grading goes on: no child is started for the next check, which fails at once.
        box.ensure_alive()
        assert box.restarts == 0
        with pytest.raises(StudentError, match="not called: this notebook used its budget"):
            box.namespace()["quick"]()


@pytest.mark.process
def test_cells_past_the_cap_are_not_run_and_say_why(forks):
    cells = [f"x{n} = {n}" for n in range(MAX_CELLS + 2)]
    with Sandbox(cells, limits=LIMITS, timeouts=timeouts(60.0), spares=forks) as box:
        assert [result.error for result in box.cell_results[:MAX_CELLS]] == [None] * MAX_CELLS
        for result in box.cell_results[MAX_CELLS:]:
            assert result.error["evalue"].startswith(
                f"not run: a notebook may have at most {MAX_CELLS} code cells besides its tests"
            )
        ns = box.namespace()
        assert ns[f"x{MAX_CELLS - 1}"] == MAX_CELLS - 1
        with pytest.raises(KeyError):
            ns[f"x{MAX_CELLS}"]


def test_the_cap_is_far_above_the_cells_a_solution_has():
    for assignment in ASSIGNMENTS:
        nb = read(notebook_path(SOLUTIONS, assignment))
        tests = {id(cell) for cell in nbgrader_cells(nb, grade=True, solution=False)}
        answers = [c for c in nb.cells if c.cell_type == "code" and id(c) not in tests]
        assert len(answers) * 10 <= MAX_CELLS, assignment
