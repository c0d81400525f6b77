"""Helpers the graded checks share: calling a student's function, reading its answer, references.

Every helper turns whatever a student's code returns or raises into a :class:`CheckFailed` whose
message names the function and says what was expected, never the expected values. The grader's
own references are computed here with pendlab's model (:mod:`pendlab.model`) and scipy.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from pendlab import criteria, feedback, simulation
from pendlab.model import linearize
from pendlab.params import PRESETS, Params, as_params
from pendlab.selfcheck.frames import where_raised
from pendlab.simulation.reference import FOLLOW_SWINGS, Stops

from .base import Answers, CheckFailed

__all__ = [
    "CAUGHT_IN_WORDS",
    "FASTER_RULE",
    "as_array",
    "as_observer_gain",
    "as_trajectory",
    "call",
    "catch_outcome",
    "converges",
    "describe",
    "gain_answer",
    "linear_model",
    "observer_is_faster",
    "parameter_sets",
    "poles_match",
    "reference_run",
    "rng_for",
    "unseen_params",
]

_MAX_MESSAGE = 300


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


def unseen_params(rng: np.random.Generator, n: int) -> list[Params]:
    """`n` parameter sets none of the presets has: other masses, lengths and frictions."""
    return [
        Params(
            M=rng.uniform(0.3, 2.0),
            m=rng.uniform(0.05, 1.5),
            l=rng.uniform(0.2, 1.5),
            g=9.81,
            b=rng.choice([0.0, rng.uniform(0.5, 8.0)]),
        )
        for _ in range(n)
    ]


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


def _short(text: object) -> str:
    text = str(text)
    return text if len(text) <= _MAX_MESSAGE else text[: _MAX_MESSAGE - 1] + "…"


def call(
    answers: Answers, name: str, *args: Any, context: str = "", returns_function: bool = False
) -> Any:
    """Call the student's function `name` with `args`; any failure becomes a CheckFailed.

    Parameters
    ----------
    answers : Answers
        The student's namespace.
    name : str
        The function's name.
    *args
        Plain arguments.
    context : str, optional
        What the call was for (e.g. ``"for preset B"``), appended to messages.
    returns_function : bool, default False
        The function returns a function (exercise 8's controller), to be called under the
        check's rules (:meth:`~pendlab_grader.base.Answers.call`).
    """
    function = answers[name]
    where = f" {context}" if context else ""
    if not callable(function):
        raise CheckFailed(
            f"`{name}` should be a function; your notebook defines it as a "
            f"{type(function).__name__}"
        )
    try:
        return answers.call(name, *args, returns_function=returns_function)
    except CheckFailed:
        raise
    except NotImplementedError:
        raise CheckFailed(
            f"`{name}` is not written yet: replace `raise NotImplementedError()` in its answer "
            "cell with your code, then run that cell"
        ) from None
    except Exception as error:
        if type(error).__name__ in _GRADER_RULES:
            # The rule the student met is the whole message; it must not be cut short.
            raise CheckFailed(f"`{name}`{where} raised {type(error).__name__}: {error}") from None
        raise CheckFailed(
            f"`{name}`{where} raised {type(error).__name__}: {_short(error)}{where_raised(error)}"
        ) from None


#: Errors that state a rule of the exercise rather than a bug: pendlab's simulation withheld
#: while a loop is graded, the grader's versions refusing to stand in for an answer.
_GRADER_RULES = ("SimulationWithheld", "ReferenceUnavailable")


def as_array(value: Any, what: str, *, shape: tuple[int, ...] | None = None) -> NDArray:
    """`value` as a finite float array (of `shape`, if given), or a CheckFailed about `what`."""
    if value is None:
        raise CheckFailed(f"{what} is None — did you forget a `return`?")
    if isinstance(value, str | bytes):
        raise CheckFailed(f"{what} is a string ({_short(repr(value))}); expected numbers")
    try:
        array = np.asarray(value)
        if np.iscomplexobj(array):
            # Complex numbers with no imaginary part (from eig, say) are still real answers.
            if np.any(array.imag != 0):
                raise CheckFailed(f"{what} has complex entries; expected real numbers")
            array = array.real
        array = np.asarray(array, dtype=float)
    except CheckFailed:
        raise
    except Exception:  # an answer's own __array__ or __float__ may raise anything
        raise CheckFailed(
            f"{what} is a {type(value).__name__} that cannot be read as an array of numbers"
        ) from None
    if shape is not None and array.shape != shape:
        raise CheckFailed(f"{what} has shape {array.shape}; expected {shape}")
    if not np.all(np.isfinite(array)):
        raise CheckFailed(f"{what} contains NaN or infinite values")
    return array


def gain_answer(value: Any, what: str = "K", n_states: int = 4) -> NDArray:
    """A student's answer read as a gain, a (1, n) array: :func:`pendlab.feedback.as_gain` with
    messages for the student.

    The forms accepted are those of :func:`pendlab.feedback.as_gain`, which also recognises the
    whole (K, S, E) of ``control.lqr``, and complex numbers whose imaginary parts are zero; for
    anything else the messages here name `what` and say what was expected.
    """
    try:
        return feedback.as_gain(value, n_states)
    except feedback.WholeLqrResultError:
        raise CheckFailed(feedback.WholeLqrResultError.message(what, "return")) from None
    except Exception:  # an answer's own __array__ or __float__ may raise anything
        pass
    array = as_array(value, what)
    if array.size == n_states and array.ndim <= 2 and (array.ndim < 2 or 1 in array.shape):
        return gain_answer(array, what, n_states)  # a complex answer with no imaginary part
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected ({1}, {n_states}), one gain per state "
        "(r, v, φ, ω), for u = −K x"
    )


def as_observer_gain(value: Any, what: str = "L") -> NDArray:
    """An observer gain as a (4, 2) array; a (2, 4) one is reported as transposed."""
    array = as_array(value, what)
    if array.shape == (4, 2):
        return array
    if array.shape == (2, 4):
        raise CheckFailed(f"{what} has shape (2, 4); expected (4, 2) — did you transpose?")
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected (4, 2): one column per measured output (r, φ)"
    )


def as_trajectory(value: Any, what: str, n_times: int, n_rows: int = 4) -> NDArray:
    """A trajectory as an (n_rows, T) array; (T, n_rows) is reported as transposed."""
    for field, kind in (("x", "Simulation"), ("y", "solve_ivp result")):
        # In the student's own kernel the result object itself may come back; name the field.
        if not isinstance(value, np.ndarray | list | tuple) and hasattr(value, field):
            raise CheckFailed(f"{what} is a {kind}; return its array `.{field}` instead")
    array = as_array(value, what)
    if array.shape == (n_rows, n_times):
        return array
    hint = ""
    if array.shape == (n_times, n_rows):
        hint = " — did you transpose? Trajectories are stored state by time"
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected ({n_rows}, {n_times}): one row per "
        f"{'state' if n_rows == 4 else 'signal'}, one column per time in t{hint}"
    )


def linear_model(p: Params | str) -> tuple[NDArray, NDArray, NDArray]:
    """A, B, C of the upright linearisation (2)/(14), as arrays."""
    sys = linearize(as_params(p), "upright")
    return np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)


#: When an observer is "faster than the controller", in the words of exercises 5 and 6.
FASTER_RULE = (
    "every observer pole lies to the left of every controller pole: the largest real part of "
    "the observer poles is smaller than the smallest real part of the controller poles"
)


def observer_is_faster(observer_poles: Any, controller_poles: Any) -> bool:
    """Whether the observer is faster than the controller, :data:`FASTER_RULE`:
    max Re(observer poles) < min Re(controller poles)."""
    observer = np.asarray(observer_poles, dtype=complex).ravel()
    controller = np.asarray(controller_poles, dtype=complex).ravel()
    return bool(np.max(observer.real) < np.min(controller.real))


def _poly_close(a: NDArray, b: NDArray, rtol: float) -> bool:
    pa, pb = np.real_if_close(np.poly(a)), np.real_if_close(np.poly(b))
    scale = np.maximum(np.abs(pb), np.max(np.abs(pb)) * 1e-6)
    return bool(np.all(np.abs(pa - pb) <= rtol * scale))


def poles_match(actual: Any, expected: Any, rtol: float = 1e-3) -> bool:
    """Whether two pole sets are equal up to order, each pole within a relative tolerance.

    Poles that repeat (or nearly) are sensitive to rounding in K, so sets with repeated poles
    are compared through their characteristic polynomials instead.
    """
    actual = np.asarray(actual, dtype=complex).ravel()
    expected = np.asarray(expected, dtype=complex).ravel()
    if actual.shape != expected.shape or not np.all(np.isfinite(actual)):
        return False
    gaps = np.abs(expected[:, None] - expected[None, :])
    np.fill_diagonal(gaps, np.inf)
    if expected.size > 1 and np.min(gaps) <= 1e-6 * max(1.0, np.max(np.abs(expected))):
        return _poly_close(actual, expected, rtol)
    distance = np.abs(expected[:, None] - actual[None, :])
    rows, cols = linear_sum_assignment(distance)
    tolerance = rtol * np.maximum(np.abs(expected[rows]), 1e-3)
    return bool(np.all(distance[rows, cols] <= tolerance))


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
