"""Checks of exercise 1, the nonlinear model: ``invpend`` and the open-loop simulation."""

from __future__ import annotations

import numpy as np

from pendlab.model import dynamics, energy
from pendlab.params import PRESETS, Params

from ..base import CheckFailed, graded_check
from ..checks import (
    as_array,
    as_trajectory,
    call,
    describe,
    reference_run,
    rng_for,
    signed,
    unseen_params,
)
from . import spec

ASSIGNMENT = spec.ID
_DERIVATIVES = ("ṙ", "v̇", "φ̇", "ω̇")


def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    low = np.array([-1.0, -2.0, -np.pi, -3.0])
    x = rng.uniform(low, -low, size=(n, 4))
    u = rng.uniform(-5.0, 5.0, size=n)
    return x, u


def _fmt(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{value:.3g}" for value in x) + ")"


@graded_check(ASSIGNMENT, "invpend")
def check_invpend(answers, hidden):
    rng = rng_for(f"{ASSIGNMENT}/invpend")
    sets = list(PRESETS.values())
    if hidden:
        sets += unseen_params(rng, 3)
    passed_without_friction = False
    for p in sets:
        for x, u in zip(*_random_states(rng, 8), strict=True):
            answer = call(answers, "invpend", x.copy(), float(u), p, context=f"for {describe(p)}")
            xdot = as_array(answer, f"invpend(x, u, p) for {describe(p)}")
            if xdot.size != 4:
                raise CheckFailed(
                    f"invpend(x, u, p) returned shape {xdot.shape}; expected (4,), the derivative "
                    "(ṙ, v̇, φ̇, ω̇) of the state"
                )
            xdot = xdot.ravel()
            expected = dynamics(x, u, p)
            wrong = ~np.isclose(xdot, expected, rtol=1e-6, atol=1e-9)
            if np.any(wrong):
                parts = ", ".join(
                    name for name, bad in zip(_DERIVATIVES, wrong, strict=True) if bad
                )
                hint = ""
                if p.b > 0 and passed_without_friction:
                    hint = " — it agrees without friction: check the terms with b"
                raise CheckFailed(
                    f"invpend(x, u, p) is wrong in {parts} for {describe(p)} at x = {_fmt(x)}, "
                    f"u = {u:.3g}{hint}"
                )
        passed_without_friction = passed_without_friction or p.b == 0


def _fall_time(t: np.ndarray, phi: np.ndarray) -> float | None:
    fallen = np.flatnonzero(np.abs(phi) >= np.pi / 2)
    return float(t[fallen[0]]) if fallen.size else None


def _trajectory(answers, p: Params, x0, t: np.ndarray) -> np.ndarray:
    answer = call(
        answers,
        "simulate_open_loop",
        p,
        np.array(x0, dtype=float),
        t.copy(),
        context=f"for {describe(p)}, x0 = {_fmt(np.asarray(x0))}",
    )
    x = as_trajectory(answer, "simulate_open_loop(p, x0, t)", t.size)
    if not np.allclose(x[:, 0], x0, atol=1e-9):
        raise CheckFailed("the first column of simulate_open_loop(p, x0, t) is not x0")
    return x


def _moving_start(rng: np.random.Generator) -> tuple[float, ...]:
    """A start off the equilibrium with the cart and the rod moving (a hidden case)."""
    return (
        float(rng.uniform(-0.3, 0.3)),
        float(rng.uniform(-0.3, 0.3)),
        signed(rng, 0.1, 0.3),
        float(rng.uniform(-0.5, 0.5)),
    )


@graded_check(ASSIGNMENT, "simulate_open_loop")
def check_simulate_open_loop(answers, hidden):
    t = np.linspace(0.0, 4.0, 401)
    cases = [(PRESETS["A"], (0.0, 0.0, 0.1, 0.0))]
    if hidden:
        rng = rng_for(f"{ASSIGNMENT}/simulate")
        p_unseen = unseen_params(rng, 1)[0]
        cases += [
            (PRESETS["B"], (0.0, 0.0, signed(rng, 0.05, 0.3), 0.0)),
            (PRESETS["C"], _moving_start(rng)),
            (PRESETS["B"], (0.0, 0.0, np.pi - signed(rng, 0.1, 0.5), 0.0)),
            (p_unseen, _moving_start(rng)),
        ]
    for p, x0 in cases:
        x = _trajectory(answers, p, x0, t)
        reference, _, _ = reference_run(p, x0, t)
        where = f"for {describe(p)} from x0 = {_fmt(np.asarray(x0))}"
        fall, fall_ref = _fall_time(t, x[2]), _fall_time(t, reference[2])
        if fall_ref is not None and fall is None:
            raise CheckFailed(
                f"the rod never falls {where}, yet upright is unstable — check the signs in "
                "invpend and that the integrator uses it"
            )
        if fall_ref is not None and abs(fall - fall_ref) > 0.02:
            raise CheckFailed(
                f"the rod falls at the wrong time {where} (|φ| reaches π/2 at t = {fall:.2f} s "
                "in your run)"
            )
        if fall_ref is None and fall is not None:
            raise CheckFailed(f"the rod falls over {where}, but it should not")
        if p.b == 0:
            e = np.asarray(energy(x, p))
            drift = np.max(np.abs(e - e[0]))
            if drift > 1e-4 * p.m * p.g * p.l:
                raise CheckFailed(
                    f"the energy of your run changes {where} although b = 0 and u = 0 — the "
                    "integrator is too coarse: use rtol=1e-8, atol=1e-8 in solve_ivp"
                )
        error = np.abs(x - reference)
        if np.any(error > 1e-3 * (1.0 + np.abs(reference))):
            column = int(np.argmax(np.any(error > 1e-3 * (1.0 + np.abs(reference)), axis=0)))
            raise CheckFailed(
                f"your trajectory {where} departs from the nonlinear model from "
                f"t = {t[column]:.2f} s on — check invpend and the integrator's tolerances"
            )
