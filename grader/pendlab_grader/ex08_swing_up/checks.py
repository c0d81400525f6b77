"""Checks of exercise 8, swinging the rod up: the rod's energy, energy pumping, the swing-up
force, the balancing gain, the switch, and the whole controller run as a computer runs it.

Each check grades one function with the grader's versions of the others bound
(:mod:`pendlab_grader.reference`): the pumping law by the sign of the energy change it causes,
the force by the cart's acceleration it produces through (11), the switch by whether the
balancing gain catches the rod from every state it admits, and the controller by running it at
100 Hz with the force held and clipped (:func:`pendlab.simulation.held.held_run`) against
exercise 8's requirement (:mod:`pendlab.swing_up.requirement`).
"""

from __future__ import annotations

import math

import control
import numpy as np

from pendlab import criteria, kernel
from pendlab.model import coefficients, energy, equilibrium, linear_matrices
from pendlab.params import PRESETS, Params
from pendlab.simulation.held import held_run
from pendlab.simulation.reference import FOLLOW_SWINGS, Stops
from pendlab.swing_up import (
    ANGLE_TOLERANCE,
    CART_TOLERANCE,
    HOLD_TIME,
    SAMPLE_TIME,
    TIME_LIMIT,
    U_MAX,
    held_since,
    held_watch,
    wrap_angle,
)
from pendlab_grader.swing_up import controller as swing
from pendlab_grader.swing_up import draw_params

from ..base import CheckFailed, graded_check
from ..checks import as_array, call, describe, gain_answer, rng_for
from . import spec
from .spec import UNSEEN, WEIGHTS

ASSIGNMENT = spec.ID


def _cases(label: str, hidden: bool, visible: tuple[str, ...] = ("A",)) -> list[Params]:
    """The presets `visible`; hidden, also the other of A and B and :data:`UNSEEN` drawn sets."""
    cases = [PRESETS[name] for name in visible]
    if hidden:
        cases += [PRESETS[name] for name in "AB" if name not in visible]
        cases += draw_params(rng_for(f"{ASSIGNMENT}/{label}"), UNSEEN)
    return cases


def _states(label: str, n: int, *, r=1.0, v=2.0, phi=math.pi, omega=5.0) -> np.ndarray:
    """`n` states (columns) drawn uniformly from the box ±(r, v, φ, ω) for `label`."""
    rng = rng_for(f"{ASSIGNMENT}/states/{label}")
    return rng.uniform(-1.0, 1.0, (4, n)) * np.array([[r], [v], [phi], [omega]])


def _at(x) -> str:
    return "x = (" + ", ".join(f"{value:.3g}" for value in x) + ")"


def _number(value, what: str) -> float:
    array = as_array(value, what)
    if array.size != 1:
        raise CheckFailed(f"{what} should be one number; got shape {array.shape}")
    return array.item()


def _gain(p: Params) -> np.ndarray:
    """The grader's balancing gain: discrete LQR at 100 Hz with :data:`WEIGHTS`."""
    return swing._balancing_gain(p, SAMPLE_TIME, np.array(WEIGHTS))


# --- the rod's energy ----------------------------------------------------------------------


@graded_check(ASSIGNMENT, "rod_energy")
def check_rod_energy(answers, hidden):
    states = np.column_stack([equilibrium("hanging"), equilibrium("upright"), _states("energy", 6)])
    for p in _cases("energy", hidden):
        mgl = p.m * p.g * p.l
        for x in states.T:
            where = f"at {_at(x)} for {describe(p)}"
            E = _number(call(answers, "rod_energy", x.copy(), p, context=where), f"E {where}")
            phi, omega = x[2], x[3]
            expected = (2.0 / 3.0) * p.m * p.l**2 * omega**2 + mgl * math.cos(phi)
            if abs(E - expected) <= 1e-6 * (mgl + abs(expected)):
                continue
            if abs(E - energy(x, p)) <= 1e-6 * (mgl + abs(expected)):
                why = (
                    "this is the energy of the whole system, the cart's motion included; the "
                    "rod's energy relative to the pivot leaves it out"
                )
            elif abs(E - (0.5 * p.m * p.l**2 * omega**2 + mgl * math.cos(phi))) <= 1e-6 * mgl:
                why = (
                    "the kinetic energy is (1/2) m l² ω², a point mass at l; the uniform rod "
                    "turning about its end has J = (4/3) m l², so (2/3) m l² ω²"
                )
            elif abs(E - ((2.0 / 3.0) * p.m * p.l**2 * omega**2 - mgl * math.cos(phi))) <= (
                1e-6 * mgl
            ):
                why = (
                    "the potential energy has the wrong sign: φ is measured from upright, so "
                    "the centre of the rod is l cos φ above the pivot"
                )
            else:
                why = "E is not (2/3) m l² ω² + m g l cos φ"
            raise CheckFailed(f"{why} ({where}: yours {E:.6g}, expected {expected:.6g} J)")


