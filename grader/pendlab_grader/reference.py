"""The grader's own versions of the functions the exercises ask for, and how they are bound.

A check grades one function. Where that function calls another graded function of the
student's — exercise 1's simulation calls ``invpend``, exercise 4's ``largest_angle`` calls
``simulate_saturated`` — the check runs with the grader's version of the other function bound
in the student's namespace, so that one mistake costs only its own points.

In the sandboxed grader these versions never enter the child that runs the student's code: the
child binds stand-ins, and the grader runs its version in its own process when one is called
(:func:`served`, :mod:`pendlab_grader.sandbox.callbacks`), each run ending at the deadline of
the call that asked for it. On a namespace of the grader's own process (:func:`bound`) they are
bound themselves, and work only while bound for a check: called directly, they refuse
(:class:`ReferenceUnavailable`). And while a check calls a function that builds a loop,
pendlab's simulation functions are withheld (:func:`pendlab.simulation.withheld`): the exercise
asks for the loop to be built with python-control or ``solve_ivp``.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Iterator, MutableMapping, Sequence
from typing import Any

import control
import numpy as np
import scipy.linalg

from pendlab import criteria, kernel
from pendlab.model import OUTPUT_MATRIX, coefficients, dynamics, linear_matrices
from pendlab.params import Params, as_params
from pendlab.simulation.held import held_run
from pendlab.simulation.reference import FOLLOW_SWINGS, Stops, reference_run
from pendlab_grader.swing_up import controller as swing

__all__ = [
    "LOOP_FUNCTIONS",
    "REFERENCES",
    "OutOfTime",
    "ReferenceUnavailable",
    "bound",
    "loop_message",
    "served",
]

_active: contextvars.ContextVar[frozenset[str]] = contextvars.ContextVar(
    "pendlab_bound_references", default=frozenset()
)
#: The ``time.monotonic()`` by which the call that asked for a run must end (:func:`served`).
_deadline: contextvars.ContextVar[float] = contextvars.ContextVar(
    "pendlab_reference_deadline", default=math.inf
)


class ReferenceUnavailable(RuntimeError):
    """The grader's version of a function was called outside the check that binds it."""


def _reference(name: str) -> Callable[[Callable], Callable]:
    def wrap(function: Callable) -> Callable:
        @functools.wraps(function)
        def guarded(*args: Any, **kwargs: Any) -> Any:
            if name not in _active.get():
                raise ReferenceUnavailable(
                    f"pendlab_grader.reference.{name} is the grader's version of `{name}`, "
                    "used only while another of your functions is graded — write your own"
                )
            return function(*args, **kwargs)

        return guarded

    return wrap


class OutOfTime(TimeoutError):
    """A run of the grader's version outlasted the call of the student's that asked for it."""


@dataclasses.dataclass(frozen=True)
class _TimedStops(Stops):
    """:class:`~pendlab.simulation.reference.Stops` that also end a run served for a call, at
    that call's deadline: the student chooses the horizon and the gain, which may make a run
    arbitrarily long."""

    def reached(self, x):
        _in_time()
        return super().reached(x)

    def events(self):
        def in_time(_t, _x):
            _in_time()
            return 1.0

        return (*super().events(), in_time)


def _in_time() -> None:
    if time.monotonic() >= _deadline.get():
        raise OutOfTime("the grader's version ran out of the time of the call that asked for it")


#: When the grader's loops stop: the rod falls, or the run diverges (or a served run is out of
#: time).
STOPS = _TimedStops()
#: The open-loop rod followed through its swings (or until a served run is out of time).
SWINGS = _TimedStops(fall=FOLLOW_SWINGS.fall, r_max=FOLLOW_SWINGS.r_max)


def _upright(p):
    A, B = linear_matrices(as_params(p), "upright")
    return A, B, OUTPUT_MATRIX.copy()


def _gain(K) -> np.ndarray:
    return np.asarray(K, dtype=float).reshape(1, 4)


