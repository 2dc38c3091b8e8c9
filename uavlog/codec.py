"""Lossless JSON encoding of the values a ``Run`` holds (arrays, floats, tuples, dataclasses).

The archive stores every message as JSON (see ``docs/recording.md``). Plain JSON values
stay plain: ``None``, ``bool``, ``int``, ``str``, finite ``float`` (written with
``repr``, which round-trips every float64 exactly), ``list`` and ``dict`` with string
keys. Everything else becomes a small tagged object so that decoding gives back the
same types and the same bits:

========================  =================================================================
value                     JSON
========================  =================================================================
``numpy.ndarray``         ``{"dtype": "float64", "shape": [m, 2], "data": "<base64>"}``
                          (``data``: the C-order little-endian bytes)
non-finite ``float``      ``{"$float": "nan" | "inf" | "-inf"}``, or ``"0x<16 hex>"`` for a
                          NaN with a non-default bit pattern
numpy scalar              ``{"$scalar": <array object of shape []>}``
``tuple``                 ``{"$tuple": [...]}``
tuple of arrays, all of   ``{"$arrays": {"dtype": "float64", "shapes": [[3, 2], [2, 2]], "data": "<base64>"}}``
one dtype (format 6)      (``data``: the arrays' C-order little-endian bytes, one after another)
a run's sample points     ``{"$samples": k}``: a verdict's ``points``, the ``k``-th ``/samples`` set of its
(format 6)                run; the run's reader resolves it (:func:`decode_dataclass`), :func:`decode` refuses it
``bytes``                 ``{"$bytes": "<base64>"}``
dataclass instance        ``{"$dataclass": "planners.bezier.Trajectory", "fields": {...}}``
                          (the ``init`` fields only; the rest is derived by the class)
other ``dict``            ``{"$dict": [[key, value], ...]}`` — used when a key is not a
                          string, starts with ``$``, or the key set is exactly
                          ``{"dtype", "shape", "data"}``
========================  =================================================================

Decoding a dataclass imports its class, but only from trusted modules (``planners.*``
by default, see :func:`trust_module`): an archive never makes the reader import
arbitrary code. A class that moved keeps reading under its old path
(:data:`MOVED_CLASSES`).
"""

from __future__ import annotations

import base64
import contextlib
import contextvars
from binascii import b2a_base64
import dataclasses
import importlib
import math
import struct
import sys
from typing import Any

import numpy as np

__all__ = ["CodecError", "encode", "encode_dataclass", "shared_values", "decode", "decode_dataclass", "encode_array",
           "decode_array", "trust_module", "ARRAY_KEYS", "MOVED_CLASSES", "strict_json", "SAMPLES_TAG", "IdentityMemo"]

ARRAY_KEYS = frozenset(("dtype", "shape", "data"))
_CANONICAL_NAN = struct.pack("<d", float("nan"))
_TRUSTED: set[str] = {"planners"}
#: dtypes an array may have in the archive: fixed-size numbers and booleans.
_DTYPE_KINDS = "biuf"


class CodecError(ValueError):
    """A value cannot be encoded, or a JSON value does not decode to one."""


def trust_module(prefix: str) -> None:
    """Allow :func:`decode` to import dataclasses from modules named ``prefix`` or ``prefix.*``."""
    _TRUSTED.add(prefix)


def _trusted(module: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in _TRUSTED)


# ----------------------------------------------------------------------------- arrays
#: dtype -> (name, whether its bytes are already little-endian), filled on first use (dtype.name is slow)
_DTYPE_NAME: dict[np.dtype, tuple[str, bool]] = {}
_LITTLE_HOST = sys.byteorder == "little"


def _dtype_info(dt: np.dtype) -> tuple[str, bool]:
    info = _DTYPE_NAME.get(dt)
    if info is None:
        if dt.kind not in _DTYPE_KINDS or dt.fields is not None:
            raise CodecError(f"cannot archive an array of dtype {dt} (numbers and booleans only)")
        info = _DTYPE_NAME[dt] = (dt.name, dt.byteorder in "<|=" and _LITTLE_HOST)
    return info


