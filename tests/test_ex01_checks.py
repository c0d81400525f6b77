"""The checks of exercise 1, the nonlinear model: each typical mistake is named."""

from __future__ import annotations

import numpy as np
import pytest
from checks_support import (
    _linear,
    fails,
    invpend,
    simulate_open_loop,
)
from scipy.integrate import solve_ivp

import pendlab
from pendlab import Params


def test_invpend_without_friction_is_caught_on_preset_b():
    def no_friction(x, u, p):
        return pendlab.dynamics(x, u, Params(M=p.M, m=p.m, l=p.l, g=p.g, b=0.0))

    fails("01-nonlinear-model", "invpend", False, "check the terms with b", invpend=no_friction)


def test_invpend_with_the_wrong_sign_of_the_force_fails():
    def wrong_sign(x, u, p):
        return pendlab.dynamics(x, -u, p)

    fails(
        "01-nonlinear-model", "invpend", False, r"invpend\(x, u, p\) is wrong", invpend=wrong_sign
    )


@pytest.mark.parametrize("bad", [None, "xdot", [0.0, 1.0], [np.nan] * 4])
def test_invpend_returning_nonsense_fails_cleanly(bad):
    fails("01-nonlinear-model", "invpend", False, "invpend", invpend=lambda x, u, p: bad)


def test_invpend_hard_coded_for_preset_a_fails_the_hidden_cases():
    def preset_a(x, u, p):
        return pendlab.dynamics(x, u, "A")

    fails("01-nonlinear-model", "invpend", False, "preset B", invpend=preset_a)


def test_coarse_integration_fails_the_energy_check():
    def coarse(p, x0, t):
        return solve_ivp(lambda _, x: invpend(x, 0.0, p), (t[0], t[-1]), x0, t_eval=t).y

    fails("01-nonlinear-model", "simulate_open_loop", False, "energy", simulate_open_loop=coarse)


def test_linear_model_instead_of_the_nonlinear_one_fails():
    def linear(p, x0, t):
        A, _, _ = _linear(p)
        return solve_ivp(lambda _, x: A @ x, (t[0], t[-1]), x0, t_eval=t, rtol=1e-8).y

    fails(
        "01-nonlinear-model",
        "simulate_open_loop",
        False,
        "falls at the wrong time|departs",
        simulate_open_loop=linear,
    )


def test_transposed_trajectory_fails_with_a_hint():
    def transposed(p, x0, t):
        return simulate_open_loop(p, x0, t).T

    fails(
        "01-nonlinear-model",
        "simulate_open_loop",
        False,
        "transpose",
        simulate_open_loop=transposed,
    )
