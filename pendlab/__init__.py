"""pendlab: the inverted pendulum on a cart, for a course in computer-controlled systems.

The model of the lecture (equations (1)–(14)), its symbolic derivation, and what the book and
the autograded exercises compute with. State x = (r, v, φ, ω), φ from the upward vertical,
clockwise positive; input u = F; state feedback u = −K x.
"""

from .criteria import catch_outcome, caught
from .feedback import as_gain, closed_loop_poles, saturate
from .model import dynamics, energy, equilibrium, f, g, linearize, nlsys
from .noise import noise_sequences
from .observer import kalman_gain, luenberger_gain
from .params import PRESETS, Params, as_params
from .simulation import Simulation, SimulationBatch, region_of_attraction, simulate, simulate_many

__all__ = [
    "PRESETS",
    "Params",
    "Simulation",
    "SimulationBatch",
    "as_gain",
    "as_params",
    "catch_outcome",
    "caught",
    "closed_loop_poles",
    "dynamics",
    "energy",
    "equilibrium",
    "f",
    "g",
    "kalman_gain",
    "linearize",
    "luenberger_gain",
    "nlsys",
    "noise_sequences",
    "region_of_attraction",
    "saturate",
    "simulate",
    "simulate_many",
]

__version__ = "0.1.0"
