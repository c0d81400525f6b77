"""The public cases of exercise 7 (:mod:`pendlab_grader.ex07_sampled_control`): preset A at
T = 0.1 s — the sampled model and the discrete LQR gain against the recorded ones (with their
typical mistakes), the placed gain by the poles of Φ − ΓK_d, the sampled loop against the
recorded samples, and the recorded result of the grader's bisection of the sample period."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS

from ..checks import describe, linear_model, reference_run
from ..public_cases.forms import (
    accept,
    arg,
    case,
    close,
    fail,
    law,
    norm_within,
    part,
    parts,
    reader,
    reject,
    require,
    within,
)
from . import checks as ex07
from .answers import PERIOD_TOLERANCE, dlqr_sampled, placed_discrete, sampled_loop, zoh

__all__ = ["cases"]

SAMPLES = within(1e-3, 1e-3)


def _near(value, rtol: float = 1e-6) -> dict:
    """Close in norm to `value`, relative to it (the checks' ``_close``)."""
    return norm_within(value, rtol)


def _discretize() -> list[dict]:
    p, T = PRESETS["A"], 0.1
    where = ex07._where(p, T)
    Phi, Gamma = zoh(p, T)
    A, B, _ = linear_model(p)
    euler = np.eye(4) + A * T
    steps = [
        accept(close("Phi", Phi, _near(Phi)), close("Gamma", Gamma, _near(Gamma))),
        reject(
            f"Phi {where} is I + A T, Euler's approximation; the zero-order hold gives "
            "Φ = e^{AT} exactly (control.c2d(sys, T, 'zoh'))",
            close("Phi", euler, _near(euler)),
        ),
        reject(
            f"Phi {where} is the continuous A; sample the model first", close("Phi", A, _near(A))
        ),
        require(
            f"Phi {where} is not e^{{AT}} of the upright linearisation sampled with a "
            "zero-order hold",
            close("Phi", Phi, _near(Phi)),
        ),
        reject(
            f"Gamma {where} is B T; with the force held over the period it is "
            "Γ = ∫₀ᵀ e^{Aσ} dσ B",
            close("Gamma", B * T, _near(B * T)),
        ),
        fail(
            f"Gamma {where} is not ∫₀ᵀ e^{{Aσ}} dσ B of the upright linearisation — return "
            "the B of the sampled system"
        ),
    ]
    read = parts(
        "discretize(p, T) should return two arrays: (Phi, Gamma)",
        part("Phi", reader("array", f"Phi of discretize {where}", shape=[4, 4])),
        part(
            "Gamma",
            reader(
                "vector",
                f"Gamma of discretize {where}",
                size=4,
                shape=[4, 1],
                message=f"Gamma of discretize {where} has shape ⟨shape⟩; expected (4, 1), one "
                "entry per state",
            ),
        ),
        object_with=["A", "B"],
        object_message="discretize returned a ⟨type⟩; return its two matrices, "
        "(sampled.A, sampled.B)",
    )
    return [case("discretize", [p, T], read, steps, context=where, params=p)]


def _discrete_place_gain() -> list[dict]:
    p, T, poles = PRESETS["A"], 0.1, np.asarray(ex07.POLES, dtype=float)
    where = ex07._where(p, T)
    Phi, Gamma = zoh(p, T)
    images = np.exp(poles * T)
    steps = [
        # One input: the gain that places the poles is unique, and comparing it is robust where
        # the poles z sit close to 0 and a rounded gain moves them relatively far.
        accept(
            close("answer", placed_discrete(p, T, poles), _near(placed_discrete(p, T, poles), 1e-4))
        ),
        accept({"poles_of": "Phi - Gamma K", "are": images}),
        reject(
            "K places the poles of the continuous loop A − BK; the computer's loop is "
            f"Φ − ΓK_d, whose poles must be the images z = e^{{sT}} ({where})",
            {"poles_of": "A - B K", "are": poles},
        ),
        reject(
            "the poles of Φ − ΓK_d are at 1 + sT, Euler's approximation of the pole mapping; a "
            f"continuous pole s becomes z = e^{{sT}} under the zero-order hold ({where})",
            {"poles_of": "Phi - Gamma K", "are": 1.0 + poles * T},
        ),
        reject(
            f"these poles are placed for u = +K x; this course uses u = −K x (negate K) ({where})",
            {"poles_of": "Phi + Gamma K", "are": images},
        ),
        fail(f"the poles of Φ − ΓK_d of the zero-order-hold model are not e^{{sT}} ({where})"),
    ]
    read = reader("gain", f"discrete_place_gain {where}")
    model = {"Phi": Phi, "Gamma": Gamma}
    args = [p, T, list(ex07.POLES)]
    return [case("discrete_place_gain", args, read, steps, context=where, params=p, model=model)]


def _discrete_lqr_gain() -> list[dict]:
    p, T, (Q, R) = PRESETS["A"], 0.1, lqr_weights()
    where = ex07._where(p, T)
    expected = dlqr_sampled(p, T, Q, R)
    A, B, _ = linear_model(p)
    Phi, Gamma = zoh(p, T)
    continuous = control.lqr(A, B, Q, R)[0]
    one_weight = [control.dlqr(Phi, Gamma, Q * T, R)[0], control.dlqr(Phi, Gamma, Q, R * T)[0]]
    only_one = (
        "only one of the weights is multiplied by T: the sampled cost weights the state and the "
        f"force alike, {ex07.SAMPLED_WEIGHTS} ({where})"
    )
    steps = [
        accept(close("answer", expected, _near(expected, 1e-4))),
        reject(
            "K is the continuous LQR gain of (A, B); the computer's loop needs the gain of the "
            f"sampled model, control.dlqr(Phi, Gamma, Q_d, R_d) ({where})",
            close("answer", continuous, _near(continuous, 1e-4)),
        ),
        reject(
            f"this gain is for u = +K x; this course uses u = −K x (negate K) ({where})",
            close("answer", -expected, _near(expected, 1e-4)),
        ),
        *(reject(only_one, close("answer", K, _near(K, 1e-4))) for K in one_weight),
        fail(
            f"K is not the discrete LQR gain of the zero-order-hold model for "
            f"{ex07.SAMPLED_WEIGHTS} ({where})"
        ),
    ]
    read = reader("gain", f"discrete_lqr_gain {where}")
    return [case("discrete_lqr_gain", [p, T, Q, R], read, steps, context=where, params=p)]


def _simulate_sampled() -> list[dict]:
    ((p, design, T, x0, n),) = ex07._loop_cases(False)
    x0 = np.array(x0)
    K = ex07._design(p, design, T)
    where = f"{ex07._where(p, T)} from x0 = ({', '.join(f'{v:g}' for v in x0)}), n = {n}"
    reference, _ = sampled_loop(p, K, x0, T, n)
    if reference.shape[1] != n + 1:  # the case is chosen so that the loop catches the rod
        raise AssertionError(f"the grader's sampled loop lost the rod {where}")
    late_samples, _ = sampled_loop(p, K, x0, T, n, delay=1)
    continuous, _, _ = reference_run(p, x0, T * np.arange(n + 1), K=K)
    held = law(arg(1), "X", per_interval=True)
    late = ex07._late(where)
    steps = [
        require(
            "the first column of X is not x0: X[:, 0] is the sample at t = 0",
            close({"part": "X", "column": 0}, arg(2), within(0.0, 1e-9)),
        ),
        accept(close("X", reference, SAMPLES), close("U", held, SAMPLES)),
        reject(
            late,
            close("X", reference, SAMPLES),
            close("U", law(arg(1), "X", per_interval=True, delay=1), SAMPLES),
        ),
        reject(
            f"U is not the force held over each interval {where}: U[k] = −K X[:, k], the force "
            "computed from the sample at t_k and applied until t_(k+1)",
            close("X", reference, SAMPLES),
        ),
        reject(late, close("X", late_samples, SAMPLES)),
        reject(
            f"your force follows the state between the samples {where}: that is the continuous "
            "loop u = −K x(t). The computer samples x_k at t_k and holds u_k = −K x_k constant "
            "until the next sample — compute it once per interval, outside the right-hand side",
            close("X", continuous, SAMPLES, columns="of_answer"),
        ),
        reject(
            f"the rod falls in your sampled loop {where}, but the held force u_k = −K x_k "
            "catches it — check the sign (u = −K x) and the hold",
            {"fewer_columns": "X", "than": n + 1},
        ),
        fail(
            f"your samples {where} depart from the nonlinear plant under the held force "
            f"u_k = −K x_k — check the model, the hold and the tolerances ({ex07.TOLERANCES})"
        ),
    ]
    read = parts(
        "simulate_sampled should return two arrays: (X, U)",
        part("X", reader("samples", "X of simulate_sampled", samples=n + 1)),
        part(
            "U",
            reader(
                "forces",
                "U of simulate_sampled",
                per_interval_of="X",
                message="U has ⟨size⟩ values; expected one held force per interval between the "
                f"samples of X (⟨intervals⟩) {where}",
            ),
        ),
    )
    return [case("simulate_sampled", [p, K, x0, T, n], read, steps, context=where, params=p)]


def _largest_sample_period() -> list[dict]:
    made = []
    for p, poles, design in ex07.period_cases(False):
        where = f"for {describe(p)}, the {design} design for the poles {list(poles)}"
        expected = ex07._limit(p, tuple(poles), design)
        steps = [
            accept(close("answer", expected, within(0.0, 5 * PERIOD_TOLERANCE + 0.02 * expected))),
            reject(
                f"the sampled loop does not catch the rod at your T {where}: do you redesign the "
                "discrete gain for each T, run ⌈T_FINAL / T⌉ samples from φ0 = 0.2 rad, decide "
                "with `caught`, and return the lower end of the final interval?",
                {"above": "answer", "value": expected},
            ),
            fail(
                f"the sampled loop still catches the rod at sample periods longer than yours "
                f"{where} — bisect on [0, {ex07.LONGEST_PERIOD:g}] s until the interval is "
                f"shorter than {PERIOD_TOLERANCE:g} s"
            ),
        ]
        read = reader(
            "number",
            f"largest_sample_period {where}",
            message="largest_sample_period should return one sample period [s]; got shape ⟨shape⟩",
        )
        args = [p, list(poles), design]
        made.append(case("largest_sample_period", args, read, steps, context=where, params=p))
    return made


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 7, by grade_id."""
    return {
        "discretize": _discretize(),
        "discrete_place_gain": _discrete_place_gain(),
        "discrete_lqr_gain": _discrete_lqr_gain(),
        "simulate_sampled": _simulate_sampled(),
        "largest_sample_period": _largest_sample_period(),
    }
