"""pendlab: the inverted pendulum on a cart, for a course in computer-controlled systems.

The model of the lecture (equations (1)–(14)), its symbolic derivation, and what the book and
the autograded exercises compute with. State x = (r, v, φ, ω), φ from the upward vertical,
clockwise positive; input u = F; state feedback u = −K x.
"""

from .model import dynamics, energy, equilibrium, f, g, linearize, nlsys
from .params import PRESETS, Params, as_params

__all__ = [
    "PRESETS",
    "Params",
    "as_params",
    "dynamics",
    "energy",
    "equilibrium",
    "f",
    "g",
    "linearize",
    "nlsys",
]

__version__ = "0.1.0"
