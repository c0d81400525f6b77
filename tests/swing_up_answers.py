"""Exercise 8's answers as a student writes them, and its typical mistakes as edits of them.

The answers are source text, executed in the namespace a check sees, so that the functions call
each other through that namespace as a notebook's do (and the grader's bound versions stand in
for them). Used by ``test_ex08_checks.py``, ``test_checks.py`` and the nbgrader round trip.
"""

from __future__ import annotations

SWING_UP = """
import math

import control
import numpy as np

import pendlab

SAMPLE_TIME = 0.01
WEIGHTS = (10.0, 1.0, 10.0, 1.0)


def rod_energy(x, p):
    _, _, phi, omega = x
    return (2.0 / 3.0) * p.m * p.l**2 * omega**2 + p.m * p.g * p.l * math.cos(phi)


def pumping_acceleration(x, p):
    upright = p.m * p.g * p.l
    error = (rod_energy(x, p) - upright) / upright
    sigma = x[3] * math.cos(x[2]) / math.sqrt(3.0 * p.g / (4.0 * p.l))
    if abs(sigma) < 0.05:
        sigma = -0.05 if sigma < 0 else 0.05
    return 0.5 * p.g * min(max(2.0 * error * sigma, -1.0), 1.0)


def swing_up_force(x, p, u_max):
    w_c = 0.3 * math.sqrt(3.0 * p.g / (4.0 * p.l))
    a = pumping_acceleration(x, p) - w_c**2 * x[0] - 2.0 * w_c * x[1]
    free = pendlab.dynamics(x, 0.0, p)[1]
    per_newton = pendlab.dynamics(x, 1.0, p)[1] - free
    return min(max((a - free) / per_newton, -u_max), u_max)


def balancing_gain(p):
    sampled = control.c2d(pendlab.linearize(p), SAMPLE_TIME, "zoh")
    K, _, _ = control.dlqr(sampled.A, sampled.B, np.diag(WEIGHTS), 1.0)
    return K


def wrap(phi):
    return math.pi - (math.pi - phi) % (2.0 * math.pi)


def in_balancing_region(x, K, u_max):
    x = np.array(x, dtype=float)
    x[2] = wrap(x[2])
    return bool(abs(x[2]) < 0.5 and abs((np.asarray(K) @ x).item()) < u_max)


def swing_up_controller(p, u_max):
    K = balancing_gain(p)

    def controller(x):
        if in_balancing_region(x, K, u_max):
            x = np.array(x, dtype=float)
            x[2] = wrap(x[2])
            return min(max(-(K @ x).item(), -u_max), u_max)
        return swing_up_force(x, p, u_max)

    return controller
"""

#: The names the answers define that a check grades.
GRADED = (
    "rod_energy",
    "pumping_acceleration",
    "swing_up_force",
    "balancing_gain",
    "in_balancing_region",
    "swing_up_controller",
)

#: Exercise 8's typical mistakes, by the name of a student who makes it: (the edit of SWING_UP,
#: the check that must fail, a pattern its message must match).
MISTAKES = {
    "pumping-reversed": (  # the pumping sign reversed: energy drained
        ("return 0.5 * p.g * min", "return -0.5 * p.g * min"),
        "pumping_acceleration",
        "pumping sign is reversed",
    ),
    "switch-never-happens": (  # φ not wrapped: the rod spins
        ("    x[2] = wrap(x[2])\n    return bool", "    return bool"),
        "in_balancing_region",
        r"wrap φ to \(−π, π\]",
    ),
    "switching-too-far": (  # the rod falls
        (
            "return bool(abs(x[2]) < 0.5 and abs((np.asarray(K) @ x).item()) < u_max)",
            "return bool(abs(wrap(x[2])) < 1.2)",
        ),
        "in_balancing_region",
        "switching that far from upright, the rod falls",
    ),
    "cart-runs-off": (  # no centering terms
        (
            "a = pumping_acceleration(x, p) - w_c**2 * x[0] - 2.0 * w_c * x[1]",
            "a = pumping_acceleration(x, p)",
        ),
        "swing_up_force",
        "nothing brings the cart back",
    ),
    "controller-never-switches": (
        ("        if in_balancing_region(x, K, u_max):", "        if False:"),
        "swing_up_controller",
        "switch to the balancing gain",
    ),
}


def edited(edit: tuple[str, str] | None = None) -> str:
    """SWING_UP with one edit (old, new) made; the edit must apply exactly once."""
    if edit is None:
        return SWING_UP
    old, new = edit
    if SWING_UP.count(old) != 1:
        raise ValueError(f"the edit {old!r} does not apply once")
    return SWING_UP.replace(old, new)


def namespace(edit: tuple[str, str] | None = None) -> dict:
    """A fresh namespace holding the answers, with one edit made."""
    space: dict = {}
    exec(edited(edit), space)
    return space