def _until_fall(p, K, x0, t, *, u_max=None, atol):
    """The grader's loop u = sat(−K x) at the times t (RK45, rtol = 1e-8), stopped when the rod
    falls: a lost rod is not followed, so fewer columns come back."""
    run = reference_run(
        p, x0, t, K=K, u_max=u_max, stops=STOPS, method="RK45", rtol=1e-8, atol=atol
    )
    return run.x, run.u


# --- exercise 1 ----------------------------------------------------------------------------


@_reference("invpend")
def invpend(x, u, p):
    """ẋ = f(x) + g(x)u, equation (11).

    One state with preset or explicit parameters, as a solver asks at every step, is computed
    as :func:`pendlab.model.dynamics` computes it, in plain floats, without its checks.
    """
    x = np.asarray(x, dtype=float)
    u = u if type(u) is float else float(np.asarray(u).item())
    if x.shape == (4,) and type(p) is Params:
        _, v, phi, omega = x.tolist()
        return np.array(kernel.rates(_coefficients(p), v, phi, omega, u))
    return dynamics(x, u, p)


#: The kernel's constants of a parameter set, kept for the calls of a run.
_coefficients = functools.lru_cache(maxsize=64)(coefficients)


@_reference("simulate_open_loop")
def simulate_open_loop(p, x0, t):
    """The unforced nonlinear model from x0 at the times t, (4, len(t))."""
    run = reference_run(p, x0, t, stops=SWINGS, method="RK45", rtol=1e-8, atol=1e-8)
    return run.x


# --- exercises 2 and 3 -----------------------------------------------------------------------


@_reference("place_gain")
def place_gain(p, poles):
    """K with eig(A − BK) = poles, upright linearisation."""
    A, B, _ = _upright(p)
    return control.place(A, B, poles)


@_reference("lqr_gain")
def lqr_gain(p, Q, R):
    """The LQR gain for Q, R, upright linearisation."""
    A, B, _ = _upright(p)
    return control.lqr(A, B, Q, R)[0]


@_reference("simulate_feedback")
def simulate_feedback(p, K, x0, t):
    """The nonlinear loop u = −K x from x0 at the times t, (4, len(t))."""
    return _until_fall(p, _gain(K), x0, t, atol=1e-8)[0]


@_reference("catching_gain")
def catching_gain(p):
    """A gain that catches the rod of exercise 3's task: LQR with Q = I, R = 1."""
    A, B, _ = _upright(p)
    return control.lqr(A, B, np.eye(4), 1.0)[0]


# --- exercise 4 ----------------------------------------------------------------------------


@_reference("simulate_saturated")
def simulate_saturated(p, K, x0, u_max, t):
    """The nonlinear loop u = sat(−K x) from x0 at the times t: (X, U)."""
    return _until_fall(p, _gain(K), x0, t, u_max=u_max, atol=1e-10)


@_reference("largest_angle")
def largest_angle(p, K, u_max):
    """The lower end of the final bisection interval of the largest caught start angle."""
    t = np.linspace(0.0, criteria.CATCH_HORIZON, 301)
    low, high = 0.0, np.pi / 2
    while high - low > 1e-3:
        middle = 0.5 * (low + high)
        X, _ = simulate_saturated.__wrapped__(p, K, np.array([0.0, 0.0, middle, 0.0]), u_max, t)
        if X.shape[1] == t.size and criteria.caught(X):
            low = middle
        else:
            high = middle
    return low


# --- exercise 5 ----------------------------------------------------------------------------


@_reference("observability_matrix")
def observability_matrix(p):
    """[C; CA; CA²; CA³] of the upright linearisation."""
    A, _, C = _upright(p)
    return control.obsv(A, C)


@_reference("observer_gain")
def observer_gain(p, poles):
    """L with eig(A − LC) = poles."""
    A, _, C = _upright(p)
    return control.place(A.T, C.T, poles).T


@_reference("observer_poles")
def observer_poles(controller_poles):
    """Four observer poles left of every controller pole."""
    fastest = float(np.min(np.real(controller_poles)))
    return [3 * fastest - k for k in range(4)]


# --- exercise 6 ----------------------------------------------------------------------------