def _le_bytes(a: np.ndarray, little: bool) -> bytes:
    """The C-order little-endian bytes of ``a``."""
    if not little:
        a = a.astype(a.dtype.newbyteorder("<"))
    return a.tobytes()  # C order, whatever the array's layout


def _b64(raw: bytes) -> str:
    return b2a_base64(raw, newline=False).decode("ascii")


def encode_array(a: np.ndarray) -> dict[str, Any]:
    """``{"dtype", "shape", "data"}`` of a numeric/boolean array (little-endian, C order)."""
    a = np.asarray(a)
    name, little = _dtype_info(a.dtype)
    return {"dtype": name, "shape": list(a.shape), "data": _b64(_le_bytes(a, little))}


def _encode_arrays(items: tuple) -> dict[str, Any]:
    """``{"$arrays": {"dtype", "shapes", "data"}}`` of a non-empty tuple of arrays of one dtype (format 6)."""
    name, little = _dtype_info(items[0].dtype)
    return {"$arrays": {"dtype": name, "shapes": [list(a.shape) for a in items],
                        "data": _b64(b"".join([_le_bytes(a, little) for a in items]))}}


def _packable(items: tuple) -> bool:
    if not items:
        return False
    dt = None
    for a in items:
        if type(a) is not np.ndarray:
            return False
        if dt is None:
            dt = a.dtype
        elif a.dtype != dt:
            return False
    return True


def _array_of(dtype: Any, data: Any) -> tuple[np.dtype, bytes]:
    """The dtype and the raw bytes of an array's dtype name and base64 data."""
    try:
        dt = np.dtype(dtype)
        raw = base64.b64decode(data, validate=True)
    except (TypeError, ValueError) as exc:
        raise CodecError(f"malformed array object: {exc}") from None
    if dt.kind not in _DTYPE_KINDS:
        raise CodecError(f"array dtype {dt} is not allowed in an archive")
    return dt, raw


def _shape(shape: Any) -> tuple[int, ...]:
    if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
        raise CodecError(f"malformed array shape {_short(shape)}")
    return tuple(shape)


def decode_array(obj: Any) -> np.ndarray:
    """The (read-only) array of an ``{"dtype", "shape", "data"}`` object."""
    if not isinstance(obj, dict) or set(obj) != ARRAY_KEYS:
        raise CodecError(f"expected an array object with keys dtype/shape/data, got {_short(obj)}")
    try:
        shape = tuple(int(n) for n in obj["shape"])
    except (TypeError, ValueError) as exc:
        raise CodecError(f"malformed array object: {exc}") from None
    dt, raw = _array_of(obj["dtype"], obj["data"])
    n = math.prod(shape)
    if len(raw) != n * dt.itemsize:
        raise CodecError(f"array of shape {list(shape)} and dtype {dt} needs {n * dt.itemsize} bytes, has {len(raw)}")
    arr = np.frombuffer(raw, dtype=dt.newbyteorder("<")).reshape(shape)
    if not _LITTLE_HOST:  # pragma: no cover - big-endian hosts
        arr = arr.astype(dt)
        arr.setflags(write=False)
    return arr


def _decode_arrays(v: Any) -> tuple[np.ndarray, ...]:
    """The tuple of (read-only) arrays of a ``$arrays`` value."""
    if not isinstance(v, dict) or set(v) != {"dtype", "shapes", "data"} or not isinstance(v["shapes"], list) \
            or not v["shapes"]:
        raise CodecError(f"$arrays needs an object with dtype, a non-empty list of shapes, and data, got {_short(v)}")
    shapes = [_shape(s) for s in v["shapes"]]
    dt, raw = _array_of(v["dtype"], v["data"])
    sizes = [math.prod(s) for s in shapes]
    if len(raw) != sum(sizes) * dt.itemsize:
        raise CodecError(f"$arrays of shapes {v['shapes']} and dtype {dt} need {sum(sizes) * dt.itemsize} bytes, "
                         f"have {len(raw)}")
    flat = np.frombuffer(raw, dtype=dt.newbyteorder("<"))
    out = []
    at = 0
    for shape, n in zip(shapes, sizes):
        a = flat[at:at + n].reshape(shape)
        if not _LITTLE_HOST:  # pragma: no cover - big-endian hosts
            a = a.astype(dt)
            a.setflags(write=False)
        out.append(a)
        at += n
    return tuple(out)