# --- energy pumping ------------------------------------------------------------------------

#: The pumping law must leave the energy alone near neither end: where the energy error
#: |Ê| and the rate ω cos φ / ω₀ are both at least these, its sign is checked.
SIGNIFICANT_ERROR = 0.05
SIGNIFICANT_RATE = 0.1


@graded_check(ASSIGNMENT, "pumping_acceleration")
def check_pumping_acceleration(answers, hidden):
    for p in _cases("pumping", hidden):
        mgl, w0 = p.m * p.g * p.l, swing._rod_rate(p)
        hanging = equilibrium("hanging")
        where = f"for {describe(p)}"
        a = _number(
            call(answers, "pumping_acceleration", hanging.copy(), p, context=where),
            f"the acceleration at rest hanging {where}",
        )
        if abs(a) < 1e-6:
            raise CheckFailed(
                f"at rest hanging, ω cos φ = 0 and your law asks for no acceleration {where}: "
                "the rod never starts to swing. Keep |ω cos φ|/ω₀ above a small floor (with "
                "its sign, + at 0) so that the law pushes the rod off"
            )
        wrong, checked = [], 0
        for x in _states("pumping", 40, r=0.5, v=1.0, omega=2.5 * w0).T:
            here = f"at {_at(x)} {where}"
            a = _number(call(answers, "pumping_acceleration", x.copy(), p, context=here), here)
            if abs(a) > p.g * (1 + 1e-9):
                raise CheckFailed(
                    f"your law asks for a = {a:.3g} m/s² {here}, more than g: keep it within "
                    "n g (n = 0.5 suggested) with a saturation, which the motor can give"
                )
            e = (swing._rod_energy(x, p) - mgl) / mgl
            sigma = x[3] * math.cos(x[2]) / w0
            if abs(e) < SIGNIFICANT_ERROR or abs(sigma) < SIGNIFICANT_RATE:
                continue
            checked += 1
            if a * sigma * e <= 0.0:  # dE/dt = −m l a ω cos φ must have the sign of −Ê
                wrong.append((x, e, a))
        if not wrong:
            continue
        x, e, a = wrong[0]
        if len(wrong) == checked:
            raise CheckFailed(
                f"your law drives the energy away from E_up everywhere {where}: "
                "dE/dt = −m l a ω cos φ, so a must have the sign of Ê ω cos φ. The pumping "
                "sign is reversed (energy is drained while short and added in excess)"
            )
        trend = "falls while it is short of" if e < 0 else "grows while it exceeds"
        raise CheckFailed(
            f"at {_at(x)} {where} the energy {trend} E_up (Ê = {e:.3g}, a = {a:.3g} m/s²): "
            "dE/dt = −m l a ω cos φ, so a must have the sign of Ê ω cos φ wherever it acts"
        )


# --- the swing-up force --------------------------------------------------------------------


def _cart_acceleration(p: Params, x, u: float) -> float:
    return kernel.rates(coefficients(p), x[1], x[2], x[3], u, math.sin, math.cos)[1]


