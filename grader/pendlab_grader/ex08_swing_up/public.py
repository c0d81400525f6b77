"""The public cases of exercise 8 (:mod:`pendlab_grader.ex08_swing_up`): preset A's rod energy
and balancing gain against the recorded values, the pumping law and the swing-up force at the
recorded states (with the energy errors and pumping accelerations they are judged by), the
switch at the recorded states (with whether the balancing gain catches the rod from each), and
the whole controller run from hanging on presets A and B."""

from __future__ import annotations

import math

import control
import numpy as np

from pendlab.model import energy, equilibrium, linear_matrices
from pendlab.params import PRESETS
from pendlab.swing_up import (
    ANGLE_TOLERANCE,
    CART_TOLERANCE,
    HOLD_TIME,
    SAMPLE_TIME,
    TIME_LIMIT,
    U_MAX,
    wrap_angle,
)

from ..checks import describe
from ..public_cases.forms import (
    accept,
    case,
    close,
    fail,
    norm_within,
    reader,
    reject,
    require,
    template,
    within,
)
from ..swing_up import controller as swing
from . import checks as ex08

__all__ = ["cases"]


def _messages(**messages: str) -> dict[str, str]:
    return {name: template(text) for name, text in messages.items()}


def _rod_energy() -> list[dict]:
    p = PRESETS["A"]
    mgl = p.m * p.g * p.l
    states = np.column_stack(
        [equilibrium("hanging"), equilibrium("upright"), ex08._states("energy", 6)]
    )
    made = []
    for x in states.T:
        where = f"at {ex08._at(x)} for {describe(p)}"
        phi, omega = x[2], x[3]
        expected = (2.0 / 3.0) * p.m * p.l**2 * omega**2 + mgl * math.cos(phi)
        tail = f" ({where}: yours ⟨value:.6g⟩, expected {expected:.6g} J)"
        point_mass = 0.5 * p.m * p.l**2 * omega**2 + mgl * math.cos(phi)
        wrong_sign = (2.0 / 3.0) * p.m * p.l**2 * omega**2 - mgl * math.cos(phi)
        steps = [
            accept(close("answer", expected, within(0.0, 1e-6 * (mgl + abs(expected))))),
            reject(
                "this is the energy of the whole system, the cart's motion included; the rod's "
                "energy relative to the pivot leaves it out" + tail,
                close("answer", energy(x, p), within(0.0, 1e-6 * (mgl + abs(expected)))),
            ),
            reject(
                "the kinetic energy is (1/2) m l² ω², a point mass at l; the uniform rod turning "
                "about its end has J = (4/3) m l², so (2/3) m l² ω²" + tail,
                close("answer", point_mass, within(0.0, 1e-6 * mgl)),
            ),
            reject(
                "the potential energy has the wrong sign: φ is measured from upright, so the "
                "centre of the rod is l cos φ above the pivot" + tail,
                close("answer", wrong_sign, within(0.0, 1e-6 * mgl)),
            ),
            fail("E is not (2/3) m l² ω² + m g l cos φ" + tail),
        ]
        read = reader("number", f"E {where}")
        made.append(case("rod_energy", [x.copy(), p], read, steps, context=where, params=p))
    return made


def _pumping_acceleration() -> list[dict]:
    p = PRESETS["A"]
    mgl, w0 = p.m * p.g * p.l, swing._rod_rate(p)
    where = f"for {describe(p)}"
    states = []
    for x in ex08._states("pumping", 40, r=0.5, v=1.0, omega=2.5 * w0).T:
        states.append(
            {
                "args": [x.copy(), p],
                "context": f"at {ex08._at(x)} {where}",
                # Ê and σ = ω cos φ / ω₀ here: the energy must move towards E_up where both
                # are not small.
                "energy_error": (swing._rod_energy(x, p) - mgl) / mgl,
                "rate": x[3] * math.cos(x[2]) / w0,
            }
        )
    law = "dE/dt = −m l a ω cos φ, so a must have the sign of Ê ω cos φ"
    trend = (
        "⟨here⟩ the energy {} E_up (Ê = ⟨e:.3g⟩, a = ⟨a:.3g⟩ m/s²): " + law + " wherever it acts"
    )
    return [
        {
            "kind": "energy_pumping",
            "call": "pumping_acceleration",
            "params": p,
            "hanging": {
                "args": [equilibrium("hanging"), p],
                "context": where,
                "what": f"the acceleration at rest hanging {where}",
            },
            "states": states,
            "significant": {"energy_error": ex08.SIGNIFICANT_ERROR, "rate": ex08.SIGNIFICANT_RATE},
            "messages": _messages(
                still=f"at rest hanging, ω cos φ = 0 and your law asks for no acceleration "
                f"{where}: the rod never starts to swing. Keep |ω cos φ|/ω₀ above a small floor "
                "(with its sign, + at 0) so that the law pushes the rod off",
                too_large="your law asks for a = ⟨a:.3g⟩ m/s² ⟨here⟩, more than g: keep it within "
                "n g (n = 0.5 suggested) with a saturation, which the motor can give",
                reversed=f"your law drives the energy away from E_up everywhere {where}: {law}. "
                "The pumping sign is reversed (energy is drained while short and added in "
                "excess)",
                short=trend.format("falls while it is short of"),
                excess=trend.format("grows while it exceeds"),
            ),
        }
    ]


