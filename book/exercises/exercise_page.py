"""What the exercise pages of the book show about a released notebook: its graded cells and links.

The pages compute these from the notebook in ``exercises/<id>/`` and from ``_config.yml``, so that
a change of points or of the course's repository shows up in the book without editing a page.

What each check runs is described once per assignment, in its spec's ``PAGE`` (the grader's
``pendlab_grader.ex0N_*.spec``), and the page checks the description against the course's
grading code while the book is built: the graded cells and their points against the released
notebook and the registered checks, and the presets and the number of unseen parameter sets
against a run of each check (visible and hidden) with the grader's own answers. A check that
changes its cases without this description stops the build. Where the grader is not installed
(a reader's environment), the page shows what the self-checks' recorded data say.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
import json
from collections.abc import Callable
from html import escape
from pathlib import Path
from urllib.parse import urlencode

import yaml
from IPython.display import Markdown

from pendlab import publishing
from pendlab.withholding import SIMULATION, withheld

ROOT = Path(__file__).resolve().parents[2]


def notebook_path(assignment: str) -> Path:
    """The released student notebook ``exercises/<id>/<id>.ipynb``."""
    return ROOT / "exercises" / assignment / f"{assignment}.ipynb"


def graded_cells(assignment: str) -> list[dict]:
    """The nbgrader metadata of the notebook's graded cells, in notebook order."""
    notebook = json.loads(notebook_path(assignment).read_text(encoding="utf-8"))
    cells = (cell["metadata"].get("nbgrader", {}) for cell in notebook["cells"])
    return [meta for meta in cells if meta.get("grade") or meta.get("task")]


#: Colab opens a notebook straight from GitHub; the header's launch buttons leave Colab out because
#: it cannot open the book's MyST pages, but the exercise notebooks are ``.ipynb`` files it reads.
COLAB_URL = "https://colab.research.google.com"


def course_config() -> dict:
    """The book's ``_config.yml``: the course's repository and launch buttons."""
    return yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))


def pip_install_line() -> str:
    """The command that installs pendlab from the wheel the published book serves."""
    return f'pip install "{publishing.requirement(ROOT)}"'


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
            f'<pre class="pendlab-install"><code>{escape(self.install)}</code></pre>\n'
            f"<p>{escape(COLAB_AFTER)}</p>"
        )

    def _repr_markdown_(self) -> str:
        links = ", ".join(f"[{name}](<{url}>)" for name, url in self.urls.items())
        return (
            f"Open the notebook on {links}.\n\n{COLAB_NOTE}\n\n```\n{self.install}\n```\n\n"
            f"{COLAB_AFTER}"
        )


COLAB_NOTE = (
    "Binder installs pendlab when it starts the notebook, and on Colab the notebook's first "
    "cell installs it (quietly, in about a minute). In a Jupyter of your own, install it once, "
    "into the environment the notebook runs in:"
)
COLAB_AFTER = (
    "or follow the preface's three commands, which make that environment and start JupyterLab "
    "in it."
)


def launch_links(assignment: str) -> LaunchLinks:
    """Links that open the student notebook, and the line to run first on Colab."""
    return LaunchLinks(launch_urls(assignment), pip_install_line())


# --- what each check runs ----------------------------------------------------------------------


def _points(points: float) -> str:
    return f"{points:g} point" + ("" if points == 1 else "s")


def _names(presets: tuple[str, ...]) -> str:
    words = [f"preset {presets[0]}"] if len(presets) == 1 else []
    if len(presets) > 1:
        words = ["presets " + ", ".join(presets[:-1]) + f" and {presets[-1]}"]
    return words[0] if words else ""


def _recorded(assignment: str, grade_id: str, hidden: bool) -> tuple[set[str], int]:
    """The presets and the number of other parameter sets a check passes to the functions it
    grades, from a run of the check with the grader's own answers (public seed, not graded)."""
    from pendlab_grader import reference
    from pendlab_grader.base import checks_for
    from pendlab.params import PRESETS, Params

    seen: list[Params] = []

    def spy(function: Callable) -> Callable:
        def recording(*args):
            seen.extend(a for a in args if isinstance(a, Params))
            # The reference itself, outside its guard and outside the rules that withhold
            # pendlab's loops and helpers from a student's function.
            with withheld({}):
                return function.__wrapped__(*args)

        return recording

    namespace = {name: spy(f) for name, f in reference.REFERENCES[assignment].items()}
    checks_for(assignment)[grade_id].run(namespace, hidden=hidden)
    presets = {name for name, p in PRESETS.items() if p in seen}
    unseen = {p for p in seen if p not in PRESETS.values()}
    return presets, len(unseen)


