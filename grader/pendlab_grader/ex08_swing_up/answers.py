"""The grader's own versions of exercise 8's graded functions (the swing-up).

They never enter the child that runs a student's code: :func:`pendlab_grader.reference.served`
runs them in the grader's process when a stand-in asks.
"""

from __future__ import annotations

import math

import numpy as np

from pendlab.params import as_params

from ..answering import answer, as_gain, as_state
from ..swing_up import controller as swing

#: The course's swing-up design (its defaults), made once: the controller's pieces are called at
#: every sample.
_DESIGN = swing.SwingUpDesign()


@answer("rod_energy")
def rod_energy(x, p):
    """E = (2/3) m l² ω² + m g l cos φ."""
    return float(swing._rod_energy(as_state(x), as_params(p)))


@answer("pumping_acceleration")
def pumping_acceleration(x, p):
    """The course's pumping law a = n g sat(k Ê ω cos φ / ω₀)."""
    return swing._pumping(as_state(x), as_params(p), _DESIGN)


@answer("swing_up_force")
def swing_up_force(x, p, u_max):
    """The force for the pumping acceleration with the cart centred, clipped."""
    return swing._swing_up_force(as_state(x), as_params(p), float(u_max), _DESIGN)


@answer("balancing_gain")
def balancing_gain(p):
    """Discrete LQR at 100 Hz with the course's weights."""
    return swing._balancing_gain(as_params(p), swing.SAMPLE_TIME, np.array(_DESIGN.weights))


@answer("in_balancing_region")
def in_balancing_region(x, K, u_max):
    """Within 0.5 rad of upright, where the gain's command is within the limit.

    The switching region's test (``SwitchingRegion.contains`` of the swing-up design) in plain
    floats: a controller asks at every sample, and numpy costs more than the test on 4 numbers.
    """
    r, v, phi, omega = as_state(x).tolist()
    k_r, k_v, k_phi, k_omega = as_gain(K)[0].tolist()
    phi = math.pi - (math.pi - phi) % (2 * math.pi)  # wrapped to (−π, π], as wrap_angle does
    command = k_r * r + k_v * v + k_phi * phi + k_omega * omega
    return abs(phi) < _DESIGN.switch_angle and abs(command) < float(u_max)


@answer("swing_up_controller")
def swing_up_controller(p, u_max):
    """The course's reference swing-up as a function of the state."""
    p, u_max, design = as_params(p), float(u_max), _DESIGN
    K = swing._balancing_gain(p, swing.SAMPLE_TIME, np.array(design.weights))
    region = swing.SwitchingRegion(design.switch_angle, K, u_max)
    controller = swing.SwingUpController(p, u_max, design, K, region)
    return lambda x: controller._force(as_state(x))


#: The grader's version of each graded function of the assignment, by name.
ANSWERS = {
    "rod_energy": rod_energy,
    "pumping_acceleration": pumping_acceleration,
    "swing_up_force": swing_up_force,
    "balancing_gain": balancing_gain,
    "in_balancing_region": in_balancing_region,
    "swing_up_controller": swing_up_controller,
}