def _swing_up_force() -> list[dict]:
    p = PRESETS["A"]
    where = f"for {describe(p)}, u_max = {U_MAX:g} N"
    states = [
        {
            "args": [x.copy(), p, U_MAX],
            "context": f"at {ex08._at(x)} {where}",
            # The pumping law's acceleration here: the cart's, less the centering terms.
            "pumping": swing._pumping(x, p, swing.SwingUpDesign()),
        }
        for x in ex08._states("force", 30, r=0.4, v=1.0, omega=3.0).T
    ]
    return [
        {
            "kind": "cart_acceleration",
            "call": "swing_up_force",
            "params": p,
            "u_max": U_MAX,
            "states": states,
            "messages": _messages(
                beyond="your force is ⟨u:.4g⟩ N ⟨here⟩: clip it to |u| ≤ u_max — the motor gives "
                "no more",
                at_limit=f"your force is at the limit at ⟨count⟩ of {len(states)} ordinary states "
                f"{where}; it should ask for the pumping acceleration, not for the most the motor "
                "gives",
                no_centering=f"nothing brings the cart back {where}: under your force the cart's "
                "acceleration is exactly the pumping law's, and the cart runs off while the rod "
                "swings. Add the centering terms −k_r r − k_v v (k_r, k_v > 0)",
                pushing=f"your centering terms push the cart away {where}: the cart's "
                "acceleration is a_pump − k_r r − k_v v with k_r = ⟨k_r:.3g⟩, k_v = ⟨k_v:.3g⟩; "
                "both must be positive",
                not_affine="the cart's acceleration under your force (from (11)) is not "
                f"a_pump − k_r r − k_v v with constant k_r, k_v {where}: at r = ⟨r:.3g⟩ m, "
                "v = ⟨v:.3g⟩ m/s it departs by ⟨misfit:.3g⟩ m/s². Solve (11) for the force: "
                "v̇ = f_v(x) + g_v(x) u is affine in u, and (M + m) a is not the force, since the "
                "swinging rod pushes back on the cart",
            ),
        }
    ]


def _balancing_gain() -> list[dict]:
    p = PRESETS["A"]
    where = f"for {describe(p)}"
    expected = ex08._gain(p)
    tolerance = norm_within(expected, 1e-4)
    A, B = linear_matrices(p)
    continuous = control.lqr(A, B, np.diag(ex08.WEIGHTS), 1.0)[0]
    steps = [
        accept(close("answer", expected, tolerance)),
        reject(
            "K is the continuous LQR gain; the controller runs at 100 Hz, so design on the "
            "sampled model: control.dlqr(Phi, Gamma, Q, R) with (Phi, Gamma) from "
            f"control.c2d(sys, 0.01, 'zoh') ({where})",
            close("answer", continuous, tolerance),
        ),
        reject(
            f"this gain is for u = +K x; this course uses u = −K x (negate K) ({where})",
            close("answer", -expected, tolerance),
        ),
        fail(
            "K is not the discrete LQR gain of the upright model sampled with a zero-order hold "
            f"at {SAMPLE_TIME:g} s for Q = diag{ex08.WEIGHTS}, R = 1 ({where})"
        ),
    ]
    return [case("balancing_gain", [p], reader("gain", f"K {where}"), steps, context=where)]


