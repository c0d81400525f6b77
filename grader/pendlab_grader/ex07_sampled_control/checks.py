"""Checks of exercise 7, the controller as a computer runs it: the sampled model, two discrete
designs, the sampled-data loop and the longest sample period that still catches the rod.

The grader's own versions (:mod:`pendlab_grader.reference`) sample the upright linearisation with
a zero-order hold as blocks of one matrix exponential, and run the sampled-data loop with the
force held over each interval; the checks compare the student's answers with them.
"""

from __future__ import annotations

import functools

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS, Params

from ..base import CheckFailed, graded_check
from ..checks import (
    as_array,
    as_trajectory,
    call,
    describe,
    drawn_poles,
    drawn_weights,
    gain_answer,
    linear_model,
    poles_match,
    reference_run,
    rng_for,
    signed,
    unseen_params,
)
from . import spec
from .answers import (
    LONGEST_PERIOD,
    PERIOD_TOLERANCE,
    dlqr_sampled,
    placed_discrete,
    sample_period_limit,
    sampled_loop,
    zoh,
)
from .spec import DRAWN_PERIODS, DRAWN_POLES, POLES, SAMPLED_WEIGHTS

ASSIGNMENT = spec.ID


def _unseen(label: str, n: int = 1) -> list[tuple[Params, float]]:
    """`n` unseen parameter sets, each with a sample period drawn for `label`."""
    rng = rng_for(f"{ASSIGNMENT}/{label}")
    return [(p, _period(rng)) for p in unseen_params(rng, n)]


def _where(p: Params, T: float) -> str:
    return f"for {describe(p)} and T = {T:.4g} s"


def _close(actual, expected, rtol: float) -> bool:
    return bool(np.linalg.norm(actual - expected) <= rtol * np.linalg.norm(expected))


# --- the sampled model ---------------------------------------------------------------------


def _sampled_answer(answer, where: str) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(answer, "A") and hasattr(answer, "B") and not isinstance(answer, tuple | list):
        raise CheckFailed(
            f"discretize returned a {type(answer).__name__}; return its two matrices, "
            "(sampled.A, sampled.B)"
        )
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        raise CheckFailed("discretize(p, T) should return two arrays: (Phi, Gamma)")
    Phi = as_array(answer[0], f"Phi of discretize {where}", shape=(4, 4))
    Gamma = as_array(answer[1], f"Gamma of discretize {where}")
    if Gamma.size != 4:
        raise CheckFailed(
            f"Gamma of discretize {where} has shape {Gamma.shape}; expected (4, 1), one entry "
            "per state"
        )
    return Phi, Gamma.reshape(4, 1)


@graded_check(ASSIGNMENT, "discretize")
def check_discretize(answers, hidden):
    cases = [(PRESETS["A"], 0.1)]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/discretize/periods")
        cases += [(p, _period(rng)) for p in (PRESETS["B"], PRESETS["C"])]
        cases += _unseen("discretize", 2)
    for p, T in cases:
        where = _where(p, T)
        Phi, Gamma = _sampled_answer(call(answers, "discretize", p, T, context=where), where)
        expected_Phi, expected_Gamma = zoh(p, T)
        if _close(Phi, expected_Phi, 1e-6) and _close(Gamma, expected_Gamma, 1e-6):
            continue
        A, B, _ = linear_model(p)
        if _close(Phi, np.eye(4) + A * T, 1e-6):
            raise CheckFailed(
                f"Phi {where} is I + A T, Euler's approximation; the zero-order hold gives "
                "Φ = e^{AT} exactly (control.c2d(sys, T, 'zoh'))"
            )
        if _close(Phi, A, 1e-6):
            raise CheckFailed(f"Phi {where} is the continuous A; sample the model first")
        if not _close(Phi, expected_Phi, 1e-6):
            raise CheckFailed(
                f"Phi {where} is not e^{{AT}} of the upright linearisation sampled with a "
                "zero-order hold"
            )
        if _close(Gamma, B * T, 1e-6):
            raise CheckFailed(
                f"Gamma {where} is B T; with the force held over the period it is "
                "Γ = ∫₀ᵀ e^{Aσ} dσ B"
            )
        raise CheckFailed(
            f"Gamma {where} is not ∫₀ᵀ e^{{Aσ}} dσ B of the upright linearisation — return "
            "the B of the sampled system"
        )


