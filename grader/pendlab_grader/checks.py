"""Helpers the graded checks share: calling a student's function, reading its answer, references.

Every helper turns whatever a student's code returns or raises into a :class:`CheckFailed` whose
message names the function and says what was expected, never the expected values; the readers
and the pole comparisons are the course package's (:mod:`pendlab.selfcheck.reading`,
:mod:`pendlab.selfcheck.poles`). The grader's own references are computed here with pendlab's
model (:mod:`pendlab.model`) and scipy.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendlab import criteria, simulation
from pendlab.model import linearize
from pendlab.params import GRAVITY, PRESETS, Params, as_params
from pendlab.selfcheck import reading
from pendlab.selfcheck.poles import FASTER_RULE, observer_is_faster, poles_match
from pendlab.simulation.reference import FOLLOW_SWINGS, Stops

from .base import CheckFailed

# The answer readers and pole comparisons are the course package's, which the students'
# self-checks use too. The readers raise its CheckFailed; the grader's checks raise their own,
# so they get them as that one (until the grader's CheckFailed is the course package's).
as_array, as_observer_gain, as_trajectory, call, gain_answer = reading.raising_as(
    CheckFailed,
    reading.as_array,
    reading.as_observer_gain,
    reading.as_trajectory,
    reading.call,
    reading.gain_answer,
)

__all__ = [
    "CAUGHT_IN_WORDS",
    "FASTER_RULE",
    "FROM_P",
    "as_array",
    "as_observer_gain",
    "as_trajectory",
    "call",
    "catch_outcome",
    "converges",
    "describe",
    "diagnosed",
    "drawn_poles",
    "drawn_weights",
    "gain_answer",
    "linear_model",
    "observer_is_faster",
    "parameter_sets",
    "poles_match",
    "reference_run",
    "rng_for",
    "signed",
    "unseen_in_words",
    "unseen_params",
]


#: The advice for an answer computed for preset A and used for every p; it names no case.
FROM_P = "compute it from p instead of using numbers"


def diagnosed(message: str) -> CheckFailed:
    """The failure for a diagnosis `message`; one that ends in :data:`FROM_P` carries it as its
    hint, which a hidden case's feedback shows in place of the message."""
    return CheckFailed(message, hint=FROM_P if message.endswith(FROM_P) else "")


def rng_for(label: str) -> np.random.Generator:
    """The generator a check draws its unseen cases from, for one `label`.

    While the sandboxed grader grades a submission, the draws are keyed by the course secret,
    the assignment, the label and the student (:mod:`pendlab_grader.secret`): cases of the
    student's own, the same at a regrade, unknown without the secret. Anywhere else — a
    self-check with ``hidden=True`` in the student's kernel, the book — they come from a public
    seed made from the label alone: the same cases everywhere, and *not* the graded ones.
    """
    from .secret import keyed_rng

    keyed = keyed_rng(label)
    return keyed if keyed is not None else np.random.default_rng(zlib.crc32(label.encode()))


#: The ranges unseen parameter sets are drawn from, uniformly: cart mass M [kg], rod mass m [kg],
#: length l [m]; the friction b [N s/m] is absent or drawn from its range, as often.
UNSEEN_RANGE = {"M": (0.3, 2.0), "m": (0.05, 1.5), "l": (0.2, 1.5), "b": (0.5, 8.0)}


def unseen_params(rng: np.random.Generator, n: int) -> list[Params]:
    """`n` parameter sets none of the presets has: other masses, lengths and frictions
    (:data:`UNSEEN_RANGE`), the presets' gravity."""
    ranges = UNSEEN_RANGE
    return [
        Params(
            M=rng.uniform(*ranges["M"]),
            m=rng.uniform(*ranges["m"]),
            l=rng.uniform(*ranges["l"]),
            g=GRAVITY,
            b=rng.choice([0.0, rng.uniform(*ranges["b"])]),
        )
        for _ in range(n)
    ]


def unseen_in_words() -> str:
    """:data:`UNSEEN_RANGE` as the exercise pages and notebooks state it."""
    r = {name: tuple(f"{v:g}" for v in bounds) for name, bounds in UNSEEN_RANGE.items()}
    return (
        f"M {r['M'][0]}–{r['M'][1]} kg, m {r['m'][0]}–{r['m'][1]} kg, "
        f"l {r['l'][0]}–{r['l'][1]} m, friction b = 0 or {r['b'][0]}–{r['b'][1]} N s/m"
    )


def signed(rng: np.random.Generator, low: float, high: float) -> float:
    """A magnitude drawn between `low` and `high`, with a drawn sign."""
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(low, high))


