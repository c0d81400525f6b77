"""The course's nbgrader configuration fails closed: without the sandboxed grader, nothing runs.

nbgrader reads a configuration file that raises as if it were empty, and then autogrades in a
plain kernel, where a submission can write the gradebook. The course's file stops nbgrader instead.
"""

from __future__ import annotations

import os
import subprocess
import sys

import nbformat
import pytest
from nbgrader_helpers import ROOT


def _nbgrader(course, *args):
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    return subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), "nbgrader"), *args],
        cwd=course,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.process
@pytest.mark.parametrize("broken", ["import", "configure"])
def test_nbgrader_stops_when_the_sandboxed_grader_cannot_be_installed(tmp_path, broken):
    # The grader missing from the environment, or failing as it installs itself.
    poison = {
        "import": "import sys\nsys.modules['pendlab_grader.autograde'] = None\n",
        "configure": (
            "import pendlab_grader.autograde as _grader\n"
            "def _fail(c):\n    raise RuntimeError('broken on purpose')\n"
            "_grader.configure = _fail\n"
        ),
    }[broken]
    config = (ROOT / "nbgrader_config.py").read_text()
    (tmp_path / "nbgrader_config.py").write_text(poison + config)
    marker = tmp_path / "ran"
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(f"open({str(marker)!r}, 'w').write('ran')")]
    folder = tmp_path / "submitted" / "mallory" / "01-nonlinear-model"
    folder.mkdir(parents=True)
    nbformat.write(nb, folder / "01-nonlinear-model.ipynb")
    done = _nbgrader(tmp_path, "autograde", "01-nonlinear-model", "--force")
    assert done.returncode != 0
    assert "sandboxed grader could not be installed" in done.stdout + done.stderr
    assert not marker.exists()
    assert not (tmp_path / "autograded").exists()