# --- two discrete designs ------------------------------------------------------------------


def _design_cases(label: str, hidden: bool, usual, draw_other):
    """(p, T, design parameters) of a gain check: preset A at 0.1 s with the `usual` poles or
    weights; hidden, presets B and C and two unseen sets at drawn periods, preset C and one
    unseen set with poles or weights made by `draw_other` from the generator."""
    cases = [(PRESETS["A"], 0.1, usual)]
    if hidden:
        (p1, T1), (p2, T2) = _unseen(label, 2)
        rng = rng_for(f"{ASSIGNMENT}/{label}/other")
        cases += [
            (PRESETS["B"], _period(rng), usual),
            (PRESETS["C"], _period(rng), draw_other(rng)),
            (p1, T1, usual),
            (p2, T2, draw_other(rng)),
        ]
    return cases


def _period(rng: np.random.Generator) -> float:
    return float(rng.uniform(*DRAWN_PERIODS))


def other_poles(rng: np.random.Generator) -> tuple[float, ...]:
    """A pole set drawn for a hidden case (:data:`~.spec.DRAWN_POLES`)."""
    return drawn_poles(rng, *DRAWN_POLES)


@graded_check(ASSIGNMENT, "discrete_place_gain")
def check_discrete_place_gain(answers, hidden):
    for p, T, poles in _design_cases("place", hidden, POLES, other_poles):
        where = _where(p, T)
        answer = call(answers, "discrete_place_gain", p, T, list(poles), context=where)
        K = gain_answer(answer, f"discrete_place_gain {where}")
        Phi, Gamma = zoh(p, T)
        z = np.linalg.eigvals(Phi - Gamma @ K)
        s = np.asarray(poles, dtype=float)
        # One input: the gain that places the poles is unique, and comparing it is robust where
        # the poles z sit close to 0 and a rounded gain moves them relatively far.
        if _close(K, placed_discrete(p, T, poles), 1e-4) or poles_match(z, np.exp(s * T)):
            continue
        A, B, _ = linear_model(p)
        if poles_match(np.linalg.eigvals(A - B @ K), s):
            why = (
                "K places the poles of the continuous loop A − BK; the computer's loop is "
                "Φ − ΓK_d, whose poles must be the images z = e^{sT}"
            )
        elif poles_match(z, 1.0 + s * T):
            why = (
                "the poles of Φ − ΓK_d are at 1 + sT, Euler's approximation of the pole "
                "mapping; a continuous pole s becomes z = e^{sT} under the zero-order hold"
            )
        elif poles_match(np.linalg.eigvals(Phi + Gamma @ K), np.exp(s * T)):
            why = "these poles are placed for u = +K x; this course uses u = −K x (negate K)"
        else:
            why = "the poles of Φ − ΓK_d of the zero-order-hold model are not e^{sT}"
        raise CheckFailed(f"{why} ({where})")


@graded_check(ASSIGNMENT, "discrete_lqr_gain")
def check_discrete_lqr_gain(answers, hidden):
    for p, T, (Q, R) in _design_cases("lqr", hidden, lqr_weights(), drawn_weights):
        where = _where(p, T)
        answer = call(answers, "discrete_lqr_gain", p, T, Q.copy(), R, context=where)
        K = gain_answer(answer, f"discrete_lqr_gain {where}")
        expected = dlqr_sampled(p, T, Q, R)
        if _close(K, expected, 1e-4):
            continue
        A, B, _ = linear_model(p)
        Phi, Gamma = zoh(p, T)
        if _close(K, control.lqr(A, B, Q, R)[0], 1e-4):
            why = (
                "K is the continuous LQR gain of (A, B); the computer's loop needs the gain of "
                "the sampled model, control.dlqr(Phi, Gamma, Q_d, R_d)"
            )
        elif _close(-K, expected, 1e-4):
            why = "this gain is for u = +K x; this course uses u = −K x (negate K)"
        elif _close(K, control.dlqr(Phi, Gamma, Q * T, R)[0], 1e-4) or _close(
            K, control.dlqr(Phi, Gamma, Q, R * T)[0], 1e-4
        ):
            why = (
                "only one of the weights is multiplied by T: the sampled cost weights the "
                f"state and the force alike, {SAMPLED_WEIGHTS}"
            )
        else:
            why = (
                f"K is not the discrete LQR gain of the zero-order-hold model for {SAMPLED_WEIGHTS}"
            )
        raise CheckFailed(f"{why} ({where})")


