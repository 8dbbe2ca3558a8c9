"""Serialized FMU states that cannot run code: tagged JSON with a header and a checksum.

``fmi2DeSerializeFMUstate`` receives bytes from the host. Unpickling them
would run whatever a crafted blob contains, so the state is written as JSON
holding only numbers, strings, lists, dictionaries and tagged numpy arrays
and scalars (their exact bytes, so a restore continues bit for bit), behind
a header:

    b"CASTOR-FMU-STATE" | format version (2 bytes, big-endian) | sha256 of the payload | payload

:func:`decode` refuses, with a clear :class:`StateError`, a blob that is
truncated, corrupted, from another model or another version of this one,
or that holds anything but the whitelisted types.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

from .errors import CastorError
from .inputs import PiecewiseInputs

__all__ = ["StateError", "encode", "decode", "FORMAT_VERSION", "MAGIC"]

MAGIC = b"CASTOR-FMU-STATE"
FORMAT_VERSION = 1
_HEADER = len(MAGIC) + 2 + 32
_DTYPES = {"float64", "int64", "bool"}
_SCALARS = {"float64": np.float64, "int64": np.int64, "bool": np.bool_}


class StateError(CastorError, ValueError):
    """A serialized FMU state is not one this FMU wrote."""


def _float(x: float) -> Any:
    return x if math.isfinite(x) else {"__float__": repr(x)}


def _pack(value: Any) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.ndarray):
        if str(value.dtype) not in _DTYPES:
            raise TypeError(f"array of dtype {value.dtype} in an FMU state")
        data = np.ascontiguousarray(value)
        return {"__ndarray__": base64.b64encode(data.tobytes()).decode("ascii"), "dtype": str(value.dtype),
                "shape": list(value.shape)}
    if isinstance(value, np.generic):
        name = str(value.dtype)
        if name not in _SCALARS:
            raise TypeError(f"numpy scalar of dtype {name} in an FMU state")
        return {"__npscalar__": name, "value": _pack(value.item())}
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, tuple):
        return {"__tuple__": [_pack(v) for v in value]}
    if isinstance(value, list):
        return [_pack(v) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError("dictionary with non-string keys in an FMU state")
        return {"__dict__": {k: _pack(v) for k, v in value.items()}}
    if isinstance(value, PiecewiseInputs):
        return {"__piecewise__": [_pack(float(getattr(value, f.name))) for f in dataclasses.fields(value)]}
    raise TypeError(f"{type(value).__name__} in an FMU state")


def _unpack(value: Any) -> Any:
    if value is None or isinstance(value, (bool, str, int, float)):
        return value
    if isinstance(value, list):
        return [_unpack(v) for v in value]
    if not isinstance(value, dict) or len(value) not in (1, 2, 3):
        raise StateError(f"the state holds an unexpected {type(value).__name__}")
    if "__float__" in value:
        text = value["__float__"]
        if text not in ("nan", "inf", "-inf"):
            raise StateError(f"the state holds the float {text!r}")
        return float(text)
    if "__ndarray__" in value:
        dtype, shape = value.get("dtype"), value.get("shape")
        if dtype not in _DTYPES or not isinstance(shape, list) or not all(isinstance(n, int) and n >= 0
                                                                           for n in shape):
            raise StateError("the state holds a malformed array")
        raw = base64.b64decode(value["__ndarray__"].encode("ascii"), validate=True)
        if len(raw) != int(np.prod(shape)) * np.dtype(dtype).itemsize:
            raise StateError("the state holds an array whose size does not match its shape")
        return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
    if "__npscalar__" in value:
        name = value["__npscalar__"]
        if name not in _SCALARS:
            raise StateError(f"the state holds a numpy scalar of dtype {name!r}")
        return _SCALARS[name](_unpack(value["value"]))
    if "__tuple__" in value:
        return tuple(_unpack(v) for v in value["__tuple__"])
    if "__dict__" in value:
        inner = value["__dict__"]
        if not isinstance(inner, dict):
            raise StateError("the state holds a malformed dictionary")
        return {str(k): _unpack(v) for k, v in inner.items()}
    if "__piecewise__" in value:
        fields = [_unpack(v) for v in value["__piecewise__"]]
        if len(fields) != len(dataclasses.fields(PiecewiseInputs)) or not all(isinstance(x, float) for x in fields):
            raise StateError("the state holds malformed inputs")
        return PiecewiseInputs(*fields)
    raise StateError(f"the state holds an unknown tag {sorted(value)}")


def encode(state: dict, model: str, model_version: str) -> bytes:
    """Bytes of ``state`` (a dictionary of whitelisted types) for ``model`` at ``model_version``."""
    payload = json.dumps({"model": model, "version": model_version, "state": _pack(state)},
                         separators=(",", ":")).encode("utf-8")
    return MAGIC + FORMAT_VERSION.to_bytes(2, "big") + hashlib.sha256(payload).digest() + payload


def decode(data: bytes, model: str, model_version: str) -> dict:
    """The state of :func:`encode`; raises StateError for any other bytes."""
    data = bytes(data)
    if len(data) < _HEADER or not data.startswith(MAGIC):
        raise StateError(f"the {len(data)} bytes are not a serialized {model} FMU state (no "
                         f"{MAGIC.decode()} header{'; truncated' if len(data) < _HEADER else ''})")
    version = int.from_bytes(data[len(MAGIC):len(MAGIC) + 2], "big")
    if version != FORMAT_VERSION:
        raise StateError(f"the serialized state has format version {version}; this FMU reads version "
                         f"{FORMAT_VERSION}")
    digest, payload = data[len(MAGIC) + 2:_HEADER], data[_HEADER:]
    if hashlib.sha256(payload).digest() != digest:
        raise StateError("the serialized state is corrupted or truncated (checksum mismatch)")
    try:
        document = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise StateError(f"the serialized state is not valid JSON: {exc}") from None
    if not isinstance(document, dict) or set(document) != {"model", "version", "state"}:
        raise StateError("the serialized state lacks its model, version or state")
    if document["model"] != model or document["version"] != model_version:
        raise StateError(f"the serialized state is from {document['model']} {document['version']}; this is "
                         f"{model} {model_version}")
    state = _unpack(document["state"])
    if not isinstance(state, dict):
        raise StateError("the serialized state is not a dictionary")
    return state