# ----------------------------------------------------------------------------- floats
def _encode_float(x: float) -> Any:
    if math.isfinite(x):
        return x
    if math.isinf(x):
        return {"$float": "inf" if x > 0 else "-inf"}
    bits = struct.pack("<d", x)
    return {"$float": "nan" if bits == _CANONICAL_NAN else "0x" + bits[::-1].hex()}


def _decode_float(s: Any) -> float:
    if s == "nan":
        return float("nan")
    if s == "inf":
        return float("inf")
    if s == "-inf":
        return float("-inf")
    if isinstance(s, str) and s.startswith("0x") and len(s) == 18:
        return struct.unpack("<d", bytes.fromhex(s[2:])[::-1])[0]
    raise CodecError(f"bad $float value {s!r}")


# ----------------------------------------------------------------------------- generic
#: The tag of a reference to one of a run's sample sets (format 6, ``/samples``).
SAMPLES_TAG = "$samples"
_FIELDS: dict[type, tuple[str, tuple[str, ...]]] = {}  # dataclass -> (its archived name, its init fields)


def _dataclass_info(cls: type) -> tuple[str, tuple[str, ...]]:
    info = _FIELDS.get(cls)
    if info is None:
        info = _FIELDS[cls] = (f"{cls.__module__}.{cls.__qualname__}",
                               tuple(f.name for f in dataclasses.fields(cls) if f.init))
    return info


class IdentityMemo:
    """Values remembered per *object* (by identity, the object kept alive with its value, so that its id
    cannot be reused meanwhile): what a run's encoding computes once for an object its approaches share."""

    __slots__ = ("_by_id",)

    def __init__(self) -> None:
        self._by_id: dict[int, tuple[Any, Any]] = {}

    def get(self, obj: Any) -> Any:
        """The value kept for ``obj`` itself, or ``None``."""
        hit = self._by_id.get(id(obj))
        return hit[1] if hit is not None and hit[0] is obj else None

    def keep(self, obj: Any, value: Any) -> Any:
        """Remember ``value`` (not ``None``) for ``obj``; returns ``value``."""
        self._by_id[id(obj)] = (obj, value)
        return value


#: Within :func:`shared_values`: the JSON forms of the tuples and dataclass instances encoded
_MEMO: contextvars.ContextVar[IdentityMemo | None] = contextvars.ContextVar("uavlog_codec_memo", default=None)


@contextlib.contextmanager
def shared_values():
    """Within the block, :func:`encode` encodes each tuple and dataclass *object* once and hands out the same
    JSON form for it again (the objects must not change meanwhile): a run's approaches share their curves'
    verdicts, metrics and pieces as objects. The output is the same as without it. Per thread (a context var)."""
    token = _MEMO.set(IdentityMemo())
    try:
        yield
    finally:
        _MEMO.reset(token)


