"""The course's swing-up design — exercise 8's answer — and the unseen cases it is graded on.

- :mod:`pendlab_grader.swing_up.controller`: the rod's energy, energy pumping with cart
  centring after Åström and Furuta (2000), the balancing gain, where it takes over, and the
  reference controller;
- :mod:`pendlab_grader.swing_up.cases`: the ranges of exercise 8's unseen parameter sets.

The chapter "Swinging up" computes with it when the book is built (in the instructor's
environment); students never install it.
"""

from .cases import PARAMETER_RANGE, draw_params
from .controller import (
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
)

__all__ = [
    "PARAMETER_RANGE",
    "SwingUpController",
    "SwingUpDesign",
    "SwitchingRegion",
    "balancing_gain",
    "draw_params",
    "pumping_acceleration",
    "reference_controller",
    "rod_energy",
    "swing_up_force",
    "switching_region",
    "upright_energy",
]