@_reference("output_feedback_gains")
def output_feedback_gains(p):
    """K placed at {−1, −2, −3, −4}, L at {−5, −6, −7, −8}."""
    A, B, C = _upright(p)
    return control.place(A, B, [-1, -2, -3, -4]), control.place(A.T, C.T, [-5, -6, -7, -8]).T


def observed_loop(p, K, L, x0, t, w, eta, *, substeps: int = 4):
    """The grader's run of exercise 6's observed loop on the nonlinear plant.

    y = C x + η, u = −K x̂ + w on the plant, the observer fed y and the commanded −K x̂, x̂(0) = 0;
    the noise w (N,) and η (2, N) interpolated linearly between the times t. Between two grid
    points the noise is a straight line and the right-hand side smooth, so classical Runge–Kutta
    with `substeps` steps per interval is accurate to about 1e-8 (tests/test_checks.py compares
    it with DOP853 at rtol = 1e-12). Returns (X, Xhat, U) at the times t; shorter if the rod fell.
    """
    A, B, C = _upright(p)
    K = _gain(K)[0]
    L = np.asarray(L, dtype=float).reshape(4, 2)
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float).reshape(-1)
    eta = np.asarray(eta, dtype=float).reshape(2, -1)
    c = coefficients(p)
    F = A - L @ C  # x̂̇ = (A − LC) x̂ + B u + L y
    b = B[:, 0]

    def rhs(z, force_noise, measured_noise):
        x, xhat = z[:4], z[4:]
        command = -float(K @ xhat)
        plant = kernel.rates(c, x[1], x[2], x[3], command + force_noise)
        y = np.array([x[0], x[2]]) + measured_noise
        return np.concatenate([plant, F @ xhat + b * command + L @ y])

    z = np.concatenate([np.asarray(x0, dtype=float), np.zeros(4)])
    states = [z]
    for i in range(t.size - 1):
        h = (t[i + 1] - t[i]) / substeps
        dw = (w[i + 1] - w[i]) / substeps
        deta = (eta[:, i + 1] - eta[:, i]) / substeps
        for k in range(substeps):
            w0, e0 = w[i] + k * dw, eta[:, i] + k * deta
            k1 = rhs(z, w0, e0)
            k2 = rhs(z + 0.5 * h * k1, w0 + 0.5 * dw, e0 + 0.5 * deta)
            k3 = rhs(z + 0.5 * h * k2, w0 + 0.5 * dw, e0 + 0.5 * deta)
            k4 = rhs(z + h * k3, w0 + dw, e0 + deta)
            z = z + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if STOPS.reached(z) is not None:
            break
        states.append(z)
    Z = np.array(states).T
    X, Xhat = Z[:4], Z[4:]
    return X, Xhat, -(K @ Xhat) + w[: Z.shape[1]]


@_reference("simulate_output_feedback")
def simulate_output_feedback(p, K, L, x0, t, w, eta):
    """Exercise 6's observed loop with the noise sequences w (N,) and η (2, N)."""
    return observed_loop(p, K, L, x0, t, w, eta)


@_reference("kalman_gain")
def kalman_gain(p, QN, RN):
    """The steady-state Kalman gain for actuator-noise intensity QN and sensor intensity RN."""
    A, B, C = _upright(p)
    return control.lqe(A, B, C, QN, RN)[0]


# --- exercise 7 ----------------------------------------------------------------------------

#: Exercise 7's bisection of the sample period: the start at rest, the interval [0, longest] s
#: and the width at which it stops [s].
SAMPLED_START = (0.0, 0.0, 0.2, 0.0)
LONGEST_PERIOD = 2.0
PERIOD_TOLERANCE = 1e-3


def zoh(p, T):
    """(Φ, Γ): the upright linearisation sampled with a zero-order hold for the period T, the
    blocks of exp([[A, B], [0, 0]] T)."""
    A, B, _ = _upright(p)
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 5))]]) * float(T))
    return E[:4, :4], E[:4, 4:]


