"""The wheel the book serves to students holds the course package and nothing of the grader.

Every student installs this wheel, and some of them read every file they install: it must hold
no module of the grader (``pendlab_grader``), no source of the grader's version of any graded
function, and none of the ranges the hidden cases are drawn from.
"""

from __future__ import annotations

import inspect
import re
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from nbgrader_helpers import ROOT

import pendlab_grader.checks
import pendlab_grader.swing_up.controller
from pendlab import publishing
from pendlab_grader import reference
from pendlab_grader.assignments import ASSIGNMENTS, module_of
from pendlab_grader.swing_up import PARAMETER_RANGE

# Every test reads the wheel a module fixture builds with pip.
pytestmark = pytest.mark.process


@pytest.fixture(scope="module")
def wheel_texts(tmp_path_factory) -> dict[str, str]:
    """Every file of the served wheel, by name, as text."""
    wheel = publishing.build_wheel(ROOT, tmp_path_factory.mktemp("wheels"))
    with zipfile.ZipFile(wheel) as archive:
        return {
            name: archive.read(name).decode("utf-8", errors="replace")
            for name in archive.namelist()
        }


def _code_lines(function) -> list[str]:
    """The distinctive lines of a function's body: no decorator, signature or docstring."""
    source = textwrap.dedent(inspect.getsource(inspect.unwrap(function)))
    body = source.split('"""', 2)[-1] if '"""' in source else source.split(":\n", 1)[-1]
    return [line.strip() for line in body.splitlines() if len(line.strip()) >= 36]


def _answers():
    """The grader's versions of the graded functions, and the design functions behind them."""
    for functions in reference.REFERENCES.values():
        yield from functions.values()
    # Every function of each slice's answers (observed_loop, sampled_loop, zoh …), and the design.
    slices = [module_of(assignment, "answers") for assignment in ASSIGNMENTS]
    for module in [*slices, pendlab_grader.swing_up.controller]:
        for value in vars(module).values():
            if inspect.isfunction(value) and value.__module__ == module.__name__:
                yield value


class _RecordingGenerator:
    """A stand-in for numpy's Generator that remembers the bounds it was asked to draw from."""

    def __init__(self) -> None:
        self.bounds: list[tuple[float, float]] = []

    def uniform(self, low, high, size=None):
        self.bounds.append((float(low), float(high)))
        return np.full(size, low) if size is not None else low

    def choice(self, options):
        return options[0]


def _hidden_ranges() -> list[tuple[float, float]]:
    rng = _RecordingGenerator()
    pendlab_grader.checks.unseen_params(rng, 1)
    return [*rng.bounds, *(tuple(map(float, bounds)) for bounds in PARAMETER_RANGE.values())]


def test_the_wheel_holds_no_module_of_the_grader(wheel_texts):
    grader = [name for name in wheel_texts if "pendlab_grader" in name or "grading" in name]
    assert not grader, f"the served wheel holds the grader: {grader}"
    packages = {name.split("/")[0] for name in wheel_texts if not name.startswith("pendlab-")}
    assert packages == {"pendlab"}, packages
    importing = re.compile(
        r"^\s*(from|import)\s+pendlab_grader\b|import_module\(.pendlab_grader", re.M
    )
    for name, text in wheel_texts.items():
        assert not importing.search(text), f"{name} imports the grader"


def test_the_wheel_holds_no_source_of_any_answer(wheel_texts):
    answers = list(_answers())
    assert len(answers) > 27
    sources = {name: text for name, text in wheel_texts.items() if name.endswith(".py")}
    for function in answers:
        lines = _code_lines(function)
        for line in lines:
            holders = [name for name, text in sources.items() if line in text]
            assert not holders, f"{function.__qualname__}'s line {line!r} is in {holders}"


def test_the_wheel_holds_no_range_of_the_hidden_cases(wheel_texts):
    ranges = _hidden_ranges()
    assert len(ranges) >= 8
    for low, high in ranges:
        for spelling in (f"{low!r}, {high!r}", f"{low:g}, {high:g}"):
            holders = [name for name, text in wheel_texts.items() if f"({spelling})" in text]
            assert not holders, f"the hidden range ({spelling}) is in {holders}"


def test_the_wheel_is_only_the_course_package(wheel_texts):
    package = {
        path.relative_to(ROOT).as_posix()
        for path in (ROOT / "pendlab").rglob("*.py")
        if "__pycache__" not in path.parts
    }
    served = {name for name in wheel_texts if name.endswith(".py")}
    assert served == package
    assert not Path(ROOT / "pendlab" / "grading").exists()
