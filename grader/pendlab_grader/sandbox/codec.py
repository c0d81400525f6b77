"""The wire format between the grader and the child: JSON, one message per line, validated.

Every JSON object on the wire is a single-key tag, so a student's dict can never be mistaken
for an array or a float:

- ``{"$f": "nan" | "inf" | "-inf"}``: a non-finite float (JSON has none);
- ``{"$c": [re, im]}``: a complex number;
- ``{"$a": [dtype, shape, base64]}``: a numpy array of a whitelisted dtype;
- ``{"$t": [...]}``: a tuple;
- ``{"$d": [[key, value], ...]}``: a dict with string keys;
- ``{"$k": [signature, base64]}``: a short list of floats, float arrays and Params, packed: the
  signature says what each item is (``f``, ``p``, or ``a`` and its shape, as in ``a4;a1,4;f``)
  and the base64 holds all their values as float64 (:func:`encode` packs a list it can);
- ``{"$m": {...}}``: a protocol message (top level only);
- ``{tag: ...}``: a value of a registered class (:func:`register`), its plain data encoded as
  above; :class:`~pendlab.params.Params` is registered, as ``"$p"`` with the list of its
  values in the order of its fields.

Other objects do not cross: a class is known by the class itself, never by its name, so a
student's class called ``Params`` is refused like any other object.

:func:`decode` checks every node and raises
:class:`~pendlab_grader.sandbox.errors.ProtocolError` for anything else: nesting deeper than
:data:`MAX_DEPTH`, a bare NaN or infinity, an unknown tag, an array whose data does not match
its shape or whose dtype is not among the allowed ones. A line longer than :data:`MAX_MESSAGE`
bytes is not read at all.
"""

from __future__ import annotations

import binascii
import contextlib
import dataclasses
import json
import math
import operator
import re
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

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
#: The wire dtype of an array, by the kind of its own dtype.
_WIRE_DTYPE = {"b": "|b1", "i": "<i8", "u": "<i8", "f": "<f8", "c": "<c16"}
#: Each wire dtype, and the same in this machine's byte order, as numpy makes them.
_DTYPES = {name: (np.dtype(name), np.dtype(name).newbyteorder("=")) for name in ARRAY_DTYPES}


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
_OWN_TAGS = frozenset({"$f", "$c", "$a", "$t", "$d", "$k", "$m"})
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
        format's own (``$f``, ``$c``, ``$a``, ``$t``, ``$d``, ``$k``, ``$m``).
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
    if _depth > MAX_DEPTH:
        raise TypeError("the value is nested too deeply")
    kind = type(value)
    # The common cases first, by their exact type: a call back per step of an integrator, or
    # per sample of a controller, carries a state, a gain and a few numbers.
    if kind is float:
        return value if math.isfinite(value) else _encode_float(value)
    if kind is int or kind is str or kind is bool or value is None:
        return value
    if kind is list:
        packed = _pack(value)
        return _encode_items(value, _depth) if packed is None else {"$k": packed}
    if kind is tuple:
        return {"$t": _encode_items(value, _depth)}
    if kind is np.ndarray and kind not in _BY_CLASS:
        return _encode_array(value)
    if kind is np.float64:
        return _encode_float(float(value))
    registered = _BY_CLASS.get(kind)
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
        pairs = []
        for key, item in value.items():
            if type(key) is not str:
                raise TypeError("a dict whose keys are not all strings")
            pairs.append([key, encode(item, _depth + 1)])
        return {"$d": pairs}
    array = np.asarray(value) if isinstance(value, np.ndarray) else _as_numeric_array(value)
    if array is None:
        raise TypeError(f"a {type(value).__name__}, not numbers or an array")
    return _encode_array(array)


#: At most this many items, and values per array, in a packed list.
_PACK_ITEMS = 16
_PACK_VALUES = 64


