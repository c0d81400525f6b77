"""The Binder environment installs what pendlab needs to run."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def requirement_name(line: str) -> str:
    return re.split(r"[<>=!~\[; ]", line.strip(), maxsplit=1)[0].lower()


def test_binder_requirements_cover_the_runtime_dependencies():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    needed = {requirement_name(dep) for dep in project["dependencies"]}
    lines = (ROOT / "binder" / "requirements.txt").read_text().splitlines()
    listed = {requirement_name(line) for line in lines if line.strip() and not line.startswith("#")}
    assert needed <= listed, f"binder/requirements.txt lacks {sorted(needed - listed)}"
    assert "jupytext" in listed  # the chapters are MyST Markdown


def test_binder_post_build_installs_the_package():
    post_build = ROOT / "binder" / "postBuild"
    assert post_build.stat().st_mode & 0o111, "postBuild must be executable"
    assert "pip install --no-deps ." in post_build.read_text()
