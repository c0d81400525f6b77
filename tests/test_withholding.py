"""Withholding parts of pendlab while a check grades what the student must write themselves."""

from __future__ import annotations

import numpy as np
import pytest

import pendlab
from pendlab.withholding import (
    SIMULATION,
    SimulationWithheld,
    Withheld,
    require_available,
    withheld,
)

A, B, C = (
    np.asarray(m)
    for m in (pendlab.linearize("A").A, pendlab.linearize("A").B, [[1, 0, 0, 0], [0, 0, 1, 0]])
)


def luenberger():
    return pendlab.observer.luenberger_gain(A, C, [-5, -6, -7, -8])


def kalman():
    return pendlab.observer.kalman_gain(A, C, 1.0, 0.01, G=B)


def rod_energy():
    return pendlab.energy([0.0, 0.0, 0.1, 0.0], "A")


HELPERS = {
    "observer.luenberger_gain": luenberger,
    "observer.kalman_gain": kalman,
    "energy": rod_energy,
}


def test_a_message_withholds_the_simulation_and_leaves_the_helpers():
    with withheld("build it"):
        with pytest.raises(
            SimulationWithheld, match=r"pendlab\.simulate is not available here: build it"
        ):
            pendlab.simulate("A", [0.0, 0.0, 0.1, 0.0], 0.1)
        for call in HELPERS.values():
            call()


@pytest.mark.parametrize("name", sorted(HELPERS))
def test_a_mapping_withholds_only_the_helpers_it_names(name):
    with withheld({name: "compute it yourself"}):
        with pytest.raises(Withheld, match=f"pendlab.{name} is not available here: compute it"):
            HELPERS[name]()
        for other, call in HELPERS.items():
            if other != name:
                call()
        assert pendlab.simulate("A", [0.0, 0.0, 0.1, 0.0], 0.1).t[-1] == pytest.approx(0.1)
    HELPERS[name]()  # and back after the block


def test_the_simulation_key_withholds_the_simulation_beside_a_helper():
    with withheld({SIMULATION: "build it", "energy": "write it"}):
        with pytest.raises(SimulationWithheld, match="build it"):
            pendlab.simulate_many("A", np.zeros((4, 2)), 0.1)
        with pytest.raises(Withheld, match="write it"):
            rod_energy()


def test_an_inner_block_without_rules_keeps_the_outer_ones():
    with withheld({"energy": "write it"}), withheld(None), pytest.raises(Withheld):
        rod_energy()
    require_available("energy", helper=True)
    require_available("simulate")


@pytest.mark.parametrize("rules", [3, ["energy"], {"energy": 1}, {1: "x"}])
def test_rules_of_another_kind_are_refused(rules):
    with pytest.raises(TypeError, match="rules must"), withheld(rules):
        pass


def test_an_empty_mapping_lifts_the_outer_rules_for_its_block():
    with withheld("build it"):
        with withheld({}):
            assert pendlab.simulate("A", [0.0, 0.0, 0.1, 0.0], 0.1).t[-1] == pytest.approx(0.1)
        with pytest.raises(SimulationWithheld):
            pendlab.simulate("A", [0.0, 0.0, 0.1, 0.0], 0.1)


def test_the_loops_inside_the_simulation_are_withheld_with_it_but_the_childs_run_is_not():
    from pendlab.simulation import reference_run
    from pendlab.simulation.held import forces_asked, held_run

    t = np.linspace(0.0, 1.0, 11)
    with withheld("build it"):
        with pytest.raises(SimulationWithheld, match=r"pendlab\.simulation\.reference_run"):
            reference_run("A", [0.0, 0.0, 0.1, 0.0], t)
        with pytest.raises(SimulationWithheld, match=r"pendlab\.simulation\.held\.held_run"):
            held_run(pendlab.PRESETS["A"], lambda x: 0.0, [0.0, 0.0, 0.1, 0.0], 0.1, 5)
        # the sandbox's run of a returned controller happens inside its call's rules
        forces = forces_asked(lambda x: 0.0, pendlab.PRESETS["A"], [0.0] * 4, 0.1, 5, 2.0, True)
        assert forces.shape == (5,)
