"""Where the course is published, and the lines that install pendlab from there.

The book is published at one address, ``html: baseurl:`` in the course's ``_config.yml``, and
``make book`` serves pendlab's wheel with it, under :data:`WHEEL_FOLDER`. Every install line the
course shows — the preface's three commands, the exercise pages, the notebooks' set-up cell and
Binder's requirements — is made here from that one setting and the version in
``pyproject.toml``, so that moving the book moves them all.

This module is for building the course (the book, ``make release``); a student's notebook never
imports it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from urllib.parse import urlsplit

__all__ = [
    "SETUP_CELL_ID",
    "WHEEL_FOLDER",
    "book_address",
    "build_wheel",
    "requirement",
    "setup_cell_source",
    "student_commands",
    "version",
    "wheel_name",
    "wheel_url",
]

#: The folder of the built book that holds the wheel (Sphinx's static files are served as-is).
WHEEL_FOLDER = "_static/wheels"

#: The grade_id of the notebooks' first code cell, which installs pendlab on Colab.
SETUP_CELL_ID = "install-pendlab"

#: What a wheel is built from: the package and the files its metadata names.
_WHEEL_SOURCES = ("pendlab", "pyproject.toml", "README.md")


def _config(root: Path) -> dict:
    import yaml  # the book's and the grader's environments have it; a student's does not need it

    path = Path(root) / "_config.yml"
    if not path.is_file():
        raise ValueError(f"{path} does not exist: expected the course's top folder")
    return yaml.safe_load(path.read_text(encoding="utf-8")) or {}


def book_address(root: Path | str) -> str:
    """The book's published address, ``html: baseurl:`` of ``_config.yml``, ending in ``/``.

    Raises
    ------
    ValueError
        If the setting is missing or is not an ``http(s)://`` address.
    """
    address = (_config(Path(root)).get("html") or {}).get("baseurl")
    if not isinstance(address, str) or not address.strip():
        raise ValueError(
            "_config.yml sets no html: baseurl: — the address the book is published at, "
            "e.g. https://<owner>.github.io/<repository>/"
        )
    parts = urlsplit(address.strip())
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise ValueError(
            f"html: baseurl: in _config.yml must be an http(s) address, not {address!r}"
        )
    return address.strip().rstrip("/") + "/"


def version(root: Path | str) -> str:
    """pendlab's version, as ``pyproject.toml`` gives it."""
    project = tomllib.loads((Path(root) / "pyproject.toml").read_text(encoding="utf-8"))
    return project["project"]["version"]


def wheel_name(root: Path | str) -> str:
    """The wheel's file name (pure Python: one wheel serves every platform)."""
    return f"pendlab-{version(root)}-py3-none-any.whl"


def wheel_url(root: Path | str) -> str:
    """Where the published book serves the wheel."""
    return f"{book_address(root)}{WHEEL_FOLDER}/{wheel_name(root)}"


def requirement(root: Path | str, *, student: bool = True, url: str | None = None) -> str:
    """The pip requirement of pendlab from the book's wheel, with the ``student`` extra or not.

    The extra brings JupyterLab and the kernel; Colab and Binder have their own, so their lines
    leave it out. `url` replaces the published address (the tests serve the wheel locally).
    """
    extra = "[student]" if student else ""
    return f"pendlab{extra} @ {url or wheel_url(root)}"


def student_commands(root: Path | str, system: str, *, url: str | None = None) -> list[str]:
    """The preface's three commands for `system` (``"windows"`` or ``"unix"``, macOS and Linux).

    A virtual environment ``pendlab-env`` in the current folder, pendlab with the ``student``
    extra installed into it by its own pip, and JupyterLab started from it. The environment's
    programs are called by their paths, so nothing has to be activated (on Windows, activating
    needs a changed execution policy in PowerShell).
    """
    if system == "windows":
        python, bin_ = "py", "pendlab-env\\Scripts\\"
    elif system == "unix":
        python, bin_ = "python3", "pendlab-env/bin/"
    else:
        raise ValueError(f"system must be 'windows' or 'unix', not {system!r}")
    return [
        f"{python} -m venv pendlab-env",
        f'{bin_}python -m pip install "{requirement(root, url=url)}"',
        f"{bin_}jupyter lab",
    ]


_SETUP_CELL = """\
# pendlab, the course's package. On Colab this cell installs it (quietly, in about a minute);
# elsewhere it says what to install, once, as the book's preface shows.
import importlib.util
import subprocess
import sys

PENDLAB_WHEEL = "{url}"
if importlib.util.find_spec("pendlab") is None:
    if "google.colab" not in sys.modules:
        raise ModuleNotFoundError(
            "pendlab is not installed in this notebook's environment: install it with "
            f'pip install "pendlab[student] @ {{PENDLAB_WHEEL}}" and restart the kernel'
        )
    pip = [sys.executable, "-m", "pip", "install", "--quiet", f"pendlab @ {{PENDLAB_WHEEL}}"]
    subprocess.run(pip, check=True)"""


def setup_cell_source(root: Path | str) -> str:
    """The source of the notebooks' set-up cell, :data:`SETUP_CELL_ID`, for this course.

    Where pendlab is importable (a student's environment, Binder, the grader) it does nothing.
    On Colab, recognised by its ``google.colab`` module, it installs pendlab from the book's
    wheel (without the ``student`` extra: Colab has its own Jupyter); anywhere else it raises
    ``ModuleNotFoundError`` with the one command to run. ``make release`` writes it.
    """
    return _SETUP_CELL.format(url=wheel_url(root))


def build_wheel(root: Path | str, destination: Path | str) -> Path:
    """Build pendlab's wheel from `root` into `destination`; return its path.

    The build runs in a copy of the package, so that it leaves no ``build/`` folder in the course
    and takes no stray files (caches, an instructor's scratch files) into the wheel.
    """
    root, destination = Path(root), Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    with tempfile.TemporaryDirectory(prefix="pendlab-wheel-") as scratch:
        source = Path(scratch) / "source"
        source.mkdir()
        for name in _WHEEL_SOURCES:
            if (root / name).is_dir():
                shutil.copytree(root / name, source / name, ignore=ignore)
            else:
                shutil.copy2(root / name, source / name)
        built = subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", scratch, source],
            capture_output=True,
            text=True,
            check=False,
        )
        if built.returncode != 0:
            raise RuntimeError(f"building pendlab's wheel failed:\n{built.stderr[-3000:]}")
        wheel = Path(scratch) / wheel_name(root)
        if not wheel.is_file():
            found = sorted(p.name for p in Path(scratch).glob("*.whl"))
            raise RuntimeError(f"expected {wheel.name} from the build, found {found}")
        target = destination / wheel.name
        shutil.copy2(wheel, target)
    return target