@graded_check(ASSIGNMENT, "swing_up_force")
def check_swing_up_force(answers, hidden):
    for p in _cases("force", hidden):
        where = f"for {describe(p)}, u_max = {U_MAX:g} N"
        rows, residuals = [], []
        states = _states("force", 30, r=0.4, v=1.0, omega=3.0)
        pumping = [swing._pumping(x, p, swing.SwingUpDesign()) for x in states.T]
        for x, a_pump in zip(states.T, pumping, strict=True):
            here = f"at {_at(x)} {where}"
            u = _number(call(answers, "swing_up_force", x.copy(), p, U_MAX, context=here), here)
            if abs(u) > U_MAX * (1 + 1e-9):
                raise CheckFailed(
                    f"your force is {u:.4g} N {here}: clip it to |u| ≤ u_max — the motor "
                    "gives no more"
                )
            if abs(u) >= U_MAX * (1 - 1e-6):
                continue
            rows.append((x[0], x[1]))
            residuals.append(_cart_acceleration(p, x, u) - a_pump)
        if len(rows) < 8:
            raise CheckFailed(
                f"your force is at the limit at {30 - len(rows)} of 30 ordinary states {where}; "
                "it should ask for the pumping acceleration, not for the most the motor gives"
            )
        design = np.array(rows)
        d = np.array(residuals)
        coefficients_, *_ = np.linalg.lstsq(design, d, rcond=None)
        k_r, k_v = -coefficients_
        misfit = np.abs(design @ coefficients_ - d)
        if np.all(misfit <= 1e-6 * (1.0 + np.abs(d))):
            if abs(k_r) < 1e-6 and abs(k_v) < 1e-6:
                raise CheckFailed(
                    f"nothing brings the cart back {where}: under your force the cart's "
                    "acceleration is exactly the pumping law's, and the cart runs off while "
                    "the rod swings. Add the centering terms −k_r r − k_v v (k_r, k_v > 0)"
                )
            if k_r <= 0 or k_v <= 0:
                raise CheckFailed(
                    f"your centering terms push the cart away {where}: the cart's acceleration "
                    f"is a_pump − k_r r − k_v v with k_r = {k_r:.3g}, k_v = {k_v:.3g}; both "
                    "must be positive"
                )
            continue
        worst = int(np.argmax(misfit))
        raise CheckFailed(
            f"the cart's acceleration under your force (from (11)) is not a_pump − k_r r − k_v v "
            f"with constant k_r, k_v {where}: at r = {rows[worst][0]:.3g} m, "
            f"v = {rows[worst][1]:.3g} m/s it departs by {misfit[worst]:.3g} m/s². Solve (11) "
            "for the force: v̇ = f_v(x) + g_v(x) u is affine in u, and (M + m) a is not the "
            "force, since the swinging rod pushes back on the cart"
        )


# --- the balancing gain --------------------------------------------------------------------


@graded_check(ASSIGNMENT, "balancing_gain")
def check_balancing_gain(answers, hidden):
    for p in _cases("gain", hidden):
        where = f"for {describe(p)}"
        K = gain_answer(call(answers, "balancing_gain", p, context=where), f"K {where}")
        expected = _gain(p)
        scale = np.linalg.norm(expected)
        if np.linalg.norm(K - expected) <= 1e-4 * scale:
            continue
        A, B = linear_matrices(p)
        if np.linalg.norm(K - control.lqr(A, B, np.diag(WEIGHTS), 1.0)[0]) <= 1e-4 * scale:
            why = (
                "K is the continuous LQR gain; the controller runs at 100 Hz, so design on the "
                "sampled model: control.dlqr(Phi, Gamma, Q, R) with (Phi, Gamma) from "
                "control.c2d(sys, 0.01, 'zoh')"
            )
        elif np.linalg.norm(K + expected) <= 1e-4 * scale:
            why = "this gain is for u = +K x; this course uses u = −K x (negate K)"
        else:
            why = (
                "K is not the discrete LQR gain of the upright model sampled with a zero-order "
                f"hold at {SAMPLE_TIME:g} s for Q = diag{WEIGHTS}, R = 1"
            )
        raise CheckFailed(f"{why} ({where})")


# --- the switch ----------------------------------------------------------------------------

#: States at upright, some after whole turns, that the region must contain.
AT_UPRIGHT = (
    (0.0, 0.0, 0.02, 0.0),
    (0.1, 0.05, -0.03, 0.05),
    (0.0, 0.0, 2 * math.pi - 0.02, 0.0),
    (-0.1, 0.0, -2 * math.pi + 0.03, -0.05),
)
#: How many states near upright the check tries the balancing gain from.
TRIED = 48


def _inside(answers, x, K, u_max, where: str) -> bool:
    here = f"at {_at(x)} {where}"
    value = call(answers, "in_balancing_region", x.copy(), K.copy(), u_max, context=here)
    if isinstance(value, bool | np.bool_):
        return bool(value)
    number = _number(value, f"in_balancing_region {here}")
    if number not in (0.0, 1.0):
        raise CheckFailed(f"in_balancing_region should return True or False; got {number:g}")
    return bool(number)


def _balanced(p: Params, K: np.ndarray, x) -> bool:
    """Whether u_k = sat(−K x_k) at 100 Hz catches the rod from x (φ wrapped first)."""
    gains = K[0].tolist()

    def law(state):
        return -sum(k * value for k, value in zip(gains, state, strict=True))

    start = np.array(x, dtype=float)
    start[2] = wrap_angle(start[2])
    n = math.ceil(criteria.CATCH_HORIZON / SAMPLE_TIME)
    run = held_run(p, law, start, SAMPLE_TIME, n, u_max=U_MAX, stops=Stops())
    return run.stopped is None and criteria.caught(run.x)


