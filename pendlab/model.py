"""The numeric cart–pendulum model: f, g, the dynamics, equilibria and linearisation.

State x = (r, v, φ, ω): cart position [m], cart velocity [m/s], the rod's angle from the
upward vertical, clockwise positive [rad], and its angular velocity [rad/s]. Input u = F, the
horizontal force on the cart [N]. The functions compute the lecture's (1)/(12), vectorised over
columns so that a batch of states costs one call; the arithmetic is
:mod:`pendlab.kernel`, generated from :mod:`pendlab.derivation`.
"""

from __future__ import annotations

import functools

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kernel
from .params import Params, as_params
from .withholding import require_available

__all__ = [
    "EQUILIBRIA",
    "INPUT_NAMES",
    "OUTPUT_MATRIX",
    "OUTPUT_NAMES",
    "STATE_NAMES",
    "dynamics",
    "energy",
    "equilibrium",
    "f",
    "g",
    "linearize",
    "nlsys",
]

STATE_NAMES = ("r", "v", "phi", "omega")
INPUT_NAMES = ("F",)
OUTPUT_NAMES = ("r", "phi")
#: y = C x: the cart position and the rod's angle are measured.
OUTPUT_MATRIX = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
#: The two equilibria by name, as angles of the rod.
EQUILIBRIA = {"upright": 0.0, "hanging": np.pi}


def _state(x: ArrayLike) -> NDArray[np.float64]:
    """Return x as a float array of shape (4,) or (4, N), or raise a ValueError that says so."""
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or x.shape[0] != 4:
        raise ValueError(
            f"x must have shape (4,) or (4, N) with rows (r, v, phi, omega); got shape {x.shape}"
        )
    return x


def _input(u: ArrayLike, x: NDArray[np.float64]) -> NDArray[np.float64] | float:
    """Return u as a scalar or an array of shape (N,) that broadcasts against x's columns."""
    u = np.asarray(u, dtype=float)
    if u.ndim == 0:
        return u.item()
    if u.size == 1 and x.ndim == 1:
        return u.item()
    if x.ndim == 2 and u.shape == (x.shape[1],):
        return u
    expected = "a scalar" if x.ndim == 1 else f"a scalar or shape ({x.shape[1]},)"
    raise ValueError(f"u must be {expected} for x of shape {x.shape}; got shape {u.shape}")


@functools.lru_cache(maxsize=128)
def coefficients(p: Params) -> tuple[float, ...]:
    """The constants of the kernel's (11) for one parameter set (:func:`pendlab.kernel.rates`)."""
    return kernel.coefficients(p.M, p.m, p.l, p.g, p.b)


def f(x: ArrayLike, p: Params | str) -> NDArray[np.float64]:
    """The drift f(x) of ẋ = f(x) + g(x)u, equation (1)/(12).

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
        State (r, v, φ, ω), or N states as columns.
    p : Params or str
        Parameters, or a preset name ("A", "B", "C").

    Returns
    -------
    ndarray
        f(x), of x's shape.
    """
    p = as_params(p)
    x = _state(x)
    return np.stack(kernel.rates(coefficients(p), x[1], x[2], x[3], 0.0, np.sin, np.cos))


def g(x: ArrayLike, p: Params | str) -> NDArray[np.float64]:
    """The input vector g(x) of ẋ = f(x) + g(x)u, equation (1)/(12).

    g(x) = (1/(l q)) (0, 4l, 0, −3 cos φ), q = 4(M+m) − 3m cos²φ.

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
        State (r, v, φ, ω), or N states as columns.
    p : Params or str
        Parameters, or a preset name.

    Returns
    -------
    ndarray
        g(x), of x's shape.
    """
    p = as_params(p)
    x = _state(x)
    inputs = kernel.input_vector(coefficients(p), x[1], x[2], x[3], np.sin, np.cos)
    return np.stack([np.broadcast_to(np.asarray(e, dtype=float), x.shape[1:]) for e in inputs])


def dynamics(x: ArrayLike, u: ArrayLike, p: Params | str) -> NDArray[np.float64]:
    """The nonlinear model ẋ = f(x) + g(x)u, equations (1) and (11).

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
        State (r, v, φ, ω), or N states as columns.
    u : float or array_like, shape (N,)
        Force on the cart [N]: one value, or one per column of x.
    p : Params or str
        Parameters, or a preset name.

    Returns
    -------
    ndarray
        ẋ, of x's shape.

    Raises
    ------
    ValueError
        If x or u has the wrong shape.
    """
    p = as_params(p)
    x = _state(x)
    u = _input(u, x)
    if x.ndim == 1:  # one state: plain floats, several times faster than numpy on 4 numbers
        _, v, phi, omega = x.tolist()
        return np.array(kernel.rates(coefficients(p), v, phi, omega, u))
    return np.stack(kernel.rates(coefficients(p), x[1], x[2], x[3], u, np.sin, np.cos))


