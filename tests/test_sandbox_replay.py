"""Cells run again for a new child (after a crash, or when a check asks for one) render no
figure, and the cells after them show theirs as before."""

from __future__ import annotations

import pytest
from test_sandbox_figures import FAST, LIMITS, pngs

from pendlab_grader.sandbox import Sandbox

pytestmark = pytest.mark.process

PLOT = "import matplotlib.pyplot as plt\nplt.plot([0, 1], [1, 0])\nplt.show()\nplotted = True"


def test_a_cell_after_a_crash_still_shows_its_figure_once_the_earlier_ones_ran_again():
    cells = [PLOT, "import os\nos._exit(3)", "plt.plot([2, 1])\nplt.show()"]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        shown = [len(pngs(result.outputs)) for result in box.cell_results]
        # the crash made the grader run the first cell again for the third: no image is kept of
        # that run, and the third cell's own figure is shown as Jupyter would show it
        assert shown == [1, 0, 1]
        assert box.restarts == 0  # a lost cell is not a restart


def test_a_new_child_holds_what_the_cells_made_and_nothing_of_the_calls():
    cells = [PLOT, "seen = []\ndef remember(x):\n    seen.append(x)\n    return len(seen)\n"]
    with Sandbox(cells, limits=LIMITS, timeouts=FAST) as box:
        ns = box.namespace()
        assert ns["remember"](1) == 1
        assert ns["remember"](2) == 2
        fresh = ns.fresh()
        assert fresh["plotted"] is True
        assert fresh["remember"](3) == 1
        assert box.restarts == 0
