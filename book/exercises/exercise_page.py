"""What the exercise pages of the book show about a released notebook: its graded cells and links.

The pages compute these from the notebook in ``exercises/<id>/`` and from ``_config.yml``, so that
a change of points or of the course's repository shows up in the book without editing a page.
"""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import urlencode

import yaml
from IPython.display import Markdown

ROOT = Path(__file__).resolve().parents[2]


def notebook_path(assignment: str) -> Path:
    """The released student notebook ``exercises/<id>/<id>.ipynb``."""
    return ROOT / "exercises" / assignment / f"{assignment}.ipynb"


def graded_cells(assignment: str) -> list[dict]:
    """The nbgrader metadata of the notebook's graded cells, in notebook order."""
    notebook = json.loads(notebook_path(assignment).read_text(encoding="utf-8"))
    cells = (cell["metadata"].get("nbgrader", {}) for cell in notebook["cells"])
    return [meta for meta in cells if meta.get("grade") or meta.get("task")]


def grading_table(assignment: str) -> Markdown:
    """A table of the graded cells: what each is, how it is graded and its points."""
    rows = []
    total = 0
    for meta in graded_cells(assignment):
        automatic = meta.get("cell_type") == "code" and not meta.get("solution")
        how = "automatically, by its test cell" if automatic else "by the instructor"
        points = meta.get("points") or 0
        total += points
        rows.append(f"| `{meta['grade_id']}` | {how} | {points:g} |")
    return Markdown(
        "| graded cell | graded | points |\n|---|---|---|\n"
        + "\n".join(rows)
        + f"\n| **total** | | **{total:g}** |"
    )


def launch_links(assignment: str) -> Markdown:
    """Links that open the student notebook on Binder, Colab and the course's JupyterHub."""
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    repository = config["repository"]["url"].rstrip("/")
    branch = config["repository"].get("branch", "main")
    buttons = config.get("launch_buttons", {})
    path = notebook_path(assignment).relative_to(ROOT).as_posix()
    owner_repo = repository.split("github.com/", 1)[-1]
    links = []
    if buttons.get("binderhub_url"):
        binder = buttons["binderhub_url"].rstrip("/")
        links.append(f"[Binder]({binder}/v2/gh/{owner_repo}/{branch}?urlpath=lab/tree/{path})")
    if buttons.get("colab_url"):
        colab = buttons["colab_url"].rstrip("/")
        links.append(f"[Colab]({colab}/github/{owner_repo}/blob/{branch}/{path})")
    if buttons.get("jupyterhub_url"):
        hub = buttons["jupyterhub_url"].rstrip("/")
        folder = owner_repo.split("/")[-1]
        query = urlencode(
            {"repo": repository, "urlpath": f"lab/tree/{folder}/{path}", "branch": branch}
        )
        links.append(f"[the course's JupyterHub]({hub}/hub/user-redirect/git-pull?{query})")
    return Markdown("Open the notebook on " + ", ".join(links) + ".")
