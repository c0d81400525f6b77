"""pendlab: the inverted pendulum on a cart, for a course in computer-controlled systems.

The model of the lecture (equations (1)–(14)), its symbolic derivation, and what the book and
the autograded exercises compute with. State x = (r, v, φ, ω), φ from the upward vertical,
clockwise positive; input u = F; state feedback u = −K x.
"""

import importlib
import importlib.util

#: Where each public name lives. They are imported on first use (PEP 562), so that a program
#: that needs only a corner of pendlab — nbgrader reading the course's configuration, the
#: sandbox's codec — does not pay for python-control, SciPy's signal package and Matplotlib.
_HOMES = {
    "catch_outcome": "criteria",
    "caught": "criteria",
    "as_gain": "feedback",
    "closed_loop_poles": "feedback",
    "saturate": "feedback",
    "dynamics": "model",
    "energy": "model",
    "equilibrium": "model",
    "f": "model",
    "g": "model",
    "linearize": "model",
    "nlsys": "model",
    "noise_sequences": "noise",
    "kalman_gain": "observer",
    "luenberger_gain": "observer",
    "PRESETS": "params",
    "Params": "params",
    "as_params": "params",
    "Simulation": "simulation",
    "SimulationBatch": "simulation",
    "region_of_attraction": "simulation",
    "simulate": "simulation",
    "simulate_many": "simulation",
}


def __getattr__(name: str):
    if name in _HOMES:
        value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)  # a module: pendlab.model, …
    else:
        raise AttributeError(f"module 'pendlab' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_HOMES})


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
