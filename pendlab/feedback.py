"""State feedback helpers around python-control: gain normalisation, closed-loop poles, saturation.

python-control designs the gains (``control.place``, ``control.lqr``); this module adds what a lab
needs around them: one accepted shape for a gain K of the law u = −K x (exercises 2 and 3), the
poles of A − BK, and the actuator's Saturation block (exercise 4).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["WholeLqrResultError", "as_gain", "closed_loop_poles", "saturate"]


class WholeLqrResultError(TypeError):
    """A gain that is the whole triple (K, S, E) ``control.lqr`` returns, not its K."""

    @staticmethod
    def message(name: str = "K", verb: str = "pass") -> str:
        """The hint, for a gain called `name` that the reader should `verb` ("pass", "return")."""
        return (
            f"{name} looks like the whole result (K, S, E) of control.lqr; {verb} its first "
            "element: K, S, E = control.lqr(A, B, Q, R)"
        )

    @staticmethod
    def matches(K: object, n_states: int) -> bool:
        """Whether K is shaped like (K, S, E): n gains, an n × n matrix and n poles.

        Judged by shapes, not types, so the triple is recognised also after it has travelled
        as plain lists (as answers do between a grader's processes).
        """
        if not isinstance(K, tuple | list) or len(K) != 3:
            return False
        try:
            gain, riccati, poles = (np.shape(part) for part in K)
        except Exception:  # a part's own __array__ or __len__ may raise anything
            return False
        return (
            int(np.prod(gain)) == n_states
            and len(gain) <= 2
            and riccati == (n_states, n_states)
            and poles == (n_states,)
        )


def as_gain(K: ArrayLike, n_states: int = 4) -> NDArray[np.float64]:
    """Return a state-feedback gain as a float array of shape (1, n_states).

    Accepts what students and python-control produce for a single-input plant: a list or tuple,
    a 1-D array of shape (n,), a row (1, n), a column (n, 1), or a ``numpy.matrix``.

    Parameters
    ----------
    K : array_like
        The gain of u = −K x.
    n_states : int, default 4
        The number of states n; 4 for the cart–pendulum (r, v, φ, ω).

    Returns
    -------
    ndarray, shape (1, n_states)
        A new float array.

    Raises
    ------
    TypeError
        If K is not numeric (strings, None, objects); a :class:`WholeLqrResultError` if it is
        the whole result (K, S, E) of ``control.lqr``.
    ValueError
        If K has another shape or an entry that is not finite.

    Examples
    --------
    >>> as_gain([1, 2, 3, 4])
    array([[1., 2., 3., 4.]])
    """
    if K is None or isinstance(K, str | bytes):
        raise TypeError(f"K must be a numeric array of {n_states} gains, got {type(K).__name__}")
    if WholeLqrResultError.matches(K, n_states):
        raise WholeLqrResultError(WholeLqrResultError.message())
    try:
        arr = np.asarray(K)  # a numpy.matrix becomes a plain ndarray here
        if np.iscomplexobj(arr):
            raise TypeError("complex entries")
        arr = np.array(arr, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(
            f"K must be a numeric array of {n_states} gains; could not convert a "
            f"{type(K).__name__}: {err}"
        ) from None
    if arr.shape not in ((n_states,), (1, n_states), (n_states, 1)):
        raise ValueError(
            f"K must have shape ({n_states},), (1, {n_states}) or ({n_states}, 1) for "
            f"u = -K x with {n_states} states; got shape {arr.shape}"
        )
    arr = arr.reshape(1, n_states)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"K must be finite; got {arr.ravel().tolist()}")
    return arr


def closed_loop_poles(A: ArrayLike, B: ArrayLike, K: ArrayLike) -> NDArray[np.complex128]:
    """The eigenvalues of A − BK, the closed loop of ẋ = Ax + Bu under u = −Kx.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, 1)
    K : array_like
        Any form :func:`as_gain` accepts.

    Returns
    -------
    ndarray, shape (n,)
        The poles, sorted by real part then imaginary part (complex dtype).

    Raises
    ------
    ValueError
        If the shapes do not fit together.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square, got shape {A.shape}")
    n = A.shape[0]
    if B.ndim == 1:
        B = B.reshape(n, 1) if B.size == n else B
    if B.shape != (n, 1):
        raise ValueError(f"B must have shape ({n}, 1) for a single input, got shape {B.shape}")
    poles = np.linalg.eigvals(A - B @ as_gain(K, n))
    return np.sort_complex(poles.astype(complex))


def saturate(u: ArrayLike, u_max: float | None) -> NDArray[np.float64] | float:
    """The Saturation block: clip the force to −u_max ≤ u ≤ u_max.

    Parameters
    ----------
    u : float or array_like
        The commanded force(s) [N].
    u_max : float or None
        The actuator's limit [N], > 0; None means no limit.

    Returns
    -------
    float or ndarray
        A float for a scalar u, otherwise an array of u's shape.

    Raises
    ------
    ValueError
        If u_max is not a finite number > 0.
    """
    u_arr = np.asarray(u, dtype=float)
    if u_max is not None:
        u_max = check_u_max(u_max)
        u_arr = np.clip(u_arr, -u_max, u_max)
    return u_arr.item() if u_arr.ndim == 0 else u_arr


def check_u_max(u_max) -> float | None:
    """Return u_max as a float (or None), or raise a ValueError saying what is expected."""
    if u_max is None:
        return None
    if isinstance(u_max, bool | str | bytes) or np.ndim(u_max) != 0:
        raise ValueError(f"u_max must be a number > 0 (the force limit in N), got {u_max!r}")
    try:
        value = float(u_max)
    except (TypeError, ValueError):
        raise ValueError(
            f"u_max must be a number > 0 (the force limit in N), got {u_max!r}"
        ) from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"u_max must be a finite number > 0 (the force limit in N), got {u_max!r}")
    return value
