"""Benchmarks of pendlab.simulate against the ways one would write the same loops by hand.

Run with ``make bench`` (or ``python bench/bench_simulate.py``). Every comparison is measured
side by side in this one run, interleaved, repeated, and the medians are reported:

1. ``simulate`` with LQR feedback for 10 s against a hand-written ``solve_ivp`` of the same closed
   loop with the same tolerances (goal: at most 1.2x the hand-written time);
2. the same loop through ``control.input_output_response`` on an interconnection of the plant's
   ``nlsys`` and the gain (goal: pendlab at least 4x faster);
3. ``region_of_attraction`` on a 51 x 51 grid of (phi0, omega0), 10 s each, against a loop of one
   ``solve_ivp`` per start with divergence events (goal: at least 20x faster and under 1.5 s).
   The per-start loop is timed on a regular subsample of the grid and scaled to the 2601 starts.
"""

from __future__ import annotations

import math
import statistics
import time

import control
import numpy as np
from scipy.integrate import solve_ivp

import pendlab
from pendlab import kernel, model, region_of_attraction, simulate

PRESET = "A"
P = pendlab.PRESETS[PRESET]
SYS = pendlab.linearize(PRESET)
K, _, _ = control.lqr(SYS.A, SYS.B, np.eye(4), 1)
X0 = np.array([0.0, 0.0, 0.2, 0.0])
T_FINAL = 10.0
RTOL, ATOL = 1e-6, 1e-9
LIMIT = 100.0  # the divergence bounds on |r|, |v|, |omega|: simulate's defaults
U_MAX = 10.0
GRID = 51
PHI0 = np.linspace(-math.pi / 2, math.pi / 2, GRID)
OMEGA0 = np.linspace(-4.0, 4.0, GRID)
SUBSAMPLE = 5  # every 5th start in each direction for the per-start loop: 11 x 11 = 121


def timed(fn, repeat):
    """Median wall time of `repeat` calls and the last result."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


# -- 1. the closed loop by hand --------------------------------------------------------------

k = K.ravel()


def rhs_model(t, x):
    """What a student writes: the package's model and u = −K x with numpy."""
    return model.dynamics(x, -(K @ x).item(), P)


C = model.coefficients(P)
k0, k1, k2, k3 = k.tolist()


def rhs_tight(t, x):
    """A careful hand-written right-hand side: plain floats, the parameters' constants computed
    once, (11) from pendlab's generated kernel."""
    r, v, phi, w = x.tolist()
    return kernel.rates(C, v, phi, w, -(k0 * r + k1 * v + k2 * phi + k3 * w))


def by_hand(rhs, t_eval=None):
    return solve_ivp(rhs, (0.0, T_FINAL), X0, rtol=RTOL, atol=ATOL, t_eval=t_eval)


def pendlab_run(t_eval=None):
    return simulate(PRESET, X0, T_FINAL, K=K, t_eval=t_eval)


# -- 2. python-control's interconnection -----------------------------------------------------


def closed_loop_iosys():
    """The Simulink diagram in python-control: the plant's nlsys with all states as outputs,
    a static gain −K, connected by signal names."""
    plant = model.nlsys(P)
    states = list(model.STATE_NAMES)
    plant_full = control.nlsys(
        plant.updfcn,
        lambda t, x, u, params: x,
        states=states,
        inputs=["F"],
        outputs=states,
        name="plant",
    )
    gain = control.nlsys(
        None, lambda t, x, u, params: -K @ u, inputs=states, outputs=["F"], name="gain"
    )
    return control.interconnect([plant_full, gain], inplist=[], outlist=states)


# -- 3. the region of attraction, one start at a time ----------------------------------------


def events():
    def leave(index):
        def event(t, x):
            return LIMIT - abs(x[index])

        event.terminal = True
        return event

    return [leave(0), leave(1), leave(3)]


EVENTS = events()


def rhs_model_saturated(t, x):
    return model.dynamics(x, float(np.clip(-(K @ x).item(), -U_MAX, U_MAX)), P)


def rhs_tight_saturated(t, x):
    r, v, phi, w = x.tolist()
    u = min(max(-(k0 * r + k1 * v + k2 * phi + k3 * w), -U_MAX), U_MAX)
    return kernel.rates(C, v, phi, w, u)


def per_start_loop(phis, omegas, rhs=rhs_model_saturated):
    caught = np.zeros((phis.size, omegas.size), dtype=bool)
    for i, phi in enumerate(phis):
        for j, omega in enumerate(omegas):
            sol = solve_ivp(
                rhs,
                (0.0, T_FINAL),
                [0.0, 0.0, phi, omega],
                rtol=RTOL,
                atol=ATOL,
                events=EVENTS,
            )
            caught[i, j] = sol.status == 0 and pendlab.caught(sol.y)
    return caught


