"""The public cases of exercise 6 (:mod:`pendlab_grader.ex06_output_feedback`): preset A's
design judged by its poles and by the noisy loop run with it, the observed loop against the
recorded run on the recorded noise, and the recorded Kalman gain."""

from __future__ import annotations

import control
import numpy as np

from pendlab.params import PRESETS

from ..checks import FASTER_RULE, describe, linear_model, rng_for
from ..public_cases.forms import case, close, part, parts, reader, reject, require, within
from . import checks as ex06
from .answers import observed_loop

__all__ = ["cases"]

TRAJECTORY = within(1e-3, 1e-3)


def _bounds(values) -> list[float | None]:
    """Bands as the data holds them: None where a state is not bounded."""
    return [float(v) if np.isfinite(v) else None for v in values]


def _output_feedback_gains() -> list[dict]:
    (p,) = ex06.design_cases(False)
    where = f"for {describe(p)}"
    sensor, actuator = ex06.DESIGN_NOISE
    # The design check's run from φ0 = 0.1 rad with the noise it states; in the self-check the
    # course's own simulation runs it, with noise of the same sizes drawn from this seed.
    loop = {
        "x0": list(ex06.X0),
        "t_final": ex06.T_FINAL,
        "points": ex06.GRID.size,
        "sensor": list(sensor),
        "actuator": actuator,
        "noise_period": float(ex06.GRID[1] - ex06.GRID[0]),
        "seed": int(rng_for(f"{ex06.ASSIGNMENT}/gains/noise/{describe(p)}").integers(2**31)),
        "late_from": ex06.T_FINAL - 3.0,
        "settled": _bounds(ex06.SETTLED),
        "estimated": _bounds(ex06.ESTIMATED),
    }
    steps = [
        reject(
            f"A − BK is not stable {where}: check K and the sign of u = −K x̂",
            {"stable": "A - B K", "not": True},
        ),
        reject(f"A − LC is not stable {where}: check L", {"stable": "A - L C", "not": True}),
        require(
            f"the observer is slower than the controller {where}: {FASTER_RULE} (the poles of "
            "A − LC and of A − BK)",
            {"faster": "A - L C", "than": "A - B K"},
        ),
        reject(
            f"the observed nonlinear loop loses the rod {where} from φ0 = 0.1 rad",
            {"noisy_loop": loop, "is": "lost"},
        ),
        reject(
            f"the observed nonlinear loop with noise does not settle near upright {where} "
            f"within {ex06.T_FINAL - 3:g} s from φ0 = 0.1 rad",
            {"noisy_loop": loop, "is": "unsettled"},
        ),
        reject(
            f"the estimation error x − x̂ does not die out {where}",
            {"noisy_loop": loop, "is": "estimate"},
        ),
    ]
    read = parts(
        "output_feedback_gains(p) should return two arrays: (K, L)",
        part("K", reader("gain", f"K of output_feedback_gains {where}")),
        part("L", reader("observer_gain", f"L of output_feedback_gains {where}")),
    )
    return [case("output_feedback_gains", [p], read, steps, context=where, params=p)]


def _simulate_output_feedback() -> list[dict]:
    grid, p, x0 = ex06.SIM_GRID, PRESETS["A"], np.array(ex06.X0)
    noise = ex06._noise(f"{ex06.ASSIGNMENT}/sim/A", grid=grid)
    K, L = ex06._placed(p)
    where = f"for {describe(p)} from x0 = ({', '.join(f'{v:g}' for v in x0)})"
    X, Xhat, U = observed_loop(p, K, L, x0, grid, noise.w, noise.eta)
    if X.shape[1] != grid.size:  # the case is chosen so that the loop keeps the rod
        raise AssertionError(f"the grader's observed loop lost the rod {where}")
    differs = (
        f"differs from the grader's run on the same noise {where} — the plant gets "
        "u = −K x̂ + w, the observer sees y = C x + η and the commanded −K x̂, x̂(0) = 0, the "
        "noise is interpolated linearly between the points of t; use rtol=1e-7, atol=1e-9"
    )
    steps = [
        require(f"X {differs}", close("X", X, TRAJECTORY)),
        require(f"Xhat {differs}", close("Xhat", Xhat, TRAJECTORY)),
        require(
            f"U differs from the grader's run {where}: U is the force the plant gets, −K x̂ + w, "
            "at the times t",
            close("U", U, TRAJECTORY),
        ),
    ]
    read = parts(
        "simulate_output_feedback should return three arrays: (X, Xhat, U)",
        part("X", reader("trajectory", "X of simulate_output_feedback", times=grid.size)),
        part("Xhat", reader("trajectory", "Xhat of simulate_output_feedback", times=grid.size)),
        part(
            "U",
            reader(
                "forces",
                "U of simulate_output_feedback",
                sizes=[grid.size],
                message=f"U has ⟨size⟩ values; expected one force per time in t ({grid.size})",
            ),
        ),
    )
    args = [p, K, L, x0, grid, noise.w, noise.eta]
    return [case("simulate_output_feedback", args, read, steps, context=where, params=p)]


def _kalman_gain() -> list[dict]:
    made = []
    for p, actuator, sensor in ex06.kalman_cases(False):
        # Noise on which the Kalman gain beats the placed observer by a margin, as the check
        # draws it: an L as close to the recorded gain as the check requires beats it too.
        noise = ex06.kalman_noise(p, actuator, sensor)
        QN, RN = noise.intensities()
        where = f"for {describe(p)}, QN = {QN[0, 0]:.3g}, RN = diag({RN[0, 0]:.3g}, {RN[1, 1]:.3g})"
        A, B, C = linear_model(p)
        expected = control.lqe(A, B, C, QN, RN)[0]
        steps = [
            require(
                f"L is not the steady-state Kalman gain {where}: the actuator noise enters through "
                "B (control.lqe(A, B, C, QN, RN)), QN is its intensity, RN the sensor's",
                close("answer", expected, within(1e-3, 1e-6 * np.max(np.abs(expected)))),
            )
        ]
        read = reader("observer_gain", f"kalman_gain {where}")
        made.append(case("kalman_gain", [p, QN, RN], read, steps, context=where, params=p))
    return made


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 6, by grade_id."""
    return {
        "output_feedback_gains": _output_feedback_gains(),
        "simulate_output_feedback": _simulate_output_feedback(),
        "kalman_gain": _kalman_gain(),
    }
