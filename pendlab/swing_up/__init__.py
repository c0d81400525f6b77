"""Swinging the rod up from hanging (the chapter "Swinging up" and exercise 8).

- :mod:`pendlab.swing_up.controller`: the rod's energy, energy pumping with cart centering after
  Åström and Furuta (2000), the balancing gain and where it takes over, and the course's
  reference controller;
- :mod:`pendlab.swing_up.requirement`: the controller run as a computer runs it, at 100 Hz, and
  exercise 8's requirement decided on that run.
"""

from .controller import (
    SAMPLE_TIME,
    U_MAX,
    SwingUpController,
    SwingUpDesign,
    SwitchingRegion,
    balancing_gain,
    pumping_acceleration,
    reference_controller,
    rod_energy,
    swing_up_force,
    switching_region,
    upright_energy,
    wrap_angle,
)
from .requirement import (
    ANGLE_TOLERANCE,
    CART_TOLERANCE,
    HOLD_TIME,
    PARAMETER_RANGE,
    TIME_LIMIT,
    SwingUpResult,
    check_swing_up,
    draw_params,
    held_since,
    run_digital,
)

__all__ = [
    "ANGLE_TOLERANCE",
    "CART_TOLERANCE",
    "HOLD_TIME",
    "PARAMETER_RANGE",
    "SAMPLE_TIME",
    "TIME_LIMIT",
    "U_MAX",
    "SwingUpController",
    "SwingUpDesign",
    "SwingUpResult",
    "SwitchingRegion",
    "balancing_gain",
    "check_swing_up",
    "draw_params",
    "held_since",
    "pumping_acceleration",
    "reference_controller",
    "rod_energy",
    "run_digital",
    "swing_up_force",
    "switching_region",
    "upright_energy",
    "wrap_angle",
]