def energy(x: ArrayLike, p: Params | str) -> NDArray[np.float64] | float:
    """Total mechanical energy of cart and rod, zero potential at the pivot's height.

    E = ½(M+m)v² + m l cos φ v ω + (2/3) m l² ω² + m g l cos φ. Along a solution,
    dE/dt = F v − b v²: without force and friction E is conserved.

    Parameters
    ----------
    x : array_like, shape (4,) or (4, N)
        State, or states as columns.
    p : Params or str
        Parameters, or a preset name.

    Returns
    -------
    float or ndarray of shape (N,)
        The energy [J].
    """
    require_available("energy", helper=True)
    p = as_params(p)
    x = _state(x)
    e = np.asarray(kernel.energy(p.M, p.m, p.l, p.g, x[1], x[2], x[3], np.cos), dtype=float)
    return e.item() if x.ndim == 1 else e


def _equilibrium_angle(at: str) -> float:
    try:
        return EQUILIBRIA[at]
    except (KeyError, TypeError):
        names = " or ".join(repr(name) for name in EQUILIBRIA)
        raise ValueError(f"unknown equilibrium {at!r}; expected {names}") from None


def equilibrium(at: str = "upright") -> NDArray[np.float64]:
    """The operating point x* of an equilibrium.

    Parameters
    ----------
    at : {"upright", "hanging"}
        ``"upright"``: x* = (0, 0, 0, 0), unstable; ``"hanging"``: x* = (0, 0, π, 0), stable.

    Returns
    -------
    ndarray, shape (4,)

    Raises
    ------
    ValueError
        If `at` is neither name.
    """
    return np.array([0.0, 0.0, _equilibrium_angle(at), 0.0])


_LINEARISATIONS = {"upright": kernel.upright_matrices, "hanging": kernel.hanging_matrices}


def linear_matrices(p: Params, at: str = "upright") -> tuple[NDArray, NDArray]:
    """(A, B) of :func:`linearize` as arrays, for callers that hold a validated `p`."""
    _equilibrium_angle(at)
    A, B = _LINEARISATIONS[at](p.M, p.m, p.l, p.g, p.b)
    # Without friction −4b/d is −0.0; adding 0.0 makes it print as 0.
    return np.array(A) + 0.0, np.array(B)


def linearize(p: Params | str, at: str = "upright"):
    """The centred linear model x̄̇ = A x̄ + B u, y = C x̄, around an equilibrium.

    A and B are those of (2)/(14) upright and of (13) hanging: with s = cos φ* = ±1 and
    d = 4M + m,

        A = [[0, 1, 0, 0], [0, −4b/d, −3mg/d, 0], [0, 0, 0, 1], [0, 3sb/(l d), 3s(M+m)g/(l d), 0]]
        B = (0, 4l, 0, −3s)ᵀ / (l d),   C = [[1, 0, 0, 0], [0, 0, 1, 0]],   D = 0.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    at : {"upright", "hanging"}
        The equilibrium.

    Returns
    -------
    control.StateSpace
        Named states (r, v, phi, omega), input F and outputs (r, phi).

    Raises
    ------
    ValueError
        If `at` is neither name.
    """
    p = as_params(p)
    A, B = linear_matrices(p, at)
    return control.ss(
        A,
        B,
        OUTPUT_MATRIX.copy(),
        np.zeros((2, 1)),
        states=list(STATE_NAMES),
        inputs=list(INPUT_NAMES),
        outputs=list(OUTPUT_NAMES),
        name=f"cartpole_{at}",
    )


def nlsys(p: Params | str, *, name: str = "cartpole"):
    """The nonlinear plant as a python-control ``NonlinearIOSystem``.

    The block the lecture builds in Simulink as ``dx = invpend(x, u)`` followed by an
    integrator: state (r, v, phi, omega), input F, outputs y = (r, phi). Use it with
    ``control.interconnect`` and ``control.input_output_response``.

    Parameters
    ----------
    p : Params or str
        Parameters, or a preset name.
    name : str, default "cartpole"
        The system's name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
    """
    p = as_params(p)

    def update(t, x, u, params):
        return dynamics(x, u[0], p)

    def output(t, x, u, params):
        return OUTPUT_MATRIX @ x

    return control.nlsys(
        update,
        output,
        states=list(STATE_NAMES),
        inputs=list(INPUT_NAMES),
        outputs=list(OUTPUT_NAMES),
        name=name,
    )