def verify(assignment: str) -> None:
    """Check the spec's ``PAGE`` against the notebook, the registered checks and runs of them.

    Raises
    ------
    AssertionError
        Naming what the description says and what the grading code does.
    """
    from pendlab_grader import reference
    from pendlab_grader.base import checks_for

    from pendlab_grader.specs import ByHand

    described = page_of(assignment)
    cells = {meta["grade_id"]: meta for meta in graded_cells(assignment)}
    registered = checks_for(assignment)
    assert list(described) == list(cells), (
        f"{assignment}: the page describes {list(described)}, the notebook grades {list(cells)}"
    )
    for grade_id, entry in described.items():
        where = f"{assignment}/{grade_id}"
        if isinstance(entry, ByHand):
            assert grade_id not in registered, f"{where} is described by hand but autograded"
            continue
        check = registered[grade_id]
        assert check.points == cells[grade_id].get("points"), f"{where}: points differ"
        assert set(entry.uses) <= set(reference.REFERENCES[assignment]), f"{where}: uses"
        for hidden, presets, unseen in (
            (False, set(entry.visible), 0),
            (True, set(entry.visible) | set(entry.hidden_presets), entry.unseen),
        ):
            actual = _recorded(assignment, grade_id, hidden)
            assert actual == (presets, unseen), (
                f"{where} (hidden={hidden}) runs presets {sorted(actual[0])} and {actual[1]} "
                f"unseen parameter sets; the page says {sorted(presets)} and {unseen}"
            )


def public_record(assignment: str) -> dict:
    """What the course package knows of an assignment's checks: the data its self-checks read,
    recorded from the grader at release (``pendlab/selfcheck/cases/``)."""
    record = importlib.resources.files("pendlab.selfcheck") / "cases" / f"{assignment}.json"
    return json.loads(record.read_text(encoding="utf-8"))


def _describe(assignment: str, grade_id: str, entry, points: float) -> str:
    record = public_record(assignment)
    (check,) = [check for check in record["checks"] if check["grade_id"] == grade_id]
    names = check["names"]
    on = _names(entry.visible)
    visible = f"{entry.runs}" + (f", on {on}" if on else "")
    extra = []
    if entry.hidden_presets:
        extra.append(_names(entry.hidden_presets))
    if entry.unseen:
        sets = "parameter set" if entry.unseen == 1 else "parameter sets"
        extra.append(f"{entry.unseen} unseen {sets} ({unseen_range(assignment)})")
    if entry.hidden:
        extra.append(entry.hidden)
    text = [
        f"- **`{grade_id}`** ({_points(points)}, automatic). *Self-check:* {visible}.",
        f"*Graded:* the self-check's cases and also {'; '.join(extra)}."
        if extra
        else "*Graded:* the self-check's cases.",
        f"*Judged by:* {entry.against}.",
    ]
    if entry.uses:
        uses = " or ".join(f"`{name}`" for name in entry.uses)
        text.append(f"Where it calls your {uses}, the grader's version stands in.")
    rules = [record["withheld"][name] for name in names if name in record["withheld"]]
    loops = [r for r in rules if isinstance(r, str) or SIMULATION in r]
    helpers = [f"`pendlab.{h}`" for r in rules if not isinstance(r, str) for h in r if h != SIMULATION]
    if loops and record["design_is_yours"]:
        text.append("`pendlab.simulate` is unavailable while it runs: the design is yours.")
    elif loops:
        text.append("`pendlab.simulate` is unavailable while it runs: the loop is yours.")
    if helpers:
        text.append(f"{' and '.join(helpers)} is unavailable while it runs: compute it yourself.")
    return " ".join(text)


