"""The wire format between the grader and the child: JSON, one message per line, validated.

Every JSON object on the wire is a single-key tag, so a student's dict can never be mistaken
for an array or a float:

- ``{"$f": "nan" | "inf" | "-inf"}``: a non-finite float (JSON has none);
- ``{"$c": [re, im]}``: a complex number;
- ``{"$a": [dtype, shape, base64]}``: a numpy array of a whitelisted dtype;
- ``{"$t": [...]}``: a tuple;
- ``{"$d": [[key, value], ...]}``: a dict with string keys;
- ``{"$m": {...}}``: a protocol message (top level only);
- ``{tag: ...}``: a value of a registered class (:func:`register`), its plain data encoded as
  above; :class:`~pendlab.params.Params` is registered, as ``"$p"``.

Other objects do not cross: a class is known by the class itself, never by its name, so a
student's class called ``Params`` is refused like any other object.

:func:`decode` checks every node and raises
:class:`~pendlab_grader.sandbox.errors.ProtocolError` for anything else: nesting deeper than
:data:`MAX_DEPTH`, a bare NaN or infinity, an unknown tag, an array whose data does not match
its shape or whose dtype is not among the allowed ones. A line longer than :data:`MAX_MESSAGE`
bytes is not read at all.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re
from collections.abc import Callable
from typing import Any

from pendlab.params import Params

from .errors import ProtocolError

__all__ = [
    "ARRAY_DTYPES",
    "MAX_DEPTH",
    "MAX_MESSAGE",
    "MAX_OUTPUT",
    "decode",
    "dumps",
    "encode",
    "loads",
    "register",
]

#: The longest line, in bytes, the parent reads from the child.
MAX_MESSAGE = 64 * 1024 * 1024
#: How deeply lists, tuples and dicts may nest.
MAX_DEPTH = 32
#: At most this many characters of text (a stream, an error message) per output.
MAX_OUTPUT = 20_000
#: The dtypes an array may have on the wire.
ARRAY_DTYPES = frozenset({"<f8", "<c16", "<i8", "|b1"})


# --- registered classes ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Registered:
    cls: type
    tag: str
    to_wire: Callable[[Any], Any]
    from_wire: Callable[[Any], Any]


_BY_CLASS: dict[type, _Registered] = {}
_BY_TAG: dict[str, _Registered] = {}
#: The format's own tags, and the types it carries without a registration.
_OWN_TAGS = frozenset({"$f", "$c", "$a", "$t", "$d", "$m"})
_OWN_TYPES = (type(None), bool, int, float, complex, str, list, tuple, dict)


def register(
    cls: type, tag: str, to_wire: Callable[[Any], Any], from_wire: Callable[[Any], Any]
) -> None:
    """Let the values of `cls` cross the wire as ``{tag: <plain data>}``.

    Parameters
    ----------
    cls : type
        The class. Only its own instances are encoded this way: not a subclass's, and never an
        object of another class that merely has the same name.
    tag : str
        The wire tag: ``$`` and a letter, then letters, digits or underscores; not one of the
        format's own (``$f``, ``$c``, ``$a``, ``$t``, ``$d``, ``$m``).
    to_wire : callable
        Turns a value into plain data, which :func:`encode` then encodes.
    from_wire : callable
        Makes the value again from that plain data as :func:`decode` returns it. A
        ``TypeError`` or ``ValueError`` it raises is reported as a
        :class:`~pendlab_grader.sandbox.errors.ProtocolError`.

    Raises
    ------
    ValueError
        If the tag is malformed or one of the format's own, if `cls` is a type the format
        carries itself, or if the tag or the class is registered already for another.
    """
    if not isinstance(tag, str) or not re.fullmatch(r"\$[A-Za-z]\w*", tag) or tag in _OWN_TAGS:
        raise ValueError(
            f"a wire tag is '$' and a letter, then letters, digits or underscores, and not one "
            f"of {sorted(_OWN_TAGS)}; got {tag!r}"
        )
    if not isinstance(cls, type) or cls in _OWN_TYPES:
        raise ValueError(f"{cls!r} is not a class the wire format could register")
    entry = _Registered(cls, tag, to_wire, from_wire)
    for known in (_BY_CLASS.get(cls), _BY_TAG.get(tag)):
        if known is not None and (known.cls, known.tag) != (cls, tag):
            raise ValueError(
                f"cannot register {cls.__qualname__} as {tag!r}: {known.cls.__qualname__} is "
                f"registered as {known.tag!r}"
            )
    _BY_CLASS[cls] = entry
    _BY_TAG[tag] = entry


# --- encoding and decoding ---------------------------------------------------------------------


def _encode_float(value: float) -> Any:
    if math.isfinite(value):
        return value
    return {"$f": "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")}


def encode(value: Any, _depth: int = 0) -> Any:
    """Encode plain data as JSON-ready objects; raise :class:`TypeError` for anything else."""
    import numpy as np

    if _depth > MAX_DEPTH:
        raise TypeError("the value is nested too deeply")
    registered = _BY_CLASS.get(type(value))
    if registered is not None:
        return {registered.tag: encode(registered.to_wire(value), _depth + 1)}
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _encode_float(float(value))
    if isinstance(value, complex | np.complexfloating):
        value = complex(value)
        return {"$c": [_encode_float(value.real), _encode_float(value.imag)]}
    if isinstance(value, list):
        return [encode(item, _depth + 1) for item in value]
    if isinstance(value, tuple):
        return {"$t": [encode(item, _depth + 1) for item in value]}
    if isinstance(value, dict):
        if not all(isinstance(key, str) for key in value):
            raise TypeError("a dict whose keys are not all strings")
        return {"$d": [[key, encode(item, _depth + 1)] for key, item in value.items()]}
    array = np.asarray(value) if isinstance(value, np.ndarray) else _as_numeric_array(value)
    if array is None:
        raise TypeError(f"a {type(value).__name__}, not numbers or an array")
    if array.dtype.kind == "b":
        array = array.astype("|b1")
    elif array.dtype.kind in "iu":
        array = array.astype("<i8")
    elif array.dtype.kind == "f":
        array = array.astype("<f8")
    elif array.dtype.kind == "c":
        array = array.astype("<c16")
    else:
        raise TypeError(f"an array of {array.dtype}, not of numbers")
    data = base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")
    return {"$a": [array.dtype.str, list(array.shape), data]}


def _as_numeric_array(value: Any) -> Any:
    """``np.asarray(value)`` for array-likes (numpy matrices, memoryviews); None otherwise."""
    import numpy as np

    if not hasattr(value, "__array__") and not isinstance(value, memoryview):
        return None
    try:
        array = np.asarray(value)
    except Exception:
        return None
    return array if array.dtype.kind in "biufc" else None


def _decode_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        if isinstance(value, dict) and set(value) == {"$f"}:
            special = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
            if value["$f"] in special:
                return special[value["$f"]]
        raise ProtocolError("a malformed float")
    return float(value)


def decode(value: Any, _depth: int = 0) -> Any:
    """Decode what :func:`encode` produced, validating every node.

    Raises
    ------
    ProtocolError
        For anything :func:`encode` does not produce, or a registered class refuses.
    """
    import numpy as np

    if _depth > MAX_DEPTH:
        raise ProtocolError("nested too deeply")
    if value is None or isinstance(value, bool | str | int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise ProtocolError("a bare non-finite float")
        return value
    if isinstance(value, list):
        return [decode(item, _depth + 1) for item in value]
    if not isinstance(value, dict) or len(value) != 1:
        raise ProtocolError("an object that is not a single-key tag")
    ((tag, body),) = value.items()
    if tag == "$f":
        return _decode_float(value)
    if tag == "$c":
        if not isinstance(body, list) or len(body) != 2:
            raise ProtocolError("a malformed complex number")
        return complex(_decode_float(body[0]), _decode_float(body[1]))
    if tag == "$t":
        if not isinstance(body, list):
            raise ProtocolError("a malformed tuple")
        return tuple(decode(item, _depth + 1) for item in body)
    if tag == "$d":
        if not isinstance(body, list) or not all(
            isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) for pair in body
        ):
            raise ProtocolError("a malformed dict")
        return {key: decode(item, _depth + 1) for key, item in body}
    if tag == "$a":
        if not (isinstance(body, list) and len(body) == 3 and body[0] in ARRAY_DTYPES):
            raise ProtocolError("a malformed array")
        dtype, shape, data = body
        if not (
            isinstance(shape, list)
            and len(shape) <= 8
            and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
            and isinstance(data, str)
        ):
            raise ProtocolError("a malformed array")
        try:
            raw = base64.b64decode(data, validate=True)
        except ValueError:
            raise ProtocolError("a malformed array") from None
        dt = np.dtype(dtype)
        if len(raw) != math.prod(shape) * dt.itemsize:
            raise ProtocolError("an array whose data does not match its shape")
        return np.frombuffer(raw, dtype=dt).reshape(shape).astype(dt.newbyteorder("="))
    registered = _BY_TAG.get(tag)
    if registered is not None:
        data = decode(body, _depth + 1)
        try:
            return registered.from_wire(data)
        except (TypeError, ValueError) as error:
            raise ProtocolError(f"an invalid {registered.cls.__name__}: {error}") from None
    raise ProtocolError(f"an unknown tag {tag!r}")


def _reject_constant(name: str) -> Any:
    raise ProtocolError(f"a bare {name} in JSON")


def loads(line: bytes) -> dict:
    """The message of one line from the wire.

    Raises
    ------
    ProtocolError
        If the line is not JSON, holds a bare NaN or infinity, or is not a protocol message.
    """
    try:
        message = json.loads(line, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise ProtocolError("a line that is not JSON") from None
    if not (
        isinstance(message, dict) and set(message) == {"$m"} and isinstance(message["$m"], dict)
    ):
        raise ProtocolError("a JSON value that is not a protocol message")
    return message["$m"]


def dumps(message: dict) -> bytes:
    """One line for the wire holding `message` (whose values :func:`encode` made)."""
    return json.dumps({"$m": message}, allow_nan=False, ensure_ascii=True).encode() + b"\n"


# --- pendlab's own classes ---------------------------------------------------------------------

_PARAMS_FIELDS = tuple(field.name for field in dataclasses.fields(Params))


def _params_to_wire(p: Params) -> dict[str, float]:
    return {name: getattr(p, name) for name in _PARAMS_FIELDS}


def _params_from_wire(data: Any) -> Params:
    # Params checks each value itself: a real, finite number within its range.
    if not isinstance(data, dict) or set(data) != set(_PARAMS_FIELDS):
        raise ValueError(f"not a dict of exactly {', '.join(_PARAMS_FIELDS)}")
    return Params(**data)


register(Params, "$p", _params_to_wire, _params_from_wire)
