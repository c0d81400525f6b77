"""Running a swing-up as a computer runs it (the chapter "Swinging up" and exercise 8).

- :mod:`pendlab.swing_up.states`: the sample time, the force limit, the angle wrapped;
- :mod:`pendlab.swing_up.requirement`: a controller run at 100 Hz with a zero-order hold, and
  exercise 8's requirement decided on that run.

The swing-up design itself — the rod's energy, the pumping law, the balancing gain and where it
takes over — is exercise 8's answer: it is not part of this package, which students install.
"""

from .requirement import (
    ANGLE_TOLERANCE,
    CART_TOLERANCE,
    HOLD_TIME,
    TIME_LIMIT,
    SwingUpResult,
    check_swing_up,
    forces_until_held,
    held_since,
    held_watch,
    run_digital,
)
from .states import SAMPLE_TIME, U_MAX, wrap_angle

__all__ = [
    "ANGLE_TOLERANCE",
    "CART_TOLERANCE",
    "HOLD_TIME",
    "SAMPLE_TIME",
    "TIME_LIMIT",
    "U_MAX",
    "SwingUpResult",
    "check_swing_up",
    "forces_until_held",
    "held_since",
    "held_watch",
    "run_digital",
    "wrap_angle",
]