# --- the sampled-data loop -----------------------------------------------------------------

#: How the held loop is run in the notebook; named in messages.
TOLERANCES = "rtol=1e-8, atol=1e-10"


def _loop_cases(hidden: bool):
    """(p, gain design, T, x0, n) of the loop check: every run lasts 5 s and catches the rod."""
    cases = [(PRESETS["A"], "discrete", 0.1, (0.0, 0.0, 0.2, 0.0), 50)]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/loop")
        unseen = unseen_params(rng, 1)[0]
        for p, design, periods, x0 in (
            (
                PRESETS["B"],
                "continuous",
                (0.03, 0.08),
                (rng.uniform(-0.1, 0.1), 0.0, signed(rng, 0.05, 0.15), 0.0),
            ),
            (PRESETS["C"], "dlqr", (0.1, 0.25), (0.0, 0.0, signed(rng, 0.1, 0.3), 0.0)),
            (unseen, "discrete", (0.05, 0.25), (0.0, 0.0, signed(rng, 0.05, 0.1), 0.0)),
        ):
            T = float(rng.uniform(*periods))
            cases.append((p, design, T, x0, int(np.ceil(5.0 / T))))
    return cases


def _design(p: Params, design: str, T: float) -> np.ndarray:
    if design == "continuous":
        A, B, _ = linear_model(p)
        return control.place(A, B, POLES)
    if design == "dlqr":
        return dlqr_sampled(p, T, *lqr_weights())
    return placed_discrete(p, T, POLES)


def _same(actual, expected) -> bool:
    """Equal shapes and every entry within 10⁻³ (relative, above one)."""
    return actual.shape == expected.shape and bool(
        np.all(np.abs(actual - expected) <= 1e-3 * (1.0 + np.abs(expected)))
    )


def _samples(value, n: int) -> np.ndarray:
    """X of the loop: (4, n + 1), or fewer columns if the student's run stopped at a fall."""
    array = as_array(value, "X of simulate_sampled")
    if array.ndim == 2 and array.shape[0] == 4 and 1 <= array.shape[1] <= n + 1:
        return array
    return as_trajectory(array, "X of simulate_sampled", n + 1)


@graded_check(ASSIGNMENT, "simulate_sampled")
def check_simulate_sampled(answers, hidden):
    for p, design, T, x0, n in _loop_cases(hidden):
        K = _design(p, design, T)
        where = f"{_where(p, T)} from x0 = ({', '.join(f'{v:g}' for v in x0)}), n = {n}"
        answer = call(answers, "simulate_sampled", p, K.copy(), np.array(x0), T, n, context=where)
        if not isinstance(answer, tuple | list) or len(answer) != 2:
            raise CheckFailed("simulate_sampled should return two arrays: (X, U)")
        X = _samples(answer[0], n)
        m = X.shape[1]
        U = as_array(answer[1], "U of simulate_sampled").ravel()
        if U.size not in (m - 1, m):
            raise CheckFailed(
                f"U has {U.size} values; expected one held force per interval between the "
                f"samples of X ({m - 1}) {where}"
            )
        U = U[: m - 1]
        if not np.allclose(X[:, 0], x0, atol=1e-9):
            raise CheckFailed("the first column of X is not x0: X[:, 0] is the sample at t = 0")
        reference, forces = sampled_loop(p, K, x0, T, n)
        if reference.shape[1] != n + 1:  # the cases are chosen so that the loop catches the rod
            raise AssertionError(f"the grader's sampled loop lost the rod {where}")
        computed = -(K @ X[:, : m - 1])[0]
        scale = 1e-3 * (1.0 + np.abs(forces[: m - 1]))
        if _same(X, reference):
            if np.all(np.abs(U - computed) <= scale):
                continue
            if np.all(np.abs(U - np.r_[0.0, computed[:-1]]) <= scale):
                raise CheckFailed(_late(where))
            raise CheckFailed(
                f"U is not the force held over each interval {where}: U[k] = −K X[:, k], the "
                "force computed from the sample at t_k and applied until t_(k+1)"
            )
        if _same(X, sampled_loop(p, K, x0, T, n, delay=1)[0]):
            raise CheckFailed(_late(where))
        continuous, _, _ = reference_run(p, x0, T * np.arange(n + 1), K=K)
        if _same(X, continuous[:, :m]):
            raise CheckFailed(
                f"your force follows the state between the samples {where}: that is the "
                "continuous loop u = −K x(t). The computer samples x_k at t_k and holds "
                "u_k = −K x_k constant until the next sample — compute it once per interval, "
                "outside the right-hand side"
            )
        if m < n + 1:
            raise CheckFailed(
                f"the rod falls in your sampled loop {where}, but the held force u_k = −K x_k "
                "catches it — check the sign (u = −K x) and the hold"
            )
        raise CheckFailed(
            f"your samples {where} depart from the nonlinear plant under the held force "
            f"u_k = −K x_k — check the model, the hold and the tolerances ({TOLERANCES})"
        )