@graded_check(ASSIGNMENT, "in_balancing_region")
def check_in_balancing_region(answers, hidden):
    for p in _cases("region", hidden):
        K = _gain(p)
        where = f"for {describe(p)}'s balancing gain, u_max = {U_MAX:g} N"
        for x in map(np.array, AT_UPRIGHT):
            if _inside(answers, x, K, U_MAX, where):
                continue
            if abs(x[2]) > math.pi:
                raise CheckFailed(
                    f"the rod at {_at(x)} is {abs(wrap_angle(x[2])):.2g} rad from upright after "
                    "a whole turn, but outside your region: wrap φ to (−π, π] first "
                    "(the rod comes up after turns, and without the switch it spins on)"
                )
            raise CheckFailed(
                f"the rod at {_at(x)} is next to upright, but outside your region {where}: "
                "the switch to the balancing gain never happens"
            )
        starts = _states("region", TRIED, r=0.3, v=1.0, phi=1.2, omega=3.0)
        starts[2, ::3] += 2 * math.pi  # a third after a whole turn
        for x in starts.T:
            if _inside(answers, x, K, U_MAX, where) and not _balanced(p, K, x):
                raise CheckFailed(
                    f"your region admits {_at(x)} (φ wrapped {wrap_angle(x[2]):.2f} rad) {where}, "
                    "but from there the balancing gain, "
                    f"clipped at ±{U_MAX:g} N, loses the rod: switching that far from upright, "
                    "the rod falls. Admit only states near upright (|φ| small, φ wrapped) "
                    "where the gain's command |K x| stays within u_max"
                )


# --- the whole controller ------------------------------------------------------------------


def _verdict(p: Params, run, where: str, asked_peak: float) -> str | None:
    """None if the run meets the requirement, else what went wrong."""
    t = SAMPLE_TIME * np.arange(run.x.shape[1])
    if run.stopped is None and held_since(t, run.x) is not None:
        return None
    clipped = (
        f" (your controller asked for up to {asked_peak:.3g} N; the grader clipped it to "
        f"±{U_MAX:g} N, as the motor does)"
        if asked_peak > U_MAX * (1 + 1e-9)
        else ""
    )
    phi, r = np.abs(wrap_angle(run.x[2])), np.abs(run.x[0])
    if run.stopped is not None:
        return f"the cart ran off beyond 100 m {where}{clipped}"
    mgl = p.m * p.g * p.l
    rod = swing._rod_energy(run.x, p)
    if np.all(phi >= ANGLE_TOLERANCE) and rod.max() >= 0.9 * mgl:
        return (
            f"the rod never came within {ANGLE_TOLERANCE:g} rad of upright in {TIME_LIMIT:g} s "
            f"{where}, though its energy reached {rod.max() / mgl:.2f} of E_up = m g l: it "
            "swings up towards upright and back. Does your controller switch to the balancing "
            f"gain inside the region?{clipped}"
        )
    if np.all(phi >= ANGLE_TOLERANCE):
        return (
            f"the rod never came within {ANGLE_TOLERANCE:g} rad of upright in {TIME_LIMIT:g} s "
            f"{where}: its energy reached at most {rod.max() / mgl:.2f} of E_up = m g l{clipped}"
        )
    turns = int(np.count_nonzero(np.abs(np.diff(wrap_angle(run.x[2]))) > math.pi))
    if phi[-1] < ANGLE_TOLERANCE and r[-1] >= CART_TOLERANCE:
        return (
            f"the rod is up at {TIME_LIMIT:g} s {where}, but the cart stays at "
            f"r = {run.x[0, -1]:.2f} m, beyond {CART_TOLERANCE:g} m{clipped}"
        )
    return (
        f"the rod passed upright but was not held there for {HOLD_TIME:g} s with the cart "
        f"within {CART_TOLERANCE:g} m {where} (it went through the bottom {turns} times): does "
        f"your controller switch to the balancing gain inside the region, on φ wrapped?{clipped}"
    )


#: How many samples of each run the controller is asked about again, in a new process.
SPOT_CHECKS = 40
#: How far, relatively, each state asked again lies from the run's (drawn per component): the
#: states are not the run's own, and a law of the state alone barely changes over it.
SPOT_PERTURBATION = 1e-10
#: How much the force asked again may differ from the run's, relative to 1 + |u|.
SPOT_TOLERANCE = 1e-6


