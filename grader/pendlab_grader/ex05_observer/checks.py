"""Checks of exercise 5, the observer: observability, the gain L and the choice of its poles."""

from __future__ import annotations

import control
import numpy as np

from pendlab.params import PRESETS

from ..base import CheckFailed, graded_check
from ..checks import (
    FASTER_RULE,
    FROM_P,
    as_array,
    as_observer_gain,
    call,
    describe,
    diagnosed,
    drawn_poles,
    linear_model,
    observer_is_faster,
    parameter_sets,
    poles_match,
    rng_for,
)
from . import spec
from .spec import DRAWN_FAST_POLES, DRAWN_REPEATED_POLES, POLES

ASSIGNMENT = spec.ID


@graded_check(ASSIGNMENT, "observability_matrix")
def check_observability_matrix(answers, hidden):
    for p in parameter_sets(f"{ASSIGNMENT}/obsv", hidden):
        A, _, C = linear_model(p)
        answer = call(answers, "observability_matrix", p, context=f"for {describe(p)}")
        what = f"observability_matrix(p) for {describe(p)}"
        O = as_array(answer, what)
        if O.shape == (4, 8):
            raise CheckFailed(f"{what} has shape (4, 8); expected (8, 4) — did you transpose?")
        if O.shape != (8, 4):
            raise CheckFailed(f"{what} has shape {O.shape}; expected (8, 4): C, CA, CA², CA³")
        expected = control.obsv(A, C)
        if not np.allclose(O, expected, rtol=1e-6, atol=1e-9):
            raise CheckFailed(f"{what}: {_first_wrong_block(O, expected)}")


_POWERS = ("C", "CA", "CA²", "CA³")


def _first_wrong_block(O, expected) -> str:
    """Which 2 × 4 block of O is wrong, and what it equals instead, if it is another block."""
    for k in range(4):
        mine = O[2 * k : 2 * k + 2]
        if np.allclose(mine, expected[2 * k : 2 * k + 2], rtol=1e-6, atol=1e-9):
            continue
        rows = f"rows {2 * k + 1}–{2 * k + 2}"
        for j in range(4):
            if j != k and np.allclose(mine, expected[2 * j : 2 * j + 2], rtol=1e-6, atol=1e-9):
                return (
                    f"{rows} should be {_POWERS[k]} but are {_POWERS[j]} — stack the blocks in the "
                    "order C, CA, CA², CA³"
                )
        return f"{rows} should be {_POWERS[k]} of the upright linearisation's A and C"
    return "it is not [C; CA; CA²; CA³]"  # pragma: no cover - some block differs


def _diagnose(L, p, A, C, poles):
    if poles_match(np.linalg.eigvals(A + L @ C), poles):
        return "these poles are those of A + LC; the observer's error obeys ė = (A − LC) e"
    if poles_match(np.linalg.eigvals(A - L @ C), np.linalg.eigvals(A)):
        return "A − LC still has the poles of the open loop: L does not move them"
    if poles_match(np.linalg.eigvals(A - C.T @ L.T), poles):
        return "L works for A − CᵀLᵀ, not A − LC — use duality: L = place(Aᵀ, Cᵀ, poles)ᵀ"
    if p != PRESETS["A"]:
        A_a, _, _ = linear_model("A")
        if poles_match(np.linalg.eigvals(A_a - L @ C), poles):
            return f"L is right for preset A but not for {describe(p)} — {FROM_P}"
    return f"the poles of A − LC are not the requested ones for {describe(p)}"


@graded_check(ASSIGNMENT, "observer_gain")
def check_observer_gain(answers, hidden):
    rng = rng_for(f"{ASSIGNMENT}/gain/poles")
    for p in parameter_sets(f"{ASSIGNMENT}/gain", hidden):
        A, _, C = linear_model(p)
        pole_sets = [POLES]
        if hidden:
            pole_sets.append(drawn_poles(rng, *DRAWN_REPEATED_POLES, pairs=True))
            pole_sets.append(drawn_poles(rng, *DRAWN_FAST_POLES))
        for poles in pole_sets:
            answer = call(answers, "observer_gain", p, list(poles), context=f"for {describe(p)}")
            L = as_observer_gain(answer, f"L = observer_gain(p, poles) for {describe(p)}")
            if not poles_match(np.linalg.eigvals(A - L @ C), poles):
                raise diagnosed(_diagnose(L, p, A, C, poles))


#: The controller pole set the observer's poles must beat in the visible case.
CONTROLLER_POLES = ((-1.0, -2.0, -3.0, -4.0),)


def other_controller_poles(rng: np.random.Generator) -> list[tuple[complex, ...]]:
    """The hidden cases' controller poles, drawn: slower, faster, and complex pairs as LQR
    gives them (the task says they may be)."""
    pairs = []
    for low, high in ((0.5, 1.5), (2.5, 4.5)):
        pole = complex(-rng.uniform(low, high), rng.uniform(0.3, 1.5))
        pairs += [pole, pole.conjugate()]
    return [
        drawn_poles(rng, 2.5, 0.3, spacing=0.3),
        drawn_poles(rng, 30.0, 10.0, spacing=1.0),
        tuple(pairs),
    ]


def _show(poles) -> str:
    return (
        "["
        + ", ".join(
            f"{complex(p).real:.3g}" + (f"{complex(p).imag:+.3g}j" if complex(p).imag else "")
            for p in poles
        )
        + "]"
    )


def _poles(value, what):
    if value is None:
        raise CheckFailed(f"{what} is None — did you forget a `return`?")
    try:
        poles = np.asarray(value, dtype=complex).ravel()
    except Exception:  # an answer's own __array__ or __complex__ may raise anything
        raise CheckFailed(f"{what} cannot be read as a list of numbers") from None
    if poles.size != 4:
        raise CheckFailed(f"{what} has {poles.size} poles; expected 4, one per state")
    if not np.all(np.isfinite(poles)):
        raise CheckFailed(f"{what} contains NaN or infinite values")
    return poles


@graded_check(ASSIGNMENT, "observer_poles")
def check_observer_poles(answers, hidden):
    cases = list(CONTROLLER_POLES)
    if hidden:
        cases += other_controller_poles(rng_for(f"{ASSIGNMENT}/observer_poles"))
    for controller in cases:
        try:
            answer = call(answers, "observer_poles", list(controller))
        except CheckFailed as failure:
            if "TypeError" in str(failure) and "complex" in str(failure):
                raise CheckFailed(
                    f"{failure} — controller_poles may be complex (here {_show(controller)}): "
                    "compare their real parts, np.real(controller_poles)"
                ) from None
            raise
        poles = _poles(answer, "observer_poles(controller_poles)")
        shown = f"your poles {_show(poles)} for the controller poles {_show(controller)}"
        if np.max(poles.real) >= 0:
            raise CheckFailed(f"some observer poles are not stable ({shown}): every real part < 0")
        if not observer_is_faster(poles, controller):
            raise CheckFailed(
                f"some observer poles are not faster than the controller's ({shown}). Faster "
                f"means: {FASTER_RULE}"
            )
        if np.any(np.abs(poles.imag) > 0) and not poles_match(poles, np.conj(poles)):
            raise CheckFailed("complex observer poles must come in conjugate pairs")