def drawn_poles(
    rng: np.random.Generator,
    fastest: float,
    slowest: float,
    spacing: float = 0.4,
    *,
    pairs: bool = False,
) -> tuple[float, ...]:
    """Four real poles drawn between −`fastest` and −`slowest`, at least `spacing` apart; with
    `pairs`, two drawn poles each taken twice (an observer with two outputs can place them)."""
    count = 2 if pairs else 4
    if fastest - slowest < (count - 1) * spacing:
        raise ValueError(f"no {count} poles {spacing} apart fit in [−{fastest}, −{slowest}]")
    while True:
        poles = np.sort(-rng.uniform(slowest, fastest, size=count))[::-1]
        if np.all(-np.diff(poles) >= spacing):
            break
    drawn = tuple(float(round(pole, 2)) for pole in poles)
    return tuple(pole for pole in drawn for _ in range(2)) if pairs else drawn


def drawn_weights(rng: np.random.Generator) -> tuple[NDArray, float]:
    """LQR weights drawn for a hidden case: Q diagonal with entries between 0.1 and 100, R
    between 0.01 and 10 (each log-uniform)."""
    return np.diag(10.0 ** rng.uniform(-1.0, 2.0, size=4)), float(10.0 ** rng.uniform(-2.0, 1.0))


def parameter_sets(label: str, hidden: bool, *, visible: Sequence[str] = ("A",), n_unseen: int = 2):
    """The parameter sets a check tries: the visible presets, and with `hidden` all presets and
    `n_unseen` parameter sets drawn for `label`."""
    sets = [PRESETS[name] for name in visible]
    if hidden:
        sets += [p for name, p in PRESETS.items() if name not in visible]
        sets += unseen_params(rng_for(label), n_unseen)
    return sets


def describe(p: Params) -> str:
    """A short name of a parameter set for messages: the preset's name or the values."""
    for name, preset in PRESETS.items():
        if p == preset:
            return f"preset {name}"
    return f"Params(M={p.M:.3g}, m={p.m:.3g}, l={p.l:.3g}, g={p.g:.3g}, b={p.b:.3g})"


def linear_model(p: Params | str) -> tuple[NDArray, NDArray, NDArray]:
    """A, B, C of the upright linearisation (2)/(14), as arrays."""
    sys = linearize(as_params(p), "upright")
    return np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)


def reference_run(
    p: Params | str,
    x0: Any,
    t: NDArray,
    *,
    K: NDArray | None = None,
    u_max: float | None = None,
) -> tuple[NDArray, NDArray, bool]:
    """The grader's own run of the nonlinear model (1)/(11), u = −K x, saturated at `u_max`
    (:func:`pendlab.simulation.reference_run`; without K the rod is followed through its
    swings).

    Returns
    -------
    x : ndarray, shape (4, T)
        The state at the times `t`; NaN after a fall.
    u : ndarray, shape (T,)
        The applied force.
    fell : bool
        Whether the run stopped early: the rod fell (|φ| reached π/2) or the run diverged.
    """
    stops = Stops() if K is not None else FOLLOW_SWINGS
    run = simulation.reference_run(p, x0, t, K=K, u_max=u_max, stops=stops)
    x, u = run.padded()
    return x, u, run.stopped is not None


def catch_outcome(
    p: Params | str,
    K: NDArray,
    x0: Any,
    *,
    u_max: float | None = None,
    t_final: float = criteria.CATCH_HORIZON,
) -> str:
    """How u = −K x (saturated at `u_max`) ends on the nonlinear model from x0, by `t_final`.

    Returns
    -------
    str
        :attr:`pendlab.simulation.ReferenceRun.outcome`: ``"caught"`` in the course's one sense
        (:mod:`pendlab.criteria`): the rod never falls and at `t_final` it is upright and still,
        |φ| < 0.01 rad, |ω| < 0.05 rad/s; ``"fell"``: the rod fell (|φ| reached π/2);
        ``"diverged"``: the cart left |r| < 100 m with the rod still up;
        ``"unsettled"``: the rod stayed up but is not upright and still at `t_final` — the
        loop is too slow (or keeps oscillating).
    """
    t = np.array([0.0, t_final])
    return simulation.reference_run(p, x0, t, K=np.asarray(K, dtype=float), u_max=u_max).outcome


#: The criterion in words, for messages.
CAUGHT_IN_WORDS = (
    f"upright and still after the run (|φ| < {criteria.UPRIGHT_ANGLE:g} rad, "
    f"|ω| < {criteria.STILL_RATE:g} rad/s) without ever falling"
)


def converges(
    p: Params | str,
    K: NDArray,
    x0: Any,
    *,
    u_max: float | None = None,
    t_final: float = criteria.CATCH_HORIZON,
) -> bool:
    """Whether u = −K x (saturated at `u_max`) catches the rod of the nonlinear model from x0:
    :func:`catch_outcome` is ``"caught"``."""
    return catch_outcome(p, K, x0, u_max=u_max, t_final=t_final) == "caught"
