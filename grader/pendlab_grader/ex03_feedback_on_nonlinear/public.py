"""The public cases of exercise 3 (:mod:`pendlab_grader.ex03_feedback_on_nonlinear`): the gains
judged by catching the rod of the nonlinear model, the closed loop by the recorded run."""

from __future__ import annotations

import control
import numpy as np

from pendlab.design import lqr_weights
from pendlab.params import PRESETS

from ..checks import describe, linear_model, reference_run
from ..public_cases.forms import accept, arg, case, close, fail, reader, reject, require, within
from . import checks as ex03

__all__ = ["cases", "catch_steps"]

TRAJECTORY = within(1e-3, 1e-3)


def catch_steps(p, angles, who: str, horizon: float = ex03.T_CAUGHT) -> list[dict]:
    """How a gain is judged by the rod it catches: A − BK stable, then from each start angle at
    rest the nonlinear loop caught (:func:`pendlab.simulation.reference_run`) by `horizon`."""
    unstable = {"stable": "A - B K", "not": True}
    steps = [
        reject(
            f"{who} does not stabilise the linearised model of {describe(p)} — −K would: this "
            "course uses u = −Kx",
            unstable,
            {"stable": "A + B K"},
        ),
        reject(f"{who} does not stabilise the linearised model of {describe(p)}", unstable),
    ]
    for phi0 in angles:
        start = f"the nonlinear model of {describe(p)} from φ0 = {phi0:g} rad"
        run = {"from": [0.0, 0.0, float(phi0), 0.0], "horizon": horizon}
        steps += [
            reject(
                f"{who} stabilises the linear model but not {start}: the rod falls",
                {"outcome": run, "is": "fell"},
            ),
            reject(
                f"{who} stabilises the linear model but not {start}: the cart runs away",
                {"outcome": run, "is": "diverged"},
            ),
            reject(
                f"{who} keeps the rod of {start} up, but it is not upright and still after "
                f"{horizon:g} s (|φ| < 0.01 rad, |ω| < 0.05 rad/s): the loop is too slow — "
                "place its poles further left",
                {"outcome": run, "is": "unsettled"},
            ),
        ]
    return steps


def _gains_on_nonlinear() -> list[dict]:
    p, angles = PRESETS["A"], (0.1, 0.2)
    where = f"for {describe(p)}"
    return [
        case(
            "place_gain",
            [p, list(ex03.POLES)],
            reader("gain", f"place_gain {where}"),
            catch_steps(p, angles, "K from place_gain"),
            context=where,
            params=p,
        ),
        case(
            "lqr_gain",
            [p, *lqr_weights()],
            reader("gain", f"lqr_gain {where}"),
            catch_steps(p, angles, "K from lqr_gain"),
            context=where,
            params=p,
        ),
    ]


def _simulate_feedback() -> list[dict]:
    t = np.linspace(0.0, 8.0, 401)
    p, x0 = PRESETS["A"], np.array([0.0, 0.0, 0.5, 0.0])
    A, B, _ = linear_model(p)
    K = control.place(A, B, ex03.POLES)
    where = f"for {describe(p)} from x0 = ({', '.join(f'{v:g}' for v in x0)})"
    reference, _, fell = reference_run(p, x0, t, K=K)
    if fell:  # the case is chosen so that the loop catches the rod
        raise AssertionError(f"reference run fell {where}")
    steps = [
        require(
            "the first column of simulate_feedback(p, K, x0, t) is not x0",
            close({"part": "answer", "column": 0}, arg(2), within(0.0, 1e-9)),
        ),
        accept(close("answer", reference, TRAJECTORY)),
        reject(
            f"the rod falls in your closed loop {where}, but u = −Kx with this K catches it — "
            "check the sign: the force is u = −K x",
            {"falls": "answer"},
        ),
        reject(
            f"your run {where} is the linearised closed loop; simulate the nonlinear model",
            close("answer", ex03._linear_run(p, K, x0, t), within(1e-3, 1e-3)),
        ),
        fail(
            f"your closed loop {where} departs from the nonlinear model under u = −Kx — check the "
            "model, the feedback and the integrator's tolerances (rtol=1e-8, atol=1e-8)"
        ),
    ]
    read = reader("trajectory", "simulate_feedback(p, K, x0, t)", times=t.size)
    return [case("simulate_feedback", [p, K, x0, t], read, steps, context=where, params=p)]


def _catching_gain() -> list[dict]:
    made = []
    for name in ("A", "C"):  # the visible presets of the design check
        p = PRESETS[name]
        where = f"for {describe(p)}"
        made.append(
            case(
                "catching_gain",
                [p],
                reader("gain", f"catching_gain {where}"),
                catch_steps(p, ex03.DESIGN_ANGLES, "K"),
                context=where,
                params=p,
            )
        )
    return made


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 3, by grade_id."""
    return {
        "gains_on_nonlinear": _gains_on_nonlinear(),
        "simulate_feedback": _simulate_feedback(),
        "catching_gain": _catching_gain(),
    }