def _pack(items: list) -> list | None:
    """``[signature, base64]`` of a short list of floats, float64 arrays (of one or two
    dimensions, at most 64 values) and Params; None for any other list. One string for what
    would be a node per item: a call back per step of an integrator carries a state, a number and
    the parameters."""
    if not 0 < len(items) <= _PACK_ITEMS:
        return None
    signature, chunks = [], []
    for item in items:
        kind = type(item)
        if kind is float:
            signature.append("f")
            chunks.append(_F8.pack(item))
        elif kind is np.ndarray and item.dtype.kind == "f" and 0 < item.size <= _PACK_VALUES:
            if item.ndim == 1:
                signature.append(f"a{item.shape[0]}")
            elif item.ndim == 2:
                signature.append(f"a{item.shape[0]},{item.shape[1]}")
            else:
                return None
            chunks.append(item.astype("<f8", copy=False).tobytes())
        elif kind is Params:
            signature.append("p")
            chunks.append(_PARAMS_PACKED.pack(*_PARAMS_VALUES(item)))
        else:
            return None
    data = binascii.b2a_base64(b"".join(chunks), newline=False).decode("ascii")
    return [";".join(signature), data]


def _encode_items(items: list | tuple, depth: int) -> list:
    # Finite floats as they are, without a call each: a state, a gain's row, a parameter set.
    return [
        item if type(item) is float and math.isfinite(item) else encode(item, depth + 1)
        for item in items
    ]


def _encode_array(array: np.ndarray) -> dict:
    wire = _WIRE_DTYPE.get(array.dtype.kind)
    if wire is None:
        raise TypeError(f"an array of {array.dtype}, not of numbers")
    if array.dtype.str != wire:
        array = array.astype(wire)
    data = binascii.b2a_base64(array.tobytes(), newline=False).decode("ascii")  # C order
    return {"$a": [wire, list(array.shape), data]}


def _as_numeric_array(value: Any) -> Any:
    """``np.asarray(value)`` for array-likes (numpy matrices, memoryviews); None otherwise."""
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
            if isinstance(value["$f"], str) and value["$f"] in special:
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
    if _depth > MAX_DEPTH:
        raise ProtocolError("nested too deeply")
    kind = type(value)
    if kind is float:  # the common cases first, by the exact types JSON gives
        if not math.isfinite(value):
            raise ProtocolError("a bare non-finite float")
        return value
    if kind is list:
        return _decode_items(value, _depth)
    if kind is int or kind is str or kind is bool or value is None:
        return value
    if kind is not dict:  # not from JSON: a subclass of a plain type, judged as one
        if isinstance(value, float) and not math.isfinite(value):
            raise ProtocolError("a bare non-finite float")
        if isinstance(value, bool | str | int | float):
            return value
        if isinstance(value, list):
            return _decode_items(value, _depth)
        if not isinstance(value, dict):
            raise ProtocolError("an object that is not a single-key tag")
    if len(value) != 1:
        raise ProtocolError("an object that is not a single-key tag")
    ((tag, body),) = value.items()
    own = _TAGS.get(tag)
    if own is not None:
        return own(body, _depth)
    registered = _BY_TAG.get(tag)
    if registered is not None:
        data = decode(body, _depth + 1)
        try:
            return registered.from_wire(data)
        except (TypeError, ValueError) as error:
            raise ProtocolError(f"an invalid {registered.cls.__name__}: {error}") from None
    raise ProtocolError(f"an unknown tag {tag!r}")


def _decode_tuple(body: Any, depth: int) -> tuple:
    if not isinstance(body, list):
        raise ProtocolError("a malformed tuple")
    return tuple(_decode_items(body, depth))


def _decode_dict(body: Any, depth: int) -> dict:
    if not isinstance(body, list):
        raise ProtocolError("a malformed dict")
    result = {}
    for pair in body:
        if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str)):
            raise ProtocolError("a malformed dict")
        result[pair[0]] = decode(pair[1], depth + 1)
    return result


