"""Reading a student's answer: calling their function, and what it returns as numbers.

Every reader turns whatever a student's code returns or raises into a :class:`CheckFailed` whose
message names the function and says what was expected, never the expected values. They hold no
answer, so the student's self-check and the course's grader read answers with the same ones.

:func:`call` reaches the student's functions through an *answers* object, which has two
things (:class:`Answers`): ``answers[name]``, the student's object `name` (or a
:class:`CheckFailed` saying that the notebook does not define it), and
``answers.call(name, *args, returns_function=False)``, which calls it under the check's rules.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .. import feedback
from .errors import CheckFailed
from .frames import where_raised

__all__ = [
    "Answers",
    "as_array",
    "as_forces",
    "as_matrix",
    "as_number",
    "as_observer_gain",
    "as_poles",
    "as_samples",
    "as_trajectory",
    "as_truth",
    "as_vector",
    "call",
    "gain_answer",
    "raising_as",
    "show_poles",
]

_MAX_MESSAGE = 300


class Answers(Protocol):
    """The student's functions as a reader calls them."""

    def __getitem__(self, name: str) -> Any: ...

    def call(self, name: str, *args: Any, returns_function: bool = False) -> Any: ...


def _short(text: object) -> str:
    text = str(text)
    return text if len(text) <= _MAX_MESSAGE else text[: _MAX_MESSAGE - 1] + "…"


def call(
    answers: Answers, name: str, *args: Any, context: str = "", returns_function: bool = False
) -> Any:
    """Call the student's function `name` with `args`; any failure becomes a CheckFailed.

    Parameters
    ----------
    answers : Answers
        The student's namespace.
    name : str
        The function's name.
    *args
        Plain arguments.
    context : str, optional
        What the call was for (e.g. ``"for preset B"``), appended to messages.
    returns_function : bool, default False
        The function returns a function (exercise 8's controller), to be called under the
        check's rules (``answers.call``).
    """
    function = answers[name]
    where = f" {context}" if context else ""
    if not callable(function):
        raise CheckFailed(
            f"`{name}` should be a function; your notebook defines it as a "
            f"{type(function).__name__}"
        )
    try:
        return answers.call(name, *args, returns_function=returns_function)
    except CheckFailed:
        raise
    except NotImplementedError:
        raise CheckFailed(
            f"`{name}` is not written yet: replace `raise NotImplementedError()` in its answer "
            "cell with your code, then run that cell"
        ) from None
    except Exception as error:
        if type(error).__name__ in _GRADER_RULES:
            # The rule the student met is the whole message; it must not be cut short.
            raise CheckFailed(f"`{name}`{where} raised {type(error).__name__}: {error}") from None
        raise CheckFailed(
            f"`{name}`{where} raised {type(error).__name__}: {_short(error)}{where_raised(error)}"
        ) from None


#: Errors that state a rule of the exercise rather than a bug: pendlab's simulation (or a helper)
#: withheld while a loop (or that quantity) is checked, the grader's versions refusing to stand
#: in for an answer.
_GRADER_RULES = ("SimulationWithheld", "Withheld", "ReferenceUnavailable")


def as_array(value: Any, what: str, *, shape: tuple[int, ...] | None = None) -> NDArray:
    """`value` as a finite float array (of `shape`, if given), or a CheckFailed about `what`."""
    if value is None:
        raise CheckFailed(f"{what} is None — did you forget a `return`?")
    if isinstance(value, str | bytes):
        raise CheckFailed(f"{what} is a string ({_short(repr(value))}); expected numbers")
    try:
        array = np.asarray(value)
        if np.iscomplexobj(array):
            # Complex numbers with no imaginary part (from eig, say) are still real answers.
            if np.any(array.imag != 0):
                raise CheckFailed(f"{what} has complex entries; expected real numbers")
            array = array.real
        array = np.asarray(array, dtype=float)
    except CheckFailed:
        raise
    except Exception:  # an answer's own __array__ or __float__ may raise anything
        raise CheckFailed(
            f"{what} is a {type(value).__name__} that cannot be read as an array of numbers"
        ) from None
    if shape is not None and array.shape != shape:
        raise CheckFailed(f"{what} has shape {array.shape}; expected {shape}")
    if not np.all(np.isfinite(array)):
        raise CheckFailed(f"{what} contains NaN or infinite values")
    return array


def gain_answer(value: Any, what: str = "K", n_states: int = 4) -> NDArray:
    """A student's answer read as a gain, a (1, n) array: :func:`pendlab.feedback.as_gain` with
    messages for the student.

    The forms accepted are those of :func:`pendlab.feedback.as_gain`, which also recognises the
    whole (K, S, E) of ``control.lqr``, and complex numbers whose imaginary parts are zero; for
    anything else the messages here name `what` and say what was expected. A column
    (n, 1) is refused as transposed: the tasks ask for a row, and u = −K x with a column fails
    in the student's own cells that follow.
    """
    try:
        shape = np.shape(value)
    except Exception:  # ragged, or an answer's own __array__ raising
        shape = None
    if shape == (n_states, 1):
        raise CheckFailed(
            f"{what} has shape ({n_states}, 1), a column; expected (1, {n_states}), a row, for "
            "u = −K x — did you transpose?"
        )
    try:
        return feedback.as_gain(value, n_states)
    except feedback.WholeLqrResultError:
        raise CheckFailed(feedback.WholeLqrResultError.message(what, "return")) from None
    except Exception:  # an answer's own __array__ or __float__ may raise anything
        pass
    array = as_array(value, what)
    if array.size == n_states and array.ndim <= 2 and (array.ndim < 2 or 1 in array.shape):
        return gain_answer(array, what, n_states)  # a complex answer with no imaginary part
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected ({1}, {n_states}), one gain per state "
        "(r, v, φ, ω), for u = −K x"
    )


