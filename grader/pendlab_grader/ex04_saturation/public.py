"""The public cases of exercise 4 (:mod:`pendlab_grader.ex04_saturation`): the saturated loop of
preset A against the recorded run, and the recorded result of the grader's bisection."""

from __future__ import annotations

import numpy as np

from pendlab.params import PRESETS

from ..checks import reference_run
from ..public_cases.forms import (
    accept,
    arg,
    case,
    close,
    fail,
    law,
    part,
    parts,
    reader,
    reject,
    require,
    within,
)
from . import checks as ex04

__all__ = ["cases"]

TRAJECTORY = within(1e-3, 1e-3)


def _force_steps(where: str, u_max: float) -> list[dict]:
    """The steps every run of simulate_saturated takes first: U within ±u_max, and U the
    saturated force sat(−K x) of the student's own X."""
    return [
        reject(
            f"the applied force exceeds u_max {where}",
            {"exceeds": "U", "bound": u_max * (1 + 1e-6) + 1e-9},
        ),
        require(
            f"U is not the saturated force sat(−K x) of your own run {where}",
            close("U", law(arg(1), "X", u_max=arg(3)), within(1e-3, 1e-3 * u_max)),
        ),
    ]


def _simulate_saturated() -> list[dict]:
    t = np.linspace(0.0, 10.0, 501)
    p, design, u_max, x0 = PRESETS["A"], "place", 2.0, np.array([0.0, 0.0, 0.15, 0.0])
    K = ex04.gain(p, design)
    where = ex04._where(p, design, u_max)
    reference, _, _ = reference_run(p, x0, t, K=K, u_max=u_max)
    unsaturated, _, _ = reference_run(p, x0, t, K=K)
    read = parts(
        "simulate_saturated should return two arrays: (X, U)",
        part("X", reader("trajectory", "X of simulate_saturated", times=t.size)),
        part(
            "U",
            reader(
                "forces",
                "U of simulate_saturated",
                sizes=[t.size],
                message=f"U has ⟨size⟩ values; expected one force per time in t ({t.size})",
            ),
        ),
    )
    steps = [
        *_force_steps(where, u_max),
        accept(close("X", reference, TRAJECTORY)),
        reject(
            f"your plant is driven by the unsaturated force −K x {where}: the Saturation block "
            "belongs between the gain and the plant, so the plant gets sat(−K x)",
            close("X", unsaturated, TRAJECTORY),
        ),
        fail(
            f"your saturated loop {where} departs from the nonlinear model under "
            "u = sat(−K x) — check the model, the clipping and the tolerances"
        ),
    ]
    args = [p, K, x0, u_max, t]
    return [
        case("simulate_saturated", args, read, steps, context=where, params=p),
        _falling_start(p, K, u_max, t),
    ]


def _falling_start(p, K, u_max: float, t: np.ndarray) -> dict:
    """The start of preset A from which the saturated loop loses the rod: the run must stop at
    the fall, with fewer columns, within one time of the grader's."""
    x0 = np.array([0.0, 0.0, ex04.FALLING_START, 0.0])
    where = ex04._where(p, "place", u_max)
    reference, _, fell = reference_run(p, x0, t, K=K, u_max=u_max)
    valid = int(np.count_nonzero(np.isfinite(reference[0])))
    if not fell or valid >= t.size - 1:  # the case is chosen so that the rod falls early
        raise AssertionError(f"the grader's saturated loop does not lose the rod {where}")
    reference = reference[:, :valid]
    unsaturated, _, _ = reference_run(p, x0, t, K=K)
    stop_at_the_fall = (
        f"your run {where} does not stop where the rod falls, after t = {t[valid - 1]:.2f} s: "
        "stop it at |φ| = π/2, with the event terminal"
    )
    read = parts(
        "simulate_saturated should return two arrays: (X, U)",
        part("X", reader("samples", "X of simulate_saturated", samples=t.size)),
        part(
            "U",
            reader(
                "forces",
                "U of simulate_saturated",
                per_column_of="X",
                message="U has ⟨size⟩ values; expected one per column of X (⟨columns⟩)",
            ),
        ),
    )
    steps = [
        *_force_steps(where, u_max),
        reject(
            f"the rod falls {where}, but your run goes on to the end of t: stop it when the rod "
            "falls (a terminal event at |φ| = π/2), so that fewer columns come back",
            {"fewer_columns": "X", "than": t.size, "not": True},
        ),
        reject(stop_at_the_fall, {"fewer_columns": "X", "than": valid - 1}),
        reject(stop_at_the_fall, {"fewer_columns": "X", "than": valid + 2, "not": True}),
        accept(close("X", reference, TRAJECTORY, columns="common")),
        reject(
            f"your plant is driven by the unsaturated force −K x {where}: the Saturation block "
            "belongs between the gain and the plant, so the plant gets sat(−K x)",
            close("X", unsaturated, TRAJECTORY, columns="common"),
        ),
        fail(
            f"your saturated loop {where} departs from the nonlinear model under "
            "u = sat(−K x) — check the model, the clipping and the tolerances"
        ),
    ]
    args = [p, K, x0, u_max, t]
    return case("simulate_saturated", args, read, steps, context=where, params=p)


def _largest_angle() -> list[dict]:
    p, design, u_max = PRESETS["A"], "lqr", 2.0
    K = ex04.gain(p, design)
    where = ex04._where(p, design, u_max)
    expected = ex04.largest_angle(p, K, u_max)
    read = reader(
        "number",
        f"largest_angle {where}",
        message="largest_angle should return one angle [rad]; got shape ⟨shape⟩",
    )
    steps = [
        accept(close("answer", expected, within(0.0, 0.01 + 0.02 * expected))),
        reject(
            f"the saturated loop does not catch the rod from your angle {where}: do you decide "
            "with `caught` after T_FINAL = 15 s of simulate_saturated, and return the lower end "
            "of the final interval?",
            {"above": "answer", "value": expected},
        ),
        fail(
            f"the saturated loop still catches the rod from angles larger than yours {where} — "
            "bisect until the interval is below 0.001 rad"
        ),
    ]
    return [case("largest_angle", [p, K, u_max], read, steps, context=where, params=p)]


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 4, by grade_id."""
    return {"simulate_saturated": _simulate_saturated(), "largest_angle": _largest_angle()}