def _decode_complex(body: Any, depth: int) -> complex:
    if not isinstance(body, list) or len(body) != 2:
        raise ProtocolError("a malformed complex number")
    return complex(_decode_float(body[0]), _decode_float(body[1]))


def _decode_items(items: list, depth: int) -> list:
    # Finite floats as they are, without a call each (a non-finite one is refused by decode).
    return [
        item if type(item) is float and math.isfinite(item) else decode(item, depth + 1)
        for item in items
    ]


_TOKEN = re.compile(r"f|p|a([1-9]\d?)(?:,([1-9]\d?))?")
#: Signatures read lately: what each item is and how many values it takes.
_SIGNATURES: dict[str, list[tuple[str, tuple[int, ...], int]]] = {}


def _signature(text: str) -> list[tuple[str, tuple[int, ...], int]]:
    known = _SIGNATURES.get(text)
    if known is not None:
        return known
    tokens = text.split(";")
    if not 0 < len(tokens) <= _PACK_ITEMS:
        raise ProtocolError("a malformed packed list")
    items = []
    for token in tokens:
        match = _TOKEN.fullmatch(token)
        if match is None:
            raise ProtocolError("a malformed packed list")
        if token == "f":
            items.append(("f", (), 1))
        elif token == "p":
            items.append(("p", (), len(_PARAMS_FIELDS)))
        else:
            shape = tuple(int(n) for n in match.groups() if n is not None)
            if math.prod(shape) > _PACK_VALUES:
                raise ProtocolError("a malformed packed list")
            items.append(("a", shape, math.prod(shape)))
    if len(_SIGNATURES) >= 256:
        _SIGNATURES.clear()
    _SIGNATURES[text] = items
    return items


def _decode_packed(body: Any, depth: int) -> list:
    if not (
        isinstance(body, list)
        and len(body) == 2
        and isinstance(body[0], str)
        and isinstance(body[1], str)
    ):
        raise ProtocolError("a malformed packed list")
    items = _signature(body[0])
    try:
        raw = binascii.a2b_base64(body[1], strict_mode=True)
    except (ValueError, binascii.Error):
        raise ProtocolError("a malformed packed list") from None
    if len(raw) != 8 * sum(count for _, _, count in items):
        raise ProtocolError("a packed list whose data does not match its signature")
    values = np.frombuffer(raw, dtype=_DTYPES["<f8"][0])
    result: list = []
    at = 0
    for kind, shape, count in items:
        if kind == "f":
            result.append(float(values[at]))
        elif kind == "a":
            result.append(values[at : at + count].reshape(shape).astype(_DTYPES["<f8"][1]))
        else:
            try:
                result.append(_params_from_wire(values[at : at + count].tolist()))
            except (TypeError, ValueError) as error:
                raise ProtocolError(f"an invalid Params: {error}") from None
        at += count
    return result


def _decode_array(body: Any, depth: int = 0) -> np.ndarray:
    if not (isinstance(body, list) and len(body) == 3 and isinstance(body[0], str)):
        raise ProtocolError("a malformed array")
    dtype, shape, data = body
    if not (
        dtype in ARRAY_DTYPES
        and isinstance(shape, list)
        and len(shape) <= 8
        and set(map(type, shape)) <= {int}  # no bool, no float
        and min(shape, default=0) >= 0
        and isinstance(data, str)
    ):
        raise ProtocolError("a malformed array")
    try:
        raw = binascii.a2b_base64(data, strict_mode=True)
    except (ValueError, binascii.Error):
        raise ProtocolError("a malformed array") from None
    wire, native = _DTYPES[dtype]
    if len(raw) != math.prod(shape) * wire.itemsize:
        raise ProtocolError("an array whose data does not match its shape")
    # A copy in this machine's byte order: writable, and owning its memory.
    return np.frombuffer(raw, dtype=wire).reshape(shape).astype(native)


