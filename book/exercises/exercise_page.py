"""What the exercise pages of the book show about a released notebook: its graded cells and links.

The pages compute these from the notebook in ``exercises/<id>/`` and from ``_config.yml``, so that
a change of points or of the course's repository shows up in the book without editing a page.
"""

from __future__ import annotations

import json
from html import escape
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


#: Colab opens a notebook straight from GitHub; the header's launch buttons leave Colab out because
#: it cannot open the book's MyST pages, but the exercise notebooks are ``.ipynb`` files it reads.
COLAB_URL = "https://colab.research.google.com"


def course_config() -> dict:
    """The book's ``_config.yml``: the course's repository and launch buttons."""
    return yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))


def pip_install_line() -> str:
    """The notebook line that installs pendlab from the course's repository (needed on Colab)."""
    repository = course_config()["repository"]["url"].rstrip("/")
    return f'%pip install "pendlab @ git+{repository}"'


def launch_urls(assignment: str) -> dict[str, str]:
    """The addresses that open the student notebook on Binder, Colab and the course's hub."""
    config = course_config()
    repository = config["repository"]["url"].rstrip("/")
    branch = config["repository"].get("branch", "main")
    buttons = config.get("launch_buttons", {})
    path = notebook_path(assignment).relative_to(ROOT).as_posix()
    owner_repo = repository.split("github.com/", 1)[-1]
    urls = {}
    if buttons.get("binderhub_url"):
        binder = buttons["binderhub_url"].rstrip("/")
        query = urlencode({"urlpath": f"lab/tree/{path}"})
        urls["Binder"] = f"{binder}/v2/gh/{owner_repo}/{branch}?{query}"
    urls["Colab"] = f"{COLAB_URL}/github/{owner_repo}/blob/{branch}/{path}"
    if buttons.get("jupyterhub_url"):
        hub = buttons["jupyterhub_url"].rstrip("/")
        folder = owner_repo.split("/")[-1]
        query = urlencode(
            {"repo": repository, "urlpath": f"lab/tree/{folder}/{path}", "branch": branch}
        )
        urls["the course's JupyterHub"] = f"{hub}/hub/user-redirect/git-pull?{query}"
    return urls


class LaunchLinks:
    """The launch links: HTML for the web page, Markdown for the PDF (which shows no HTML)."""

    def __init__(self, urls: dict[str, str], install: str) -> None:
        self.urls = urls
        self.install = install

    def _repr_html_(self) -> str:
        # Escaped exactly once: a Markdown link would be escaped again by the page's renderer,
        # and the JupyterHub's nbgitpuller would then read ``amp;urlpath`` instead of ``urlpath``.
        links = ", ".join(
            f'<a class="reference external" href="{escape(url)}">{escape(name)}</a>'
            for name, url in self.urls.items()
        )
        return (
            f"<p>Open the notebook on {links}.</p>\n"
            f"<p>{escape(COLAB_NOTE)}</p>\n"
            f'<pre class="colab-install"><code>{escape(self.install)}</code></pre>\n'
            f"<p>{escape(COLAB_AFTER)}</p>"
        )

    def _repr_markdown_(self) -> str:
        links = ", ".join(f"[{name}](<{url}>)" for name, url in self.urls.items())
        return (
            f"Open the notebook on {links}.\n\n{COLAB_NOTE}\n\n```\n{self.install}\n```\n\n"
            f"{COLAB_AFTER}"
        )


COLAB_NOTE = (
    "Binder installs pendlab when it starts the notebook. Colab does not: on Colab, the first "
    "cell to run is a new code cell at the top of the notebook containing"
)
COLAB_AFTER = (
    "which installs pendlab from the course's repository; then run the notebook's own cells "
    "from the top."
)


def launch_links(assignment: str) -> LaunchLinks:
    """Links that open the student notebook, and the line to run first on Colab."""
    return LaunchLinks(launch_urls(assignment), pip_install_line())