def _controller(answers, p: Params, where: str):
    controller = call(
        answers, "swing_up_controller", p, U_MAX, context=where, returns_function=True
    )
    if not callable(controller):
        raise CheckFailed(
            f"swing_up_controller should return a function controller(x) -> u; it returned "
            f"a {type(controller).__name__}"
        )
    return controller


def _run(controller, p: Params, where: str):
    """The controller's run from hanging: 100 Hz, the force held and clipped at u_max.

    The run ends where its first held stretch completes (:func:`~pendlab.swing_up.held_watch`):
    the requirement is then met, and the rest of it would decide nothing. In the student's
    kernel the loop calls the controller here. In the sandboxed grader the controller lives in
    the confined child, which runs the same loop there and reports only the forces it asked for;
    the run is replayed from them here, and must end where they do (:func:`_spot_check` then asks
    a new controller whether it gives those forces).
    """
    n = math.ceil(TIME_LIMIT / SAMPLE_TIME)
    hanging = equilibrium("hanging")
    remote = getattr(controller, "forces_asked", None)
    try:
        if remote is None:
            return held_run(
                p,
                lambda x: controller(np.array(x)),
                hanging,
                SAMPLE_TIME,
                n,
                u_max=U_MAX,
                stops=FOLLOW_SWINGS,
                until=held_watch(SAMPLE_TIME),
            )
        asked = as_array(remote(p, hanging, SAMPLE_TIME, n, U_MAX, False), "the forces").ravel()
    except CheckFailed:
        raise
    except Exception as error:
        raise CheckFailed(f"your controller failed {where}: {error}") from None
    forces = iter(asked.tolist())
    run = held_run(
        p,
        lambda _x: next(forces, 0.0),
        hanging,
        SAMPLE_TIME,
        n,
        u_max=U_MAX,
        stops=FOLLOW_SWINGS,
        until=held_watch(SAMPLE_TIME),
    )
    if run.asked.size != asked.size:
        raise CheckFailed(
            f"the run of your controller {where} reported {asked.size} forces where the plant "
            f"takes {run.asked.size} samples: the grader cannot trust it"
        )
    return run


def _spot_check(controller, p: Params, run, where: str) -> None:
    """Ask `controller`, newly built in a new process, at states next to samples of `run`
    (the start and :data:`SPOT_CHECKS` drawn ones) whether it gives the forces of the run.

    A law of the state alone gives them again; a controller that remembered its replies, or
    added randomness to them, gives others.
    """
    rng = rng_for(f"{ASSIGNMENT}/spot/{describe(p)}")
    samples = run.asked.size
    picks = np.unique(
        np.concatenate([[0], rng.choice(samples, min(SPOT_CHECKS, samples), replace=False)])
    )
    for k in picks.tolist():
        x = run.x[:, k] if k < run.x.shape[1] else run.x[:, -1]
        x = x * (1.0 + SPOT_PERTURBATION * rng.uniform(-1.0, 1.0, size=4))
        here = f"at t = {k * SAMPLE_TIME:.2f} s, {_at(x)}, {where}"
        try:
            u = _number(controller(x.copy()), f"the force {here}")
        except CheckFailed:
            raise
        except Exception as error:
            raise CheckFailed(
                f"your controller raised {type(error).__name__} {here}: {error}"
            ) from None
        asked = run.asked[k]
        if abs(u - asked) > SPOT_TOLERANCE * (1.0 + abs(asked)):
            raise CheckFailed(
                f"asked again {here} — by a controller newly built by swing_up_controller, in "
                f"a new process, at a state within a relative {SPOT_PERTURBATION:g} of the "
                f"run's — your controller gives {u:.6g} N, but it gave {asked:.6g} N there "
                "during the run: it must depend on the state alone, with no memory and no "
                "randomness"
            )


@graded_check(ASSIGNMENT, "swing_up_controller")
def check_swing_up_controller(answers, hidden):
    runs = []
    for p in _cases("controller", hidden, visible=("A", "B")):
        where = f"for {describe(p)}, u_max = {U_MAX:g} N"
        run = _run(_controller(answers, p, where), p, where)
        asked_peak = float(np.abs(run.asked).max()) if run.asked.size else 0.0
        verdict = _verdict(p, run, where, asked_peak)
        if verdict is not None:
            raise CheckFailed(verdict)
        runs.append((p, where, run))
    fresh = answers.fresh()
    for p, where, run in runs:
        _spot_check(_controller(fresh, p, where), p, run, where)