#: How each of the format's own tags is decoded (but "$m", which only :func:`loads` accepts).
_TAGS: dict[str, Callable[[Any, int], Any]] = {
    "$a": _decode_array,
    "$t": _decode_tuple,
    "$d": _decode_dict,
    "$f": lambda body, depth: _decode_float({"$f": body}),
    "$c": _decode_complex,
    "$k": _decode_packed,
}


def _reject_constant(name: str) -> Any:
    raise ProtocolError(f"a bare {name} in JSON")


def _not_json(value: Any) -> Any:
    raise TypeError(f"a {type(value).__name__} is not JSON")


# Made once: json.loads and json.dumps with options make a new decoder and encoder per call,
# which costs more than a small message itself. The encoder is json's C encoder where it is
# there (no check for cycles: encode never makes one, and MAX_DEPTH bounds the nesting).
_DECODER = json.JSONDecoder(parse_constant=_reject_constant)
_ENCODER = json.JSONEncoder(allow_nan=False, ensure_ascii=True, separators=(",", ":"))
_C_ENCODER = (
    json.encoder.c_make_encoder(
        None, _not_json, json.encoder.c_encode_basestring_ascii, None, ":", ",", False, False, False
    )
    if json.encoder.c_make_encoder is not None
    else None
)


def loads(line: bytes) -> dict:
    """The message of one line from the wire.

    Raises
    ------
    ProtocolError
        If the line is not JSON, holds a bare NaN or infinity, or is not a protocol message.
    """
    try:
        text = line.decode("utf-8")
        message, end = _DECODER.raw_decode(text)
    except (ValueError, RecursionError):
        raise ProtocolError("a line that is not JSON") from None
    if end != len(text) and text[end:].strip():
        raise ProtocolError("a line that is not JSON")
    if not (type(message) is dict and len(message) == 1 and type(message.get("$m")) is dict):
        raise ProtocolError("a JSON value that is not a protocol message")
    return message["$m"]


def dumps(message: dict) -> bytes:
    """One line for the wire holding `message` (whose values :func:`encode` made)."""
    if _C_ENCODER is not None:
        return "".join(_C_ENCODER({"$m": message}, 0)).encode() + b"\n"
    return _ENCODER.encode({"$m": message}).encode() + b"\n"


# --- pendlab's own classes ---------------------------------------------------------------------

_PARAMS_FIELDS = tuple(field.name for field in dataclasses.fields(Params))
_PARAMS_PACKED = struct.Struct(f"<{len(_PARAMS_FIELDS)}d")
_F8 = struct.Struct("<d")


_PARAMS_VALUES = operator.attrgetter(*_PARAMS_FIELDS)


def _params_to_wire(p: Params) -> list[float]:
    # The values in the order of the fields: both ends of the wire run this module.
    return list(_PARAMS_VALUES(p))


#: Params made from the wire, by their values: a call back per step of an integrator carries
#: the same parameters each time, and Params are frozen.
_PARAMS_MADE: dict[tuple, Params] = {}


def _params_from_wire(data: Any) -> Params:
    # Params checks each value itself: a real, finite number within its range.
    if not isinstance(data, list) or len(data) != len(_PARAMS_FIELDS):
        raise ValueError(f"not a list of {', '.join(_PARAMS_FIELDS)}")
    # By value alone where every value is a float, the wire's own; else by type and value, so
    # that True, 1 and 1.0 are told apart.
    key = tuple(data) if set(map(type, data)) == {float} else (*map(type, data), *data)
    with contextlib.suppress(KeyError, TypeError):
        return _PARAMS_MADE[key]
    made = Params(**dict(zip(_PARAMS_FIELDS, data, strict=True)))
    with contextlib.suppress(TypeError):  # unhashable values never make a Params anyway
        if len(_PARAMS_MADE) >= 256:
            _PARAMS_MADE.clear()
        _PARAMS_MADE[key] = made
    return made


register(Params, "$p", _params_to_wire, _params_from_wire)