def placed_discrete(p, T, poles):
    """K_d with eig(Φ − ΓK_d) = e^{s T} for the continuous poles s."""
    Phi, Gamma = zoh(p, T)
    return control.place(Phi, Gamma, np.exp(np.asarray(poles, dtype=complex) * float(T)))


def dlqr_sampled(p, T, Q, R):
    """The discrete LQR gain of the sampled cost, Q_d = Q T and R_d = R T."""
    Phi, Gamma = zoh(p, T)
    T = float(T)
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float).reshape(1, 1)
    return control.dlqr(Phi, Gamma, Q * T, R * T)[0]


def sampled_loop(p, K, x0, T, n, *, delay: int = 0):
    """The grader's sampled-data loop of exercise 7 on the nonlinear plant.

    At t_k = k T the state is sampled and u = −K x_k computed; it is applied `delay` samples
    later (a force computed before the first sample is 0) and held until the next sample, while
    the plant (11) moves on (:func:`pendlab.simulation.held.held_run`: classical Runge–Kutta,
    steps of at most :data:`~pendlab.simulation.held.MAX_STEP`).

    Returns
    -------
    X : ndarray, shape (4, k + 1)
        The samples x_0 … x_k; k = n unless the rod fell or the run diverged (:data:`STOPS`)
        during interval k, whose end is not a sample.
    U : ndarray, shape (k,)
        The force held over each completed interval.
    """
    gains = _gain(K)[0].tolist()

    def law(x):
        return -sum(k * value for k, value in zip(gains, x, strict=True))

    run = held_run(as_params(p), law, x0, float(T), int(n), delay=delay, stops=STOPS)
    return run.x, run.u


def sample_period_limit(p, poles, design: str) -> float:
    """Exercise 7's bisection: the largest sample period T at which the placed gain still catches
    the rod from :data:`SAMPLED_START` — the lower end of the final interval.

    `design` "continuous" uses K with eig(A − BK) = `poles` at every T; "discrete" places
    eig(Φ − ΓK_d) at e^{s T} for each T. Each run lasts ⌈CATCH_HORIZON / T⌉ samples.
    """
    if design == "continuous":
        A, B, _ = _upright(p)
        fixed = control.place(A, B, poles)
    elif design != "discrete":
        raise ValueError(f'design must be "continuous" or "discrete", got {design!r}')
    low, high = 0.0, LONGEST_PERIOD
    while high - low > PERIOD_TOLERANCE:
        T = 0.5 * (low + high)
        K = fixed if design == "continuous" else placed_discrete(p, T, poles)
        n = math.ceil(criteria.CATCH_HORIZON / T)
        X, _ = sampled_loop(p, K, SAMPLED_START, T, n)
        if X.shape[1] == n + 1 and criteria.caught(X):
            low = T
        else:
            high = T
    return low


@_reference("discretize")
def discretize(p, T):
    """(Φ, Γ) of the zero-order-hold sampled upright linearisation."""
    return zoh(p, T)


@_reference("discrete_place_gain")
def discrete_place_gain(p, T, poles):
    """K_d with eig(Φ − ΓK_d) = e^{s T}."""
    return placed_discrete(p, T, poles)


@_reference("discrete_lqr_gain")
def discrete_lqr_gain(p, T, Q, R):
    """control.dlqr(Φ, Γ, Q T, R T)'s gain."""
    return dlqr_sampled(p, T, Q, R)


#: The most samples the grader's version of exercise 7's loop runs (a check asks for thousands):
#: its run keeps every sample.
MAX_SAMPLES = 1_000_000


@_reference("simulate_sampled")
def simulate_sampled(p, K, x0, T, n):
    """The sampled-data loop u_k = −K x_k, held: (X, U) at the n + 1 samples."""
    if int(n) > MAX_SAMPLES:
        raise ValueError(f"the grader's version runs at most {MAX_SAMPLES} samples, not {n}")
    return sampled_loop(p, K, x0, T, n)


@_reference("largest_sample_period")
def largest_sample_period(p, poles, design):
    """The bisection of the largest sample period that still catches the rod."""
    return sample_period_limit(p, poles, design)


# --- exercise 8 ----------------------------------------------------------------------------


