"""Simulating the nonlinear cart–pendulum: one run, a batch, and the grader's reference runs.

The modules, one idea each:

- ``single``: :func:`pendlab.simulate`, the lecture's block diagrams in one call;
- ``batch``: :func:`pendlab.simulate_many` and :func:`pendlab.region_of_attraction`;
- :mod:`~pendlab.simulation.reference`: the grader's loop with explicit stop conditions;
- :mod:`~pendlab.simulation.laws`: the control law u = law(t, x) and the Saturation block;
- ``closed_loop``: the loops' right-hand sides, all on :func:`pendlab.kernel.rates`;
- ``engine`` and ``fixed_step``: the adaptive engine and the fixed-step batch integrator;
- ``records`` (:class:`pendlab.Simulation`, :class:`pendlab.SimulationBatch`) and
  ``validation``: the results and the argument checks.

While an exercise asks for the loop to be built, the simulation is withheld
(:mod:`pendlab.withholding`; :func:`~pendlab.withholding.withheld` is re-exported here).
"""

from ..withholding import SimulationWithheld, withheld
from .batch import region_of_attraction, simulate_many
from .laws import ControlLaw, ControllerError
from .records import Simulation, SimulationBatch
from .reference import ReferenceRun, Stops, reference_run
from .single import simulate

__all__ = [
    "ControlLaw",
    "ControllerError",
    "ReferenceRun",
    "Simulation",
    "SimulationBatch",
    "SimulationWithheld",
    "Stops",
    "reference_run",
    "region_of_attraction",
    "simulate",
    "simulate_many",
    "withheld",
]