def _in_balancing_region() -> list[dict]:
    p = PRESETS["A"]
    K = ex08._gain(p)
    where = f"for {describe(p)}'s balancing gain, u_max = {U_MAX:g} N"
    made = []

    def asked(x, steps):
        here = f"at {ex08._at(x)} {where}"
        read = reader(
            "truth",
            f"in_balancing_region {here}",
            message="in_balancing_region should return True or False; got ⟨value:g⟩",
        )
        return case("in_balancing_region", [x.copy(), K, U_MAX], read, steps, context=here)

    for x in map(np.array, ex08.AT_UPRIGHT):
        if abs(x[2]) > math.pi:
            message = (
                f"the rod at {ex08._at(x)} is {abs(wrap_angle(x[2])):.2g} rad from upright after "
                "a whole turn, but outside your region: wrap φ to (−π, π] first (the rod comes up "
                "after turns, and without the switch it spins on)"
            )
        else:
            message = (
                f"the rod at {ex08._at(x)} is next to upright, but outside your region {where}: "
                "the switch to the balancing gain never happens"
            )
        made.append(asked(x, [require(message, {"is_true": "answer"})]))
    starts = ex08._states("region", ex08.TRIED, r=0.3, v=1.0, phi=1.2, omega=3.0)
    starts[2, ::3] += 2 * math.pi  # a third after a whole turn
    for x in starts.T:
        steps = []
        if not ex08._balanced(p, K, x):  # recorded: the gain loses the rod from here
            steps.append(
                reject(
                    f"your region admits {ex08._at(x)} (φ wrapped {wrap_angle(x[2]):.2f} rad) "
                    f"{where}, but from there the balancing gain, clipped at ±{U_MAX:g} N, loses "
                    "the rod: switching that far from upright, the rod falls. Admit only states "
                    "near upright (|φ| small, φ wrapped) where the gain's command |K x| stays "
                    "within u_max",
                    {"is_true": "answer"},
                )
            )
        made.append(asked(x, steps))
    return made


def _swing_up_controller() -> list[dict]:
    made = []
    for name in ("A", "B"):  # the visible presets of the controller's check
        p = PRESETS[name]
        where = f"for {describe(p)}, u_max = {U_MAX:g} N"
        never = (
            f"the rod never came within {ANGLE_TOLERANCE:g} rad of upright in {TIME_LIMIT:g} s "
            f"{where}"
        )
        made.append(
            {
                "kind": "swing_up",
                "call": "swing_up_controller",
                "params": p,
                "args": [p, U_MAX],
                "context": where,
                "u_max": U_MAX,
                # How close to upright a rod comes that has 0.9 of E_up, the energy at which
                # the check says it "swings up towards upright and back": cos φ = 0.9 at rest.
                "near": math.acos(0.9),
                "messages": _messages(
                    not_a_function="swing_up_controller should return a function "
                    "controller(x) -> u; it returned a ⟨type⟩",
                    failed=f"your controller failed {where}: ⟨error⟩",
                    clipped=" (your controller asked for up to ⟨asked:.3g⟩ N; the grader clipped "
                    f"it to ±{U_MAX:g} N, as the motor does)",
                    ran_off=f"the cart ran off beyond 100 m {where}⟨clipped⟩",
                    swings_back=f"{never}, though it came up to ⟨closest:.2f⟩ rad from upright: "
                    "it swings up towards upright and back. Does your controller switch to the "
                    "balancing gain inside the region?⟨clipped⟩",
                    short=f"{never}: it came no closer than ⟨closest:.2f⟩ rad, short of the energy "
                    "of the rod upright⟨clipped⟩",
                    cart_away=f"the rod is up at {TIME_LIMIT:g} s {where}, but the cart stays at "
                    f"r = ⟨r:.2f⟩ m, beyond {CART_TOLERANCE:g} m⟨clipped⟩",
                    not_held=f"the rod passed upright but was not held there for {HOLD_TIME:g} s "
                    f"with the cart within {CART_TOLERANCE:g} m {where} (it went through the "
                    "bottom ⟨turns⟩ times): does your controller switch to the balancing gain "
                    "inside the region, on φ wrapped?⟨clipped⟩",
                ),
            }
        )
    return made


def cases() -> dict[str, list[dict]]:
    """The public cases of exercise 8, by grade_id."""
    return {
        "rod_energy": _rod_energy(),
        "pumping_acceleration": _pumping_acceleration(),
        "swing_up_force": _swing_up_force(),
        "balancing_gain": _balancing_gain(),
        "in_balancing_region": _in_balancing_region(),
        "swing_up_controller": _swing_up_controller(),
    }