def _state(x) -> np.ndarray:
    return np.array(x, dtype=float).reshape(4)


#: The course's swing-up design (its defaults), made once: the controller's pieces are called at
#: every sample.
_DESIGN = swing.SwingUpDesign()


@_reference("rod_energy")
def rod_energy(x, p):
    """E = (2/3) m l² ω² + m g l cos φ."""
    return float(swing._rod_energy(_state(x), as_params(p)))


@_reference("pumping_acceleration")
def pumping_acceleration(x, p):
    """The course's pumping law a = n g sat(k Ê ω cos φ / ω₀)."""
    return swing._pumping(_state(x), as_params(p), _DESIGN)


@_reference("swing_up_force")
def swing_up_force(x, p, u_max):
    """The force for the pumping acceleration with the cart centred, clipped."""
    return swing._swing_up_force(_state(x), as_params(p), float(u_max), _DESIGN)


@_reference("balancing_gain")
def balancing_gain(p):
    """Discrete LQR at 100 Hz with the course's weights."""
    return swing._balancing_gain(as_params(p), swing.SAMPLE_TIME, np.array(_DESIGN.weights))


@_reference("in_balancing_region")
def in_balancing_region(x, K, u_max):
    """Within 0.5 rad of upright, where the gain's command is within the limit.

    The switching region's test (``SwitchingRegion.contains`` of the swing-up design) in plain
    floats: a controller asks at every sample, and numpy costs more than the test on 4 numbers.
    """
    r, v, phi, omega = _state(x).tolist()
    k_r, k_v, k_phi, k_omega = _gain(K)[0].tolist()
    phi = math.pi - (math.pi - phi) % (2 * math.pi)  # wrapped to (−π, π], as wrap_angle does
    command = k_r * r + k_v * v + k_phi * phi + k_omega * omega
    return abs(phi) < _DESIGN.switch_angle and abs(command) < float(u_max)


@_reference("swing_up_controller")
def swing_up_controller(p, u_max):
    """The course's reference swing-up as a function of the state."""
    p, u_max, design = as_params(p), float(u_max), _DESIGN
    K = swing._balancing_gain(p, swing.SAMPLE_TIME, np.array(design.weights))
    region = swing.SwitchingRegion(design.switch_angle, K, u_max)
    controller = swing.SwingUpController(p, u_max, design, K, region)
    return lambda x: controller._force(_state(x))


#: The grader's version of every graded function, per assignment.
REFERENCES: dict[str, dict[str, Callable]] = {
    "01-nonlinear-model": {"invpend": invpend, "simulate_open_loop": simulate_open_loop},
    "02-state-feedback": {"place_gain": place_gain, "lqr_gain": lqr_gain},
    "03-feedback-on-nonlinear": {
        "place_gain": place_gain,
        "lqr_gain": lqr_gain,
        "simulate_feedback": simulate_feedback,
        "catching_gain": catching_gain,
    },
    "04-saturation": {"simulate_saturated": simulate_saturated, "largest_angle": largest_angle},
    "05-observer": {
        "observability_matrix": observability_matrix,
        "observer_gain": observer_gain,
        "observer_poles": observer_poles,
    },
    "06-output-feedback": {
        "output_feedback_gains": output_feedback_gains,
        "simulate_output_feedback": simulate_output_feedback,
        "kalman_gain": kalman_gain,
    },
    "07-sampled-control": {
        "discretize": discretize,
        "discrete_place_gain": discrete_place_gain,
        "discrete_lqr_gain": discrete_lqr_gain,
        "simulate_sampled": simulate_sampled,
        "largest_sample_period": largest_sample_period,
    },
    "08-swing-up": {
        "rod_energy": rod_energy,
        "pumping_acceleration": pumping_acceleration,
        "swing_up_force": swing_up_force,
        "balancing_gain": balancing_gain,
        "in_balancing_region": in_balancing_region,
        "swing_up_controller": swing_up_controller,
    },
}

