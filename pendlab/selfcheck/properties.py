"""Properties judged over many calls of one function, or over a run of the function it returns.

The cases of :mod:`pendlab.selfcheck.steps` judge one call each. These kinds call the student's
function at every recorded state and judge the answers together, or run what it returns:

``energy_pumping``
    a cart acceleration a(x) that moves the rod's energy towards its upright value: nonzero at
    rest hanging, within g, and with the sign of Ê σ wherever the recorded energy error Ê and
    rate σ are not small;
``cart_acceleration``
    a force whose cart acceleration (from the model (11), :mod:`pendlab.kernel`) is the recorded
    pumping acceleration minus k_r r + k_v v, with constants k_r, k_v > 0, within the limit;
``swing_up``
    a controller run at 100 Hz with the force held and clipped
    (:func:`pendlab.simulation.held.held_run`), judged by exercise 8's requirement
    (:func:`pendlab.swing_up.held_since`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import kernel
from ..model import coefficients, equilibrium
from . import reading
from .errors import CheckFailed
from .frames import where_raised
from .records import decode

__all__ = ["PROPERTIES"]


def energy_pumping(answers: Any, case: Mapping[str, Any]) -> None:
    """An acceleration law that pumps the rod's energy towards E_up (see the module)."""
    p = decode(case["params"])
    messages = case["messages"]
    hanging = case["hanging"]
    a = reading.as_number(
        reading.call(answers, case["call"], *decode(hanging["args"]), context=hanging["context"]),
        hanging["what"],
    )
    if abs(a) < 1e-6:
        raise CheckFailed(messages["still"])
    wrong, checked = [], 0
    significant = case["significant"]
    for state in case["states"]:
        here = state["context"]
        a = reading.as_number(
            reading.call(answers, case["call"], *decode(state["args"]), context=here), here
        )
        if abs(a) > p.g * (1 + 1e-9):
            raise CheckFailed(messages["too_large"].format(a=a, here=here))
        e, sigma = state["energy_error"], state["rate"]
        if abs(e) < significant["energy_error"] or abs(sigma) < significant["rate"]:
            continue
        checked += 1
        if a * sigma * e <= 0.0:  # dE/dt = −m l a ω cos φ must have the sign of −Ê
            wrong.append((here, e, a))
    if not wrong:
        return
    if len(wrong) == checked:
        raise CheckFailed(messages["reversed"])
    here, e, a = wrong[0]
    template = messages["short"] if e < 0 else messages["excess"]
    raise CheckFailed(template.format(here=here, e=e, a=a))


def _cart_acceleration(p, x, u: float) -> float:
    return kernel.rates(coefficients(p), x[1], x[2], x[3], u, math.sin, math.cos)[1]


def cart_acceleration(answers: Any, case: Mapping[str, Any]) -> None:
    """A force that gives the cart the pumping acceleration minus k_r r + k_v v (see the
    module)."""
    p, u_max = decode(case["params"]), case["u_max"]
    messages = case["messages"]
    rows, residuals = [], []
    for state in case["states"]:
        x, here = np.asarray(decode(state["args"][0])), state["context"]
        u = reading.as_number(
            reading.call(answers, case["call"], *decode(state["args"]), context=here), here
        )
        if abs(u) > u_max * (1 + 1e-9):
            raise CheckFailed(messages["beyond"].format(u=u, here=here))
        if abs(u) >= u_max * (1 - 1e-6):
            continue
        rows.append((x[0], x[1]))
        residuals.append(_cart_acceleration(p, x, u) - state["pumping"])
    if len(rows) < 8:
        raise CheckFailed(messages["at_limit"].format(count=len(case["states"]) - len(rows)))
    design, d = np.array(rows), np.array(residuals)
    fitted, *_ = np.linalg.lstsq(design, d, rcond=None)
    k_r, k_v = -fitted
    misfit = np.abs(design @ fitted - d)
    if np.all(misfit <= 1e-6 * (1.0 + np.abs(d))):
        if abs(k_r) < 1e-6 and abs(k_v) < 1e-6:
            raise CheckFailed(messages["no_centering"])
        if k_r <= 0 or k_v <= 0:
            raise CheckFailed(messages["pushing"].format(k_r=k_r, k_v=k_v))
        return
    worst = int(np.argmax(misfit))
    raise CheckFailed(
        messages["not_affine"].format(r=rows[worst][0], v=rows[worst][1], misfit=misfit[worst])
    )


def swing_up(answers: Any, case: Mapping[str, Any]) -> None:
    """A controller that swings the rod up from hanging and holds it (see the module)."""
    from ..simulation.held import held_run  # the simulation is the heaviest import
    from ..simulation.reference import FOLLOW_SWINGS
    from ..swing_up import (
        ANGLE_TOLERANCE,
        CART_TOLERANCE,
        SAMPLE_TIME,
        TIME_LIMIT,
        held_since,
        wrap_angle,
    )

    p, u_max, messages = decode(case["params"]), case["u_max"], case["messages"]
    controller = reading.call(
        answers, case["call"], *decode(case["args"]), context=case["context"], returns_function=True
    )
    if not callable(controller):
        raise CheckFailed(messages["not_a_function"].format(type=type(controller).__name__))
    n = math.ceil(TIME_LIMIT / SAMPLE_TIME)
    try:
        run = held_run(
            p,
            lambda x: controller(np.array(x)),
            equilibrium("hanging"),
            SAMPLE_TIME,
            n,
            u_max=u_max,
            stops=FOLLOW_SWINGS,
        )
    except Exception as error:
        where = where_raised(error.__cause__ or error)
        raise CheckFailed(messages["failed"].format(error=error) + where) from None
    t = SAMPLE_TIME * np.arange(run.x.shape[1])
    if run.stopped is None and held_since(t, run.x) is not None:
        return
    asked = float(np.abs(run.asked).max()) if run.asked.size else 0.0
    clipped = messages["clipped"].format(asked=asked) if asked > u_max * (1 + 1e-9) else ""
    phi, r = np.abs(wrap_angle(run.x[2])), np.abs(run.x[0])
    if run.stopped is not None:
        raise CheckFailed(messages["ran_off"].format(clipped=clipped))
    if np.all(phi >= ANGLE_TOLERANCE):
        # How close the rod came says whether it had the energy to come up (its energy is an
        # answer of the exercise, its angle is not).
        closest = float(phi.min())
        template = messages["swings_back"] if closest < case["near"] else messages["short"]
        raise CheckFailed(template.format(closest=closest, clipped=clipped))
    if phi[-1] < ANGLE_TOLERANCE and r[-1] >= CART_TOLERANCE:
        raise CheckFailed(messages["cart_away"].format(r=run.x[0, -1], clipped=clipped))
    turns = int(np.count_nonzero(np.abs(np.diff(wrap_angle(run.x[2]))) > math.pi))
    raise CheckFailed(messages["not_held"].format(turns=turns, clipped=clipped))


#: The kinds of case judged here, by the name the data gives them.
PROPERTIES: dict[str, Callable[[Any, Mapping[str, Any]], None]] = {
    "energy_pumping": energy_pumping,
    "cart_acceleration": cart_acceleration,
    "swing_up": swing_up,
}
