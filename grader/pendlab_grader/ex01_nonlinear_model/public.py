"""The public cases of exercise 1 (:mod:`pendlab_grader.ex01_nonlinear_model`): ``invpend`` at
the presets' random states, and the open-loop run of preset A from φ0 = 0.1 rad."""

from __future__ import annotations

import numpy as np

from pendlab.model import dynamics
from pendlab.params import PRESETS

from ..checks import describe, reference_run, rng_for
from ..public_cases.forms import arg, case, close, reader, reject, require, within
from . import checks as ex01

__all__ = ["cases"]

#: The trajectory's tolerance: every entry within 10⁻³ (relative, above one).
TRAJECTORY = within(1e-3, 1e-3)


def _invpend() -> list[dict]:
    rng = rng_for(f"{ex01.ASSIGNMENT}/invpend")
    made = []
    for p in PRESETS.values():  # the visible cases: every preset, A (no friction) first
        hint = " — it agrees without friction: check the terms with b" if p.b > 0 else ""
        for x, u in zip(*ex01._random_states(rng, 8), strict=True):
            where = f"for {describe(p)}"
            message = (
                f"invpend(x, u, p) is wrong in ⟨parts⟩ {where} at x = {ex01._fmt(x)}, "
                f"u = {u:.3g}{hint}"
            )
            made.append(
                case(
                    "invpend",
                    [x.copy(), float(u), p],
                    reader(
                        "vector",
                        f"invpend(x, u, p) {where}",
                        size=4,
                        message="invpend(x, u, p) returned shape ⟨shape⟩; expected (4,), the "
                        "derivative (ṙ, v̇, φ̇, ω̇) of the state",
                    ),
                    [
                        require(
                            message,
                            close(
                                "answer",
                                dynamics(x, u, p),
                                within(1e-6, 1e-9),
                                names=list(ex01._DERIVATIVES),
                            ),
                        )
                    ],
                    context=where,
                )
            )
    return made


def _simulate_open_loop() -> list[dict]:
    t = np.linspace(0.0, 4.0, 401)
    p, x0 = PRESETS["A"], np.array([0.0, 0.0, 0.1, 0.0])
    reference, _, _ = reference_run(p, x0, t)
    where = f"for {describe(p)} from x0 = {ex01._fmt(x0)}"
    first = {"part": "answer", "column": 0}
    steps = [
        require(
            "the first column of simulate_open_loop(p, x0, t) is not x0",
            close(first, arg(1), within(0.0, 1e-9)),
        )
    ]
    fall = ex01._fall_time(t, reference[2])
    if fall is not None:
        steps += [
            reject(
                f"the rod never falls {where}, yet upright is unstable — check the signs in "
                "invpend and that the integrator uses it",
                {"never_falls": "answer"},
            ),
            reject(
                f"the rod falls at the wrong time {where} (|φ| reaches π/2 at t = ⟨fall:.2f⟩ s "
                "in your run)",
                {"fall_time_off": "answer", "times": arg(2), "at": fall, "by": 0.02},
            ),
        ]
    else:
        steps.append(reject(f"the rod falls over {where}, but it should not", {"falls": "answer"}))
    if p.b == 0:
        steps.append(
            reject(
                f"the energy of your run changes {where} although b = 0 and u = 0 — the "
                "integrator is too coarse: use rtol=1e-8, atol=1e-8 in solve_ivp",
                {"energy_drifts": "answer", "by": 1e-4 * p.m * p.g * p.l},
            )
        )
    steps.append(
        require(
            f"your trajectory {where} departs from the nonlinear model from t = ⟨t:.2f⟩ s on "
            "— check invpend and the integrator's tolerances",
            close("answer", reference, TRAJECTORY, times=arg(2)),
        )
    )
    read = reader("trajectory", "simulate_open_loop(p, x0, t)", times=t.size)
    context = f"for {describe(p)}, x0 = {ex01._fmt(x0)}"
    return [
        case("simulate_open_loop", [p, x0, t], read, steps, context=context, params=p),
    ]


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 1, by grade_id."""
    return {"invpend": _invpend(), "simulate_open_loop": _simulate_open_loop()}