def _late(where: str) -> str:
    return (
        f"your loop applies each force one sample late {where}: u_k must be computed from x_k, "
        "the sample taken at t_k, and held from t_k on — not from the previous sample"
    )


# --- the longest sample period -------------------------------------------------------------


@functools.lru_cache(maxsize=64)
def _limit(p: Params, poles: tuple[float, ...], design: str) -> float:
    """The grader's bisection, once per case and process: the visible and the hidden run of a
    check share it."""
    return sample_period_limit(p, poles, design)


#: The unseen parameter sets of the bisection have an upright rod that falls no faster than
#: e^{6 t}: a faster rod makes the emulated gain's limit short and the runs long.
FASTEST_FALL = 6.0


def period_cases(hidden: bool) -> list[tuple[Params, tuple[float, ...], str]]:
    """(p, poles, design) of the bisection check: preset A's emulated gain; hidden, its discrete
    design, preset C's, and two unseen sets (the other poles emulated, the usual ones discrete)."""
    cases = [(PRESETS["A"], POLES, "continuous")]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/period")
        unseen: list[Params] = []
        while len(unseen) < 2:
            p = unseen_params(rng, 1)[0]
            if np.max(np.linalg.eigvals(linear_model(p)[0]).real) <= FASTEST_FALL:
                unseen.append(p)
        cases += [
            (PRESETS["A"], POLES, "discrete"),
            (PRESETS["C"], POLES, "discrete"),
            (unseen[0], other_poles(rng), "continuous"),
            (unseen[1], POLES, "discrete"),
        ]
    return cases


@graded_check(ASSIGNMENT, "largest_sample_period")
def check_largest_sample_period(answers, hidden):
    for p, poles, design in period_cases(hidden):
        where = f"for {describe(p)}, the {design} design for the poles {list(poles)}"
        answer = call(answers, "largest_sample_period", p, list(poles), design, context=where)
        period = as_array(answer, f"largest_sample_period {where}")
        if period.size != 1:
            raise CheckFailed(
                f"largest_sample_period should return one sample period [s]; got shape "
                f"{period.shape}"
            )
        period = period.item()
        expected = _limit(p, tuple(poles), design)
        if abs(period - expected) <= 5 * PERIOD_TOLERANCE + 0.02 * expected:
            continue
        if period > expected:
            raise CheckFailed(
                f"the sampled loop does not catch the rod at your T {where}: do you redesign "
                "the discrete gain for each T, run ⌈T_FINAL / T⌉ samples from φ0 = 0.2 rad, "
                "decide with `caught`, and return the lower end of the final interval?"
            )
        raise CheckFailed(
            f"the sampled loop still catches the rod at sample periods longer than yours "
            f"{where} — bisect on [0, {LONGEST_PERIOD:g}] s until the interval is shorter "
            f"than {PERIOD_TOLERANCE:g} s"
        )