def main():
    repeat = 7
    print(
        f"preset {PRESET}, LQR (Q = I, R = 1), x0 = {X0.tolist()}, {T_FINAL:g} s, "
        f"rtol = {RTOL:g}, atol = {ATOL:g}; medians of {repeat} runs\n"
    )

    # Warm up imports and caches once, outside the timings.
    pendlab_run(), by_hand(rhs_tight), by_hand(rhs_model)
    rows = {"pendlab": [], "tight": [], "model": []}
    for _ in range(repeat):  # interleaved, so that load on the machine hits all alike
        for name, fn in (
            ("pendlab", pendlab_run),
            ("tight", lambda: by_hand(rhs_tight)),
            ("model", lambda: by_hand(rhs_model)),
        ):
            rows[name].append(timed(fn, 1)[0])
    med = {name: statistics.median(ts) for name, ts in rows.items()}
    sim, ref = pendlab_run(), by_hand(rhs_tight)
    print("1. simulate vs a hand-written solve_ivp of the same loop")
    print(
        f"   pendlab.simulate                     {1e3 * med['pendlab']:8.2f} ms "
        f"({sim.t.size} points)"
    )
    print(
        f"   solve_ivp, plain-float rhs           {1e3 * med['tight']:8.2f} ms "
        f"({ref.t.size} points)"
    )
    print(f"   solve_ivp, rhs = model.dynamics      {1e3 * med['model']:8.2f} ms")
    print(
        f"   ratio pendlab / plain-float solve_ivp  {med['pendlab'] / med['tight']:.2f}x "
        "(goal <= 1.2x)"
    )
    print(f"   ratio pendlab / model.dynamics solve_ivp {med['pendlab'] / med['model']:.2f}x")
    print(
        f"   same end state: max |difference| = {np.max(np.abs(sim.x[:, -1] - ref.y[:, -1])):.1e}\n"
    )

    clsys = closed_loop_iosys()
    T = np.linspace(0.0, T_FINAL, 1001)
    kwargs = {"rtol": RTOL, "atol": ATOL}
    io = lambda: control.input_output_response(  # noqa: E731
        clsys, T, 0.0, X0, solve_ivp_kwargs=kwargs
    )
    ours = lambda: pendlab_run(t_eval=T)  # noqa: E731
    io(), ours()
    t_io, t_ours = [], []
    for _ in range(repeat):
        t_io.append(timed(io, 1)[0])
        t_ours.append(timed(ours, 1)[0])
    t_io, t_ours = statistics.median(t_io), statistics.median(t_ours)
    resp, sim = io(), ours()
    print("2. simulate vs control.input_output_response on an interconnected nlsys")
    print(f"   pendlab.simulate (t_eval = 1001 points)  {1e3 * t_ours:8.2f} ms")
    print(f"   control.input_output_response            {1e3 * t_io:8.2f} ms")
    print(
        f"   pendlab is {t_io / t_ours:.1f}x faster (goal >= 4x); "
        f"max |difference| = {np.max(np.abs(resp.states - sim.x)):.1e}\n"
    )

    sub_phi, sub_omega = PHI0[::SUBSAMPLE], OMEGA0[::SUBSAMPLE]
    n_sub = sub_phi.size * sub_omega.size
    roa_fn = lambda: region_of_attraction(  # noqa: E731
        PRESET, K, PHI0, OMEGA0, u_max=U_MAX, t_final=T_FINAL
    )
    roa_fn()
    t_roa, t_loop, t_tight = [], [], []
    for _ in range(3):
        t, roa = timed(roa_fn, 1)
        t_roa.append(t)
        t, loop = timed(lambda: per_start_loop(sub_phi, sub_omega), 1)
        t_loop.append(t)
        t, loop_tight = timed(lambda: per_start_loop(sub_phi, sub_omega, rhs_tight_saturated), 1)
        t_tight.append(t)
    t_roa, t_loop = statistics.median(t_roa), statistics.median(t_loop)
    t_tight = statistics.median(t_tight)
    scaled = t_loop * GRID * GRID / n_sub
    scaled_tight = t_tight * GRID * GRID / n_sub
    agree = np.sum(roa[::SUBSAMPLE, ::SUBSAMPLE] == loop)
    print(
        f"3. region_of_attraction, {GRID} x {GRID} starts (phi0 in [-pi/2, pi/2], "
        f"omega0 in [-4, 4]), {T_FINAL:g} s each, u_max = {U_MAX:g} N; medians of 3 runs"
    )
    print(
        f"   region_of_attraction (vectorised RK4)    {t_roa:8.3f} s "
        f"({int(roa.sum())} of {roa.size} stabilised)"
    )
    print(
        f"   one solve_ivp per start with events      {t_loop:8.3f} s for {n_sub} starts "
        f"(every {SUBSAMPLE}th), scaled to {GRID * GRID}: {scaled:.1f} s"
    )
    print(
        f"   the same loop with a plain-float rhs     {t_tight:8.3f} s for {n_sub} starts, "
        f"scaled to {GRID * GRID}: {scaled_tight:.1f} s"
    )
    print(
        f"   pendlab is {scaled / t_roa:.0f}x faster than the loop on model.dynamics and "
        f"{scaled_tight / t_roa:.0f}x faster than the plain-float loop (goal >= 20x, and < 1.5 s)"
    )
    print(
        f"   region_of_attraction agrees with the per-start loops on {agree} and "
        f"{int(np.sum(roa[::SUBSAMPLE, ::SUBSAMPLE] == loop_tight))} of {n_sub} subsampled starts"
    )


if __name__ == "__main__":
    main()