#: The functions that build a loop, or write a controller: pendlab's simulation (and its
#: reference swing-up) is withheld while they are checked.
LOOP_FUNCTIONS: dict[str, frozenset[str]] = {
    "01-nonlinear-model": frozenset({"simulate_open_loop"}),
    "03-feedback-on-nonlinear": frozenset({"simulate_feedback"}),
    "04-saturation": frozenset({"simulate_saturated", "largest_angle"}),
    "06-output-feedback": frozenset({"simulate_output_feedback"}),
    "07-sampled-control": frozenset({"simulate_sampled", "largest_sample_period"}),
    "08-swing-up": frozenset(REFERENCES["08-swing-up"]),
}

#: What the withheld functions say where an exercise asks for more than a loop.
OWN_DESIGN = {
    "08-swing-up": (
        "exercise 8 asks you to write the swing-up yourself; pendlab.swing_up is the "
        "chapter's reference design, which the grader compares yours with"
    ),
}


def loop_message(assignment: str, name: str) -> str | None:
    """What pendlab's simulation functions say while `name` of `assignment` is checked, or None
    if they stay available."""
    if name not in LOOP_FUNCTIONS.get(assignment, ()):
        return None
    if assignment in OWN_DESIGN:
        return OWN_DESIGN[assignment]
    return (
        f"exercise {int(assignment[:2])} asks you to build this loop yourself, with "
        "python-control (control.nlsys blocks joined by control.interconnect, run by "
        "control.input_output_response) or with scipy.integrate.solve_ivp"
    )


#: The names OpenBLAS builds give the setter of their thread count.
_BLAS_SETTERS = (
    "openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "scipy_openblas_set_num_threads64_",
)


@functools.cache
def _one_blas_thread() -> None:
    """Hold the OpenBLAS libraries this process has loaded (numpy's, scipy's) to one thread.

    The grader's versions run here on matrices of four rows; after a call it ran threaded,
    OpenBLAS's pool spins for a tenth of a second, on the processor the child that asked is
    waiting for. The child runs with one thread (``OPENBLAS_NUM_THREADS=1``), as these did there.
    """
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    except OSError:
        return
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _BLAS_SETTERS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter(1)
                break


def served(assignment: str, names: Sequence[str]) -> dict[str, Callable[[list, dict, float], Any]]:
    """The grader's versions of `names` as the sandbox runs them for a call's stand-ins.

    Each is ``run(args, kwargs, deadline)``: the version called in this process — past its
    guard, which keeps it from student code in a namespace of this process, not from the grader
    — ending its run, with :class:`OutOfTime`, at `deadline`, the ``time.monotonic()`` by which
    the call that asked for it must end. The first call holds this process's BLAS to one thread
    (:func:`_one_blas_thread`).
    """
    references = REFERENCES.get(assignment, {})
    _one_blas_thread()

    def serving(function: Callable) -> Callable[[list, dict, float], Any]:
        def run(args: list, kwargs: dict, deadline: float) -> Any:
            limit = _deadline.set(deadline)
            try:
                return function(*args, **kwargs)
            finally:
                _deadline.reset(limit)

        return run

    return {
        name: serving(references[name].__wrapped__)
        for name in sorted(set(names))
        if name in references
    }


def others(assignment: str, name: str) -> tuple[str, ...]:
    """The graded functions of `assignment` other than `name`: bound while `name` is checked."""
    return tuple(other for other in REFERENCES.get(assignment, {}) if other != name)


@contextlib.contextmanager
def bound(
    namespace: MutableMapping[str, Any], assignment: str, names: Sequence[str]
) -> Iterator[None]:
    """Bind the grader's versions of `names` in `namespace` for the duration of the block.

    The namespace's own entries are put back afterwards (or removed, if it had none).
    """
    references = REFERENCES.get(assignment, {})
    names = [name for name in names if name in references]
    missing = object()
    saved = {name: namespace.get(name, missing) for name in names}
    token = _active.set(_active.get() | frozenset(names))
    try:
        for name in names:
            namespace[name] = references[name]
        yield
    finally:
        _active.reset(token)
        for name, value in saved.items():
            if value is missing:
                namespace.pop(name, None)
            else:
                namespace[name] = value