def as_observer_gain(value: Any, what: str = "L") -> NDArray:
    """An observer gain as a (4, 2) array; a (2, 4) one is reported as transposed."""
    array = as_array(value, what)
    if array.shape == (4, 2):
        return array
    if array.shape == (2, 4):
        raise CheckFailed(f"{what} has shape (2, 4); expected (4, 2) — did you transpose?")
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected (4, 2): one column per measured output (r, φ)"
    )


def as_trajectory(value: Any, what: str, n_times: int, n_rows: int = 4) -> NDArray:
    """A trajectory as an (n_rows, T) array; (T, n_rows) is reported as transposed."""
    for field, kind in (("x", "Simulation"), ("y", "solve_ivp result")):
        # In the student's own kernel the result object itself may come back; name the field.
        if not isinstance(value, np.ndarray | list | tuple) and hasattr(value, field):
            raise CheckFailed(f"{what} is a {kind}; return its array `.{field}` instead")
    array = as_array(value, what)
    if array.shape == (n_rows, n_times):
        return array
    hint = ""
    if array.shape == (n_times, n_rows):
        hint = " — did you transpose? Trajectories are stored state by time"
    raise CheckFailed(
        f"{what} has shape {array.shape}; expected ({n_rows}, {n_times}): one row per "
        f"{'state' if n_rows == 4 else 'signal'}, one column per time in t{hint}"
    )


def as_samples(value: Any, what: str, n_samples: int) -> NDArray:
    """The samples of a sampled-data run: (4, n_samples), or fewer columns if the run stopped
    early at a fall."""
    array = as_array(value, what)
    if array.ndim == 2 and array.shape[0] == 4 and 1 <= array.shape[1] <= n_samples:
        return array
    return as_trajectory(array, what, n_samples)


def as_forces(value: Any, what: str, sizes: tuple[int, ...], message: str) -> NDArray:
    """A sequence of forces, flattened, of one of the lengths `sizes`; else `message`, in which
    ``{size}`` is the length found."""
    forces = as_array(value, what).ravel()
    if forces.size not in sizes:
        raise CheckFailed(message.format(size=forces.size))
    return forces


def as_number(value: Any, what: str, *, message: str | None = None) -> float:
    """One number; else `message` (default: "`what` should be one number"), in which
    ``{shape}`` is the shape found."""
    array = as_array(value, what)
    if array.size != 1:
        message = message or "{what} should be one number; got shape {shape}"
        raise CheckFailed(message.format(what=what, shape=array.shape))
    return array.item()


def as_vector(
    value: Any, what: str, size: int, message: str, *, shape: tuple[int, ...] | None = None
) -> NDArray:
    """`size` numbers in any layout, flattened (or given `shape`); else `message`, in which
    ``{shape}`` is the shape found."""
    array = as_array(value, what)
    if array.size != size:
        raise CheckFailed(message.format(shape=array.shape))
    return array.reshape(shape if shape is not None else (size,))


def as_matrix(value: Any, what: str, shape: tuple[int, int], meaning: str) -> NDArray:
    """A matrix of `shape`; its transpose is reported as transposed, any other shape with
    `meaning`, what its rows hold."""
    array = as_array(value, what)
    if array.shape == shape:
        return array
    if array.shape == shape[::-1]:
        raise CheckFailed(f"{what} has shape {array.shape}; expected {shape} — did you transpose?")
    raise CheckFailed(f"{what} has shape {array.shape}; expected {shape}: {meaning}")


def show_poles(poles: Any) -> str:
    """Poles as a message shows them: ``[-1, -2+0.5j, -2-0.5j]``."""
    return (
        "["
        + ", ".join(
            f"{complex(p).real:.3g}" + (f"{complex(p).imag:+.3g}j" if complex(p).imag else "")
            for p in poles
        )
        + "]"
    )


def as_poles(value: Any, what: str, count: int = 4) -> NDArray:
    """`count` finite poles, real or complex."""
    if value is None:
        raise CheckFailed(f"{what} is None — did you forget a `return`?")
    try:
        poles = np.asarray(value, dtype=complex).ravel()
    except Exception:  # an answer's own __array__ or __complex__ may raise anything
        raise CheckFailed(f"{what} cannot be read as a list of numbers") from None
    if poles.size != count:
        raise CheckFailed(f"{what} has {poles.size} poles; expected {count}, one per state")
    if not np.all(np.isfinite(poles)):
        raise CheckFailed(f"{what} contains NaN or infinite values")
    return poles


def as_truth(value: Any, what: str, message: str) -> bool:
    """True or False (or 1 or 0); else `message`, in which ``{value}`` is the number found."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    number = as_number(value, what)
    if number not in (0.0, 1.0):
        raise CheckFailed(message.format(value=number))
    return bool(number)


def raising_as(failure: type[Exception], *readers: Callable) -> tuple[Callable, ...]:
    """`readers` raising `failure` in place of :class:`CheckFailed`, with the same message.

    For a caller with a failure class of its own; for :class:`CheckFailed` itself the readers
    come back as they are.
    """
    if failure is CheckFailed:
        return readers

    def adapted(reader: Callable) -> Callable:
        @functools.wraps(reader)
        def reading(*args: Any, **kwargs: Any) -> Any:
            try:
                return reader(*args, **kwargs)
            except CheckFailed as failed:
                raise failure(str(failed)) from None

        return reading

    return tuple(adapted(reader) for reader in readers)