def encode_dataclass(value: Any, replace: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``$dataclass`` object of a dataclass instance; ``replace`` gives some fields' JSON forms ready-made
    (those fields are not encoded: a verdict's ``points`` as a ``$samples`` reference, say)."""
    memo = None if replace else _MEMO.get()
    if memo is not None:
        hit = memo.get(value)
        if hit is not None:
            return hit
    name, names = _dataclass_info(type(value))
    if replace is None:
        lazy = _LAZY_PIECES.get(type(value))
        if lazy is None:
            lazy = _LAZY_PIECES[type(value)] = hasattr(type(value), "_unmade_pieces")
        if lazy:
            replace = _unmade_pieces(value)
    if replace:
        fields = {n: replace[n] if n in replace else encode(getattr(value, n)) for n in names}
    else:
        fields = {n: encode(getattr(value, n)) for n in names}
    out = {"$dataclass": name, "fields": fields}
    if memo is not None:
        memo.keep(value, out)
    return out


#: dataclass -> whether its records may not have made their ``pieces`` yet (those of
#: :class:`planners.bezier._LazyPieces`, found by its method: the codec imports no planners)
_LAZY_PIECES: dict[type, bool] = {}


def _unmade_pieces(value: Any) -> dict[str, Any] | None:
    """``{"pieces": <its $arrays form>}`` of a record that has not made its pieces, from its
    construction's packed values (:meth:`planners.bezier._Built.packed`) without making them: the
    form :func:`_encode_arrays` gives the pieces, one per construction in :func:`shared_values`."""
    built = value._unmade_pieces()
    if built is None:
        return None
    memo = _MEMO.get()
    out = memo.get(built) if memo is not None else None
    if out is None:
        shapes, flat = built.packed()
        name, little = _dtype_info(flat.dtype)
        out = {"$arrays": {"dtype": name, "shapes": shapes, "data": _b64(_le_bytes(flat, little))}}
        if memo is not None:
            memo.keep(built, out)
    return {"pieces": out}


def _same(v: Any) -> Any:
    return v


def _encode_list(v: list) -> list:
    return [encode(x) for x in v]


def _encode_tuple(v: tuple) -> dict[str, Any]:
    memo = _MEMO.get()
    if memo is not None:
        hit = memo.get(v)
        if hit is not None:
            return hit
    out = _encode_arrays(v) if _packable(v) else {"$tuple": [encode(x) for x in v]}
    if memo is not None:
        memo.keep(v, out)
    return out


def _encode_dict(value: dict) -> dict[str, Any]:
    keys = list(value)
    plain = all(type(k) is str and not k.startswith("$") for k in keys) and set(keys) != ARRAY_KEYS
    if plain:
        return {k: encode(v) for k, v in value.items()}
    return {"$dict": [[encode(k), encode(v)] for k, v in value.items()]}


def _encode_bytes(v: bytes) -> dict[str, Any]:
    return {"$bytes": base64.b64encode(v).decode("ascii")}


def _encode_scalar(v: np.generic) -> dict[str, Any]:
    return {"$scalar": encode_array(np.asarray(v))}


#: exact type -> its encoder (dataclasses and numpy scalar types are added as they are met)
_ENCODERS: dict[type, Any] = {type(None): _same, bool: _same, str: _same, int: _same, float: _encode_float,
                              list: _encode_list, tuple: _encode_tuple, dict: _encode_dict, bytes: _encode_bytes,
                              np.ndarray: encode_array}


def encode(value: Any) -> Any:
    """The JSON-ready form of ``value`` (see the module docstring); raises :class:`CodecError`."""
    enc = _ENCODERS.get(type(value))
    if enc is not None:
        return enc(value)
    return _encode_other(value)


def _encode_other(value: Any) -> Any:
    """Types without an exact-type encoder: subclasses and first sightings (cached where the type decides)."""
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, np.generic):
        _ENCODERS[type(value)] = _encode_scalar
        return _encode_scalar(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        _ENCODERS[type(value)] = encode_dataclass
        return encode_dataclass(value)
    raise CodecError(f"cannot archive a value of type {type(value).__module__}.{type(value).__qualname__}")


def decode(obj: Any) -> Any:
    """The value :func:`encode` was given; raises :class:`CodecError` on malformed input.

    A ``$samples`` reference (format 6) is an error here: only a verdict's ``points`` refer to one
    of a run's sample sets, and the run's reader resolves it (:func:`decode_dataclass` with
    ``replace``).
    """
    if obj is None or isinstance(obj, (bool, str, int, float)):
        return obj
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    if not isinstance(obj, dict):
        raise CodecError(f"unexpected JSON value {_short(obj)}")
    if len(obj) == 3 and "data" in obj and "dtype" in obj and "shape" in obj:
        return decode_array(obj)
    if len(obj) == 1:
        (tag,) = obj
        v = obj[tag]
        if tag == "$arrays":
            return _decode_arrays(v)
        if tag == SAMPLES_TAG:
            raise CodecError(f"a {SAMPLES_TAG} reference ({_short(v)}) where none may be: only a verdict's points "
                             "refer to one of its run's sample sets")
        if tag == "$float":
            return _decode_float(v)
        if tag == "$tuple":
            if not isinstance(v, list):
                raise CodecError("$tuple needs a list")
            return tuple(decode(x) for x in v)
        if tag == "$scalar":
            arr = decode_array(v)
            if arr.shape != ():
                raise CodecError("$scalar needs a 0-d array")
            return arr[()]
        if tag == "$dict":
            if not isinstance(v, list) or not all(isinstance(p, list) and len(p) == 2 for p in v):
                raise CodecError("$dict needs a list of [key, value] pairs")
            return {_hashable(decode(k)): decode(x) for k, x in v}
        if tag == "$bytes":
            return base64.b64decode(v, validate=True)
    if len(obj) == 2 and "$dataclass" in obj and "fields" in obj:
        return _decode_dataclass(obj["$dataclass"], obj["fields"])
    if any(k.startswith("$") for k in obj):
        raise CodecError(f"unknown tagged value with keys {sorted(obj)}")
    return {k: decode(v) for k, v in obj.items()}


def decode_dataclass(obj: Any, replace: dict[str, Any] | None = None) -> Any:
    """The dataclass instance of a ``$dataclass`` object; ``replace`` gives some fields' values ready-made
    (their JSON is not decoded: a verdict's ``points``, resolved from its ``$samples`` reference)."""
    if not (isinstance(obj, dict) and set(obj) == {"$dataclass", "fields"}):
        raise CodecError(f"expected a $dataclass object, got {_short(obj)}")
    return _decode_dataclass(obj["$dataclass"], obj["fields"], replace)


def _hashable(k: Any) -> Any:
    if isinstance(k, (list, dict, np.ndarray)):
        raise CodecError(f"dict key {_short(k)} is not hashable")
    return k


#: Dataclasses that moved, by the path older archives name them with -> their path now.
MOVED_CLASSES: dict[str, str] = {
    "planners.smoothing.AdaptiveStep": "planners.bezier.AdaptiveStep",
}


def resolve_class(name: str) -> type:
    """The class named ``module.Qualname``, imported only from a trusted module (a path
    listed in :data:`MOVED_CLASSES` resolves to where the class lives now)."""
    if not isinstance(name, str) or "." not in name:
        raise CodecError(f"bad dataclass name {name!r}")
    name = MOVED_CLASSES.get(name, name)
    module, _, qual = name.rpartition(".")
    if not _trusted(module):
        raise CodecError(f"refusing to import {name!r}: module {module!r} is not trusted (see uavlog.codec.trust_module)")
    try:
        cls: Any = importlib.import_module(module)
        for part in qual.split("."):
            cls = getattr(cls, part)
    except (ImportError, AttributeError) as exc:
        raise CodecError(f"cannot find class {name!r}: {exc}") from None
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise CodecError(f"{name!r} is not a dataclass")
    return cls


def _decode_dataclass(name: Any, fields: Any, replace: dict[str, Any] | None = None) -> Any:
    cls = resolve_class(name)
    if not isinstance(fields, dict):
        raise CodecError(f"{name}: fields must be an object")
    known = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = set(fields) - known
    if unknown:
        raise CodecError(
            f"{name} has no field(s) {sorted(unknown)}: the archive was written by another version of {cls.__module__}"
        )
    if replace:
        kwargs = {k: replace[k] if k in replace else decode(v) for k, v in fields.items()}
    else:
        kwargs = {k: decode(v) for k, v in fields.items()}
    try:
        return cls(**kwargs)
    except Exception as exc:
        raise CodecError(f"cannot rebuild {name}: {type(exc).__name__}: {exc}") from None


def _short(obj: Any) -> str:
    s = repr(obj)
    return s if len(s) <= 80 else s[:77] + "..."


def strict_json(obj: Any) -> Any:
    """``obj`` (JSON-ready) with every non-finite float replaced by ``None``: strict JSON has no NaN."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    return obj
