"""What the exercise pages of the book show about a released notebook: its graded cells and links.

The pages compute these from the notebook in ``exercises/<id>/`` and from ``_config.yml``, so that
a change of points or of the course's repository shows up in the book without editing a page.

What each check runs is described once per assignment, in :data:`CHECKS`, and the page checks the
description against the course's grading code while the book is built: the graded cells and
their points against the released notebook and the registered checks, and the presets and the
number of unseen parameter sets against a run of each check (visible and hidden) with the
grader's own answers. A check that changes its cases without this description stops the build.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
import json
from collections.abc import Callable
from dataclasses import dataclass
from html import escape
from pathlib import Path
from urllib.parse import urlencode

import yaml
from IPython.display import Markdown

from pendlab import publishing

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


@dataclass(frozen=True)
class Check:
    """What one autograded test cell's check runs, in the words of its exercise page.

    Attributes
    ----------
    visible : tuple of str
        The presets the self-check (the visible test) uses.
    hidden_presets : tuple of str
        The presets only the grader adds.
    unseen : int
        How many parameter sets the grader draws besides the presets, per student.
    runs : str
        What the self-check calls and on which cases (poles, starts, limits, noise).
    hidden : str
        The cases the grader adds besides presets and parameter sets ("" if none).
    against : str
        What the answer is compared with, or which property it must have.
    uses : tuple of str
        Other graded functions that the graded one typically calls; the grader's versions of
        them stand in while it is graded.
    """

    visible: tuple[str, ...]
    hidden_presets: tuple[str, ...]
    unseen: int
    runs: str
    hidden: str
    against: str
    uses: tuple[str, ...] = ()


@dataclass(frozen=True)
class ByHand:
    """A cell a person grades."""

    what: str


def _caught(seconds: float = 15) -> str:
    return (
        f"caught in the course's one sense: the rod never falls and after {seconds:g} s it is "
        "upright and still (|φ| < 0.01 rad, |ω| < 0.05 rad/s)"
    )


#: Per assignment, in notebook order: what each graded cell's check runs.
CHECKS: dict[str, dict[str, Check | ByHand]] = {
    "01-nonlinear-model": {
        "invpend": Check(
            visible=("A", "B", "C"),
            hidden_presets=(),
            unseen=3,
            runs="`invpend(x, u, p)` at 8 random states x and forces u for each parameter set",
            hidden="",
            against="the grader's right-hand side of equation (11), to a relative 10⁻⁶",
        ),
        "simulate_open_loop": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=1,
            runs="`simulate_open_loop(p, x0, t)` for 4 s from φ0 = 0.1 rad, at rest",
            hidden="a start near hanging (φ0 = π − 0.3 rad, preset B) and a moving one (preset C)",
            against=(
                "the grader's own run: the time the rod falls (within 0.02 s), the energy "
                "where there is no friction, and the whole trajectory (to 10⁻³)"
            ),
            uses=("invpend",),
        ),
    },
    "02-state-feedback": {
        "place_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`place_gain(p, poles)` for the poles {−1, −2, −3, −4}",
            hidden="the poles {−1.5, −2.5, −3, −6}",
            against="the requested poles: the eigenvalues of A − BK of the upright linearisation",
        ),
        "lqr_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`lqr_gain(p, Q, R)` for Q = I₄, R = 1",
            hidden="the weights Q = diag(10, 1, 100, 1), R = 0.1",
            against="the LQR gain of the Riccati solution (`control.lqr`), to a relative 10⁻⁴",
        ),
    },
    "03-feedback-on-nonlinear": {
        "gains_on_nonlinear": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs=(
                "your `place_gain` for the poles {−1, −2, −3, −4} and your `lqr_gain` for "
                "Q = I₄, R = 1, in the grader's nonlinear model under u = −Kx from φ0 = 0.1 and "
                "0.2 rad"
            ),
            hidden="the start φ0 = −0.25 rad",
            against=f"each run must be {_caught()}; A − BK must be stable",
        ),
        "simulate_feedback": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs=(
                "`simulate_feedback(p, K, x0, t)` for 8 s from φ0 = 0.5 rad, with the grader's "
                "gain for the poles {−1, −2, −3, −4}"
            ),
            hidden=(
                "other starts, some moving, and the grader's LQR gain (Q = I₄, R = 1) on "
                "preset B and on the unseen parameters"
            ),
            against="the grader's own run of the nonlinear loop (to 10⁻³)",
        ),
        "catching_gain": Check(
            visible=("A", "C"),
            hidden_presets=("B",),
            unseen=2,
            runs=(
                "`catching_gain(p)` in the grader's nonlinear model from φ0 = 0.5, 0.9 and "
                "−0.9 rad, at rest"
            ),
            hidden="",
            against=f"A − BK must be stable and each run {_caught()}",
            uses=("place_gain", "lqr_gain"),
        ),
    },
    "04-saturation": {
        "simulate_saturated": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=1,
            runs=(
                "`simulate_saturated(p, K, x0, u_max, t)` for 10 s from φ0 = 0.15 rad with the "
                "grader's gain for the poles {−1, −2, −3, −4} and u_max = 2 N"
            ),
            hidden=(
                "the LQR gain (Q = I₄, R = 1), the limits 1, 3 and 5 N, other starts, and "
                "preset A once more"
            ),
            against=(
                "U must stay within ±u_max and be sat(−Kx) of your own X, and X must follow the "
                "grader's own run (to 10⁻³); a plant driven by the unsaturated −Kx is named"
            ),
        ),
        "largest_angle": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=1,
            runs="`largest_angle(p, K, u_max)` with the grader's LQR gain and u_max = 2 N",
            hidden="the gain for the poles {−1, −2, −3, −4} at 5 N, and the LQR gain at 3 N",
            against=(
                "the grader's own bisection — the lower end of the final interval, shorter than "
                f"0.001 rad, each start judged {_caught()} — within 0.01 rad + 2 %"
            ),
            uses=("simulate_saturated",),
        ),
        "interpretation": ByHand(
            "Your comparison of the two gains' largest angles on presets A and B, and of the "
            "bound the unstable mode sets at 2 N, with the reason: read by the instructor."
        ),
    },
    "05-observer": {
        "observability_matrix": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`observability_matrix(p)`",
            hidden="",
            against="[C; CA; CA²; CA³] of the upright linearisation (`control.obsv`), shape (8, 4)",
        ),
        "observer_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`observer_gain(p, poles)` for the poles {−5, −6, −7, −8}",
            hidden="the poles {−4, −4, −6, −6} (repeated) and {−10, −11, −12, −13}",
            against="the requested poles: the eigenvalues of A − LC, with L of shape (4, 2)",
        ),
        "observer_poles": Check(
            visible=(),
            hidden_presets=(),
            unseen=0,
            runs="`observer_poles(controller_poles)` for the controller poles {−1, −2, −3, −4}",
            hidden=(
                "slower and faster controller poles, and complex ones as LQR gives them "
                "({−1 ± 0.8j, −3.5 ± 1.2j})"
            ),
            against=(
                "the rule: four stable poles, complex ones in conjugate pairs, every one left "
                "of every controller pole"
            ),
        ),
    },
    "06-output-feedback": {
        "output_feedback_gains": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=1,
            runs=(
                "`output_feedback_gains(p)`, then the grader's own noisy nonlinear loop "
                "u = −K x̂ + w, y = C x + η with your K and L, for 8 s from φ0 = 0.1 rad, "
                "x̂(0) = 0, noise drawn with σ_w = 0.1 N, σ_η = (0.001 m, 0.001 rad)"
            ),
            hidden="",
            against=(
                "A − BK and A − LC stable, every observer pole left of every controller pole; "
                "over the last 3 s |r| < 0.1 m, |φ| < 0.02 rad and a small estimation error"
            ),
        ),
        "simulate_output_feedback": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=1,
            runs=(
                "`simulate_output_feedback(p, K, L, x0, t, w, eta)` for 4 s in steps of 0.02 s "
                "from φ0 = 0.1 rad, with the grader's placed gains (controller {−1, −2, −3, −4}, "
                "observer {−5, −6, −7, −8}) and noise σ_w = 0.1 N, σ_η = (0.001 m, 0.001 rad)"
            ),
            hidden="other starts and noise levels (σ_w from 0.05 to 0.2 N, other σ_η)",
            against=(
                "the grader's own run on the very same noise sequences: X, X̂ and U, to a "
                "relative 10⁻³"
            ),
        ),
        "kalman_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=1,
            runs=(
                "`kalman_gain(p, QN, RN)` for the intensities of noise with σ_w = 0.1 N, "
                "σ_η = (0.001 m, 0.001 rad), Δt = 0.02 s"
            ),
            hidden=(
                "other noise levels; the unseen parameters are drawn only where linear theory "
                "puts the Kalman gain clearly ahead of the placed observer"
            ),
            against=(
                "the steady-state Kalman gain (`control.lqe`, to a relative 10⁻³); then, on the "
                "same noise sequences, the placed loop's estimation error from 2 s on must be "
                "smaller with your L than with the observer placed at {−5, −6, −7, −8}"
            ),
        ),
    },
    "07-sampled-control": {
        "discretize": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`discretize(p, T)` for the sample period T = 0.1 s",
            hidden="T = 0.05 and 0.3 s, and periods drawn between 0.05 and 0.4 s",
            against=(
                "Φ = e^{AT} and Γ = ∫₀ᵀ e^{Aσ} dσ B of the upright linearisation, to a relative "
                "10⁻⁶; Euler's I + AT is named"
            ),
        ),
        "discrete_place_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`discrete_place_gain(p, T, poles)` for T = 0.1 s and the poles {−1, −2, −3, −4}",
            hidden="T = 0.2 and 0.05 s, drawn periods, and the poles {−1.5, −2.5, −3, −6}",
            against=(
                "the poles of Φ − ΓK_d must be e^{sT} of the requested poles s: K_d is compared "
                "with the one gain that puts them there (to a relative 10⁻⁴), or its poles with "
                "them (to 10⁻³); poles at 1 + sT and a gain placed for A − BK are named"
            ),
            uses=("discretize",),
        ),
        "discrete_lqr_gain": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=2,
            runs="`discrete_lqr_gain(p, T, Q, R)` for T = 0.1 s, Q = I₄, R = 1",
            hidden=(
                "T = 0.2 and 0.05 s, drawn periods, and the weights Q = diag(10, 1, 100, 1), "
                "R = 0.1"
            ),
            against=(
                "the gain of `control.dlqr` on the sampled model for Q_d = Q T, R_d = R T (the "
                "same as for Q and R unscaled), to a relative 10⁻⁴; the continuous LQR gain is "
                "named"
            ),
            uses=("discretize",),
        ),
        "simulate_sampled": Check(
            visible=("A",),
            hidden_presets=("B", "C"),
            unseen=1,
            runs=(
                "`simulate_sampled(p, K, x0, T, n)` for 50 samples of 0.1 s from φ0 = 0.2 rad, "
                "with the grader's gain placed for T at the images of {−1, −2, −3, −4}"
            ),
            hidden=(
                "the continuous placed gain at T = 0.05 s, the discrete LQR gain at 0.25 s, other "
                "starts, and a period drawn between 0.05 and 0.25 s — 5 s each"
            ),
            against=(
                "the grader's own sampled-data loop on the nonlinear model: X at every sample to "
                "10⁻³, and U[k] = −K X[:, k]; a force applied one sample late, or computed from "
                "x(t) between the samples, is named"
            ),
        ),
        "largest_sample_period": Check(
            visible=("A",),
            hidden_presets=("C",),
            unseen=2,
            runs=(
                "`largest_sample_period(p, poles, design)` for the poles {−1, −2, −3, −4}, the "
                "continuous design"
            ),
            hidden=(
                "the discrete design on presets A and C and on an unseen set, and the poles "
                "{−1.5, −2.5, −3, −6} emulated on another; the unseen sets have a rod that "
                "falls no faster than e^{6t}"
            ),
            against=(
                "the grader's own bisection — the lower end of the final interval, shorter than "
                f"0.001 s, each period judged {_caught()} from φ0 = 0.2 rad — within 0.005 s + 2 %"
            ),
            uses=("simulate_sampled", "discrete_place_gain"),
        ),
        "interpretation": ByHand(
            "Your comparison of the longest sample periods of the emulated and the discrete "
            "design on presets A and C, with the reasons each fails where it does: read by the "
            "instructor."
        ),
    },
    "08-swing-up": {
        "rod_energy": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=3,
            runs="`rod_energy(x, p)` hanging, upright and at 6 states of all angles and rates",
            hidden="",
            against=(
                "E = (2/3) m l² ω² + m g l cos φ to a relative 10⁻⁶; the point mass's "
                "(1/2) m l² ω², the whole system's energy and a reversed potential are named"
            ),
        ),
        "pumping_acceleration": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=3,
            runs="`pumping_acceleration(x, p)` at rest hanging and at 40 states of all angles",
            hidden="",
            against=(
                "a property, not one law: a ≠ 0 at rest hanging, |a| ≤ g, and wherever "
                "|Ê| ≥ 0.05 and |ω cos φ|/ω₀ ≥ 0.1 the energy moving towards E_up "
                "(a Ê ω cos φ > 0, since dE/dt = −m l a ω cos φ); a reversed sign is named"
            ),
            uses=("rod_energy",),
        ),
        "swing_up_force": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=3,
            runs="`swing_up_force(x, p, u_max)` at 30 states near the origin, u_max = 20 N",
            hidden="",
            against=(
                "|u| ≤ u_max, and where the force is within the limit the cart's acceleration "
                "it causes by (11) equals the grader's pumping law minus k_r r + k_v v for "
                "constants k_r, k_v > 0 (a least-squares fit, to 10⁻⁶); no centering and "
                "(M + m) a are named"
            ),
            uses=("pumping_acceleration",),
        ),
        "balancing_gain": Check(
            visible=("A",),
            hidden_presets=("B",),
            unseen=3,
            runs="`balancing_gain(p)`",
            hidden="",
            against=(
                "`control.dlqr` on the upright model sampled with a zero-order hold at 0.01 s, "
                "Q = diag(10, 1, 10, 1), R = 1, to a relative 10⁻⁴; the continuous LQR gain and "
                "a gain for u = +K x are named"
            ),
        ),
        "in_balancing_region": Check(
            visible=(),
            hidden_presets=(),
            unseen=0,
            runs=(
                "`in_balancing_region(x, K, u_max)` with preset A's balancing gain and "
                "u_max = 20 N, at 4 states at upright (two after whole turns) and 48 near it"
            ),
            hidden="the balancing gains of preset B and of 3 unseen parameter sets",
            against=(
                "every state at upright inside, and from every state it admits the balancing "
                "gain, clipped at ±20 N at 100 Hz, catching the rod (φ wrapped first); an "
                "unwrapped angle and a region too wide are named"
            ),
        ),
        "swing_up_controller": Check(
            visible=("A", "B"),
            hidden_presets=(),
            unseen=3,
            runs=(
                "`swing_up_controller(p, u_max)` with u_max = 20 N: the controller it returns, "
                "run from hanging at rest for 20 s at 100 Hz, the force held and clipped"
            ),
            hidden="",
            against=(
                "the requirement — within 20 s the rod within 0.05 rad of upright and the cart "
                "within 0.5 m, held for 2 s at every sample. In the grader your controller runs "
                "in the confined child; the run is replayed from the forces it reports and the "
                "controller is asked again at 40 samples drawn by the grader, so it must depend "
                "on the state alone. A controller asking more than u_max is told so"
            ),
            uses=("balancing_gain", "in_balancing_region", "swing_up_force"),
        ),
    },
}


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
            return function.__wrapped__(*args)  # the reference itself, outside its guard

        return recording

    namespace = {name: spy(f) for name, f in reference.REFERENCES[assignment].items()}
    checks_for(assignment)[grade_id].run(namespace, hidden=hidden)
    presets = {name for name, p in PRESETS.items() if p in seen}
    unseen = {p for p in seen if p not in PRESETS.values()}
    return presets, len(unseen)


def verify(assignment: str) -> None:
    """Check :data:`CHECKS` against the notebook, the registered checks and runs of them.

    Raises
    ------
    AssertionError
        Naming what the description says and what the grading code does.
    """
    from pendlab_grader import reference
    from pendlab_grader.base import checks_for

    described = CHECKS[assignment]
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


def _describe(assignment: str, grade_id: str, entry: Check, points: float) -> str:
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
        extra.append(f"{entry.unseen} unseen {sets} (masses, lengths, friction)")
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
    loops = [name for name in names if name in record["withheld"]]
    if loops and record["design_is_yours"]:
        text.append("`pendlab.simulate` is unavailable while it runs: the design is yours.")
    elif loops:
        text.append("`pendlab.simulate` is unavailable while it runs: the loop is yours.")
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


def what_is_graded(assignment: str) -> Markdown:
    """The graded cells of an assignment: points, and what each check runs and compares with.

    Checks the description against the grading code first (:func:`verify`) where the grader is
    installed, as it is where the book is built; a reader's environment has the course package
    alone, and the page is made from the data recorded for the self-checks.
    """
    if importlib.util.find_spec("pendlab_grader") is not None:
        verify(assignment)
    cells = {meta["grade_id"]: meta for meta in graded_cells(assignment)}
    lines = []
    for grade_id, entry in CHECKS[assignment].items():
        points = cells[grade_id].get("points") or 0
        if isinstance(entry, ByHand):
            lines.append(f"- **`{grade_id}`** ({_points(points)}, by hand). {entry.what}")
        else:
            lines.append(_describe(assignment, grade_id, entry, points))
    total = sum(cell.get("points") or 0 for cell in cells.values())
    return Markdown(
        f"{HIDDEN}\n\n{RULE}\n\n" + "\n".join(lines) + f"\n\nIn all: **{_points(total)}**."
    )


def points_table() -> Markdown:
    """The graded cells and points of every assignment, from the released notebooks."""
    rows = []
    total = 0.0
    for assignment in CHECKS:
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