#: The rule of every check, as the pages and the instructors' chapter state it.
RULE = (
    "**Each check grades one function.** Where the graded function calls another graded "
    "function of yours, the grader's version of that other one is used while the check runs, "
    "so a mistake costs only its own cell's points. Where the exercise asks you to build a loop, "
    "pendlab's own simulation (`pendlab.simulate`) is unavailable while that function is graded "
    "— in the grader and in your self-check alike."
)

HIDDEN = (
    "The self-check runs the visible cases; when you hand in, the grader runs them again and "
    "adds hidden ones: the other presets, unseen parameter sets and noise sequences — drawn "
    "for each student from a course secret while grading, so nobody can know them in advance "
    "(a `hidden=True` self-check in your own notebook runs the visible cases only) — and "
    "other poles, weights, limits and starts. Write your functions for any `p`."
)


def unseen_range(assignment: str) -> str:
    """The range the grader draws `assignment`'s unseen parameter sets from, in words."""
    from pendlab_grader.assignments import spec
    from pendlab_grader.checks import unseen_in_words

    return getattr(spec(assignment), "UNSEEN_IN_WORDS", None) or unseen_in_words()


def page_of(assignment: str) -> dict:
    """What each graded cell of `assignment` runs, from its spec (where the grader is installed)."""
    from pendlab_grader.assignments import spec

    return spec(assignment).PAGE


#: What the page says where the grader is not installed, in place of the hidden cases.
WITHOUT_THE_GRADER = (
    "The cases each check adds when it grades are listed on this page in the published book, "
    "which is built where the course's grader is installed."
)


def _from_the_record(assignment: str, grade_id: str, points: float) -> str:
    (check,) = [c for c in public_record(assignment)["checks"] if c["grade_id"] == grade_id]
    return f"- **`{grade_id}`** ({_points(points)}, automatic). Its check: {check['description']}."


def what_is_graded(assignment: str) -> Markdown:
    """The graded cells of an assignment: points, and what each check runs and compares with.

    Checks the description against the grading code first (:func:`verify`) where the grader is
    installed, as it is where the book is built; a reader's environment has the course package
    alone, and the page is made from the data recorded for the self-checks, and says so.
    """
    cells = {meta["grade_id"]: meta for meta in graded_cells(assignment)}
    total = sum(cell.get("points") or 0 for cell in cells.values())
    if importlib.util.find_spec("pendlab_grader") is None:
        recorded = {check["grade_id"] for check in public_record(assignment)["checks"]}
        lines = [
            _from_the_record(assignment, grade_id, meta.get("points") or 0)
            if grade_id in recorded
            else f"- **`{grade_id}`** ({_points(meta.get('points') or 0)}, by hand)."
            for grade_id, meta in cells.items()
        ]
        return Markdown(
            f"{HIDDEN}\n\n{RULE}\n\n" + "\n".join(lines) + f"\n\n{WITHOUT_THE_GRADER} "
            f"In all: **{_points(total)}**."
        )
    from pendlab_grader.specs import ByHand

    verify(assignment)
    lines = []
    for grade_id, entry in page_of(assignment).items():
        points = cells[grade_id].get("points") or 0
        if isinstance(entry, ByHand):
            lines.append(f"- **`{grade_id}`** ({_points(points)}, by hand). {entry.what}")
        else:
            lines.append(_describe(assignment, grade_id, entry, points))
    return Markdown(
        f"{HIDDEN}\n\n{RULE}\n\n" + "\n".join(lines) + f"\n\nIn all: **{_points(total)}**."
    )


def points_table() -> Markdown:
    """The graded cells and points of every assignment, from the released notebooks."""
    rows = []
    total = 0.0
    released = sorted(path.name for path in (ROOT / "exercises").iterdir() if path.is_dir())
    for assignment in released:
        cells = graded_cells(assignment)
        parts = []
        for meta in cells:
            by_hand = meta.get("cell_type") != "code" or meta.get("solution")
            parts.append(
                f"`{meta['grade_id']}` {meta.get('points') or 0:g}"
                + (" (by hand)" if by_hand else "")
            )
        points = sum(meta.get("points") or 0 for meta in cells)
        total += points
        rows.append(f"| `{assignment}` | {', '.join(parts)} | {points:g} |")
    return Markdown(
        "| assignment | graded cells and their points | points |\n|---|---|---|\n"
        + "\n".join(rows)
        + f"\n| **all assignments** | | **{total:g}** |"
    )
