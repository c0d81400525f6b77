"""The public cases of exercise 2 (:mod:`pendlab_grader.ex02_state_feedback`): preset A's gains,
the placed one judged by the poles of A − BK, the LQR one by the recorded gain."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS

from ..checks import describe, linear_model
from ..public_cases.forms import accept, case, close, fail, norm_within, reader, reject
from . import checks as ex02

__all__ = ["cases", "placed_gain_steps"]


def _poles(values) -> np.ndarray:
    return np.real_if_close(np.asarray(values, dtype=complex))


def placed_gain_steps(p, poles) -> list[dict]:
    """How a gain placed at `poles` is judged: by the poles of A − BK, and its typical
    mistakes by theirs."""
    A, _, _ = linear_model(p)
    wanted = np.asarray(poles, dtype=float)
    return [
        accept({"poles_of": "A - B K", "are": wanted}),
        reject(
            "these poles are placed for u = +Kx; this course uses u = −Kx (negate K)",
            {"poles_of": "A + B K", "are": wanted},
        ),
        reject(
            "A − BK still has the poles of the open loop: K does not move them",
            {"poles_of": "A - B K", "are": _poles(np.linalg.eigvals(A))},
        ),
        fail(f"the closed-loop poles of A − BK are not the requested ones for {describe(p)}"),
    ]


def _place_gain() -> list[dict]:
    p = PRESETS["A"]
    where = f"for {describe(p)}"
    read = reader("gain", f"place_gain(p, poles) {where}")
    steps = placed_gain_steps(p, ex02.POLES)
    return [case("place_gain", [p, list(ex02.POLES)], read, steps, context=where, params=p)]


def _lqr_gain() -> list[dict]:
    p, (Q, R) = PRESETS["A"], lqr_weights()
    A, B, _ = linear_model(p)
    expected = control.lqr(A, B, Q, R)[0]
    where = f"for {describe(p)}"
    tolerance = norm_within(expected, 1e-4)
    steps = [
        accept(close("answer", expected, tolerance)),
        reject(
            "this gain is for u = +Kx; this course uses u = −Kx (negate K)",
            close("answer", -expected, tolerance),
        ),
        reject(
            f"A − BK is not stable {where}, so K cannot be the LQR gain",
            {"stable": "A - B K", "not": True},
        ),
        fail(
            f"K stabilises the loop {where} but is not the LQR gain of the Q and R passed in — "
            "check which weight goes where in the Riccati equation"
        ),
    ]
    read = reader("gain", f"lqr_gain(p, Q, R) {where}")
    return [case("lqr_gain", [p, Q, R], read, steps, context=where, params=p)]


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 2, by grade_id."""
    return {"place_gain": _place_gain(), "lqr_gain": _lqr_gain()}
