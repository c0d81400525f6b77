"""The public cases of exercise 5 (:mod:`pendlab_grader.ex05_observer`): preset A's observability
matrix against the recorded one, the observer gain by the poles of A − LC, and observer poles
left of the controller poles {−1, −2, −3, −4}."""

from __future__ import annotations

import control
import numpy as np

from pendlab.params import PRESETS
from pendlab.selfcheck.reading import show_poles

from ..checks import FASTER_RULE, describe, linear_model
from ..public_cases.forms import accept, case, close, fail, reader, reject, require, within
from . import checks as ex05

__all__ = ["cases"]


def _observability_matrix() -> list[dict]:
    p = PRESETS["A"]
    A, _, C = linear_model(p)
    expected = control.obsv(A, C)
    where = f"for {describe(p)}"
    what = f"observability_matrix(p) {where}"
    blocks = {
        "to": expected,
        "rows": 2,
        "names": list(ex05._POWERS),
        "tolerance": within(1e-6, 1e-9),
    }
    steps = [
        accept(close("answer", expected, within(1e-6, 1e-9))),
        reject(
            f"{what}: ⟨rows⟩ should be ⟨should⟩ but are ⟨are⟩ — stack the blocks in the order "
            "C, CA, CA², CA³",
            {"wrong_block": "answer", "misplaced": True, **blocks},
        ),
        reject(
            f"{what}: ⟨rows⟩ should be ⟨should⟩ of the upright linearisation's A and C",
            {"wrong_block": "answer", "misplaced": False, **blocks},
        ),
        fail(f"{what}: it is not [C; CA; CA²; CA³]"),
    ]
    read = reader("matrix", what, shape=[8, 4], meaning="C, CA, CA², CA³")
    return [case("observability_matrix", [p], read, steps, context=where, params=p)]


def _observer_gain() -> list[dict]:
    p, poles = PRESETS["A"], np.asarray(ex05.POLES, dtype=float)
    A, _, _ = linear_model(p)
    where = f"for {describe(p)}"
    open_loop = np.real_if_close(np.linalg.eigvals(A))
    steps = [
        accept({"poles_of": "A - L C", "are": poles}),
        reject(
            "these poles are those of A + LC; the observer's error obeys ė = (A − LC) e",
            {"poles_of": "A + L C", "are": poles},
        ),
        reject(
            "A − LC still has the poles of the open loop: L does not move them",
            {"poles_of": "A - L C", "are": open_loop},
        ),
        reject(
            "L works for A − CᵀLᵀ, not A − LC — use duality: L = place(Aᵀ, Cᵀ, poles)ᵀ",
            {"poles_of": "A - Cᵀ Lᵀ", "are": poles},
        ),
        fail(f"the poles of A − LC are not the requested ones {where}"),
    ]
    read = reader("observer_gain", f"L = observer_gain(p, poles) {where}")
    return [case("observer_gain", [p, list(ex05.POLES)], read, steps, context=where, params=p)]


def _observer_poles() -> list[dict]:
    made = []
    for controller in ex05.CONTROLLER_POLES:
        shown = f"your poles ⟨answer⟩ for the controller poles {show_poles(controller)}"
        steps = [
            require(
                f"some observer poles are not stable ({shown}): every real part < 0",
                {"poles_stable": "answer"},
            ),
            require(
                f"some observer poles are not faster than the controller's ({shown}). Faster "
                f"means: {FASTER_RULE}",
                {"poles_left_of": np.asarray(controller, dtype=float)},
            ),
            require(
                "complex observer poles must come in conjugate pairs", {"poles_paired": "answer"}
            ),
        ]
        read = reader("poles", "observer_poles(controller_poles)", count=4)
        made.append(case("observer_poles", [list(controller)], read, steps))
    return made


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 5, by grade_id."""
    return {
        "observability_matrix": _observability_matrix(),
        "observer_gain": _observer_gain(),
        "observer_poles": _observer_poles(),
    }
