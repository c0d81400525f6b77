"""Simulating the nonlinear cart–pendulum: one run, a batch, and the grader's reference runs.

The modules, one idea each:

- ``single``: :func:`pendlab.simulate`, the lecture's block diagrams in one call;
- ``batch``: :func:`pendlab.simulate_many` and :func:`pendlab.region_of_attraction`;
- :mod:`~pendlab.simulation.reference`: the grader's loop with explicit stop conditions;
- :mod:`~pendlab.simulation.laws`: the control law u = law(t, x) and the Saturation block;
- ``loop``: the loop composer, one right-hand side for every loop, on :func:`pendlab.kernel.rates`;
- ``engine`` and ``fixed_step``: the two integrators, adaptive and fixed-step Runge–Kutta;
- ``stops``: when a run stops early, for both;
- ``closed_loop`` and ``held``: the bookkeeping of :func:`pendlab.simulate` and the digital loop;
- ``records`` (:class:`pendlab.Simulation`, :class:`pendlab.SimulationBatch`) and
  ``validation``: the results and the argument checks.

While an exercise asks for the loop to be built, the simulation is withheld
(:mod:`pendlab.withholding`; :func:`~pendlab.withholding.withheld` is re-exported here).
"""

from ..withholding import SimulationWithheld, withheld
from .batch import region_of_attraction, simulate_many
from .laws import ControlLaw, ControllerError
from .records import Simulation, SimulationBatch
from .reference import ReferenceRun, reference_run
from .single import simulate
from .stops import Stops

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
