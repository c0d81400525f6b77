"""The Binder environment installs pendlab from the wheel the published book serves."""

from pathlib import Path

from pendlab import publishing

ROOT = Path(__file__).resolve().parents[1]


def requirements() -> list[str]:
    lines = (ROOT / "binder" / "requirements.txt").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def test_binder_installs_pendlab_from_the_books_wheel():
    # The wheel brings pendlab's own dependencies; Binder brings Jupyter.
    assert publishing.requirement(ROOT, student=False) in requirements()


def test_binder_opens_the_myst_chapters_as_notebooks():
    assert any(line.startswith("jupytext") for line in requirements())


def test_nothing_else_installs_pendlab_on_binder():
    # A postBuild installing the repository's checkout would shadow the published wheel.
    assert not (ROOT / "binder" / "postBuild").exists()
