"""The saved FMU state's record in Python: read and write it field by field (docs/fmu_interface.md).

The component (csrc/castor_state.c) writes and validates the record; this module reads
the same format for inspection and for tests that alter a state and sign it again:

    header:  b"CASTOR-FMU-STATE" | format version (u32) | payload size (u32) | CRC-32 (u32)
    payload: per field of `castor.spec.schema.STATE_FIELDS`: index (u16) | dtype (u8) |
             0 (u8) | count (u32) | values

all little-endian. `decode` checks the header, the checksum and the field list, not
the values (the component's job); `encode` writes any field values with a valid header
and checksum.
"""

from __future__ import annotations

import struct
import zlib

from castor.spec import schema

__all__ = ["Record", "decode", "encode", "RecordError"]

_HEADER = struct.Struct("<16sIII")
_FIELD = struct.Struct("<HBBI")
_FORMATS = {"f64": "d", "i32": "i", "u8": "B"}


class RecordError(ValueError):
    """The bytes are not a castor state record (header, checksum or field list)."""


Record = dict[str, list]


def decode(data: bytes) -> tuple[int, Record]:
    """(format version, {field: values}) of a record; RecordError for a malformed one."""
    if len(data) < _HEADER.size:
        raise RecordError(f"{len(data)} bytes: shorter than the header")
    magic, version, size, crc = _HEADER.unpack_from(data)
    if magic != schema.STATE_MAGIC:
        raise RecordError("no CASTOR-FMU-STATE header")
    payload = data[_HEADER.size:]
    if size != len(payload) or zlib.crc32(payload) != crc:
        raise RecordError("the payload's size or checksum does not match the header")
    fields: Record = {}
    at = 0
    for index, field in enumerate(schema.STATE_FIELDS):
        if len(payload) - at < _FIELD.size:
            raise RecordError(f"the record ends before field '{field.name}'")
        got, dtype, _, count = _FIELD.unpack_from(payload, at)
        at += _FIELD.size
        code = _FORMATS[field.dtype]
        if got != index or dtype != list(_FORMATS).index(field.dtype):
            raise RecordError(f"field {index} is not '{field.name}'")
        width = struct.calcsize(code)
        if len(payload) - at < count * width:
            raise RecordError(f"the record ends inside field '{field.name}'")
        fields[field.name] = list(struct.unpack_from(f"<{count}{code}", payload, at))
        at += count * width
    return version, fields


def encode(fields: Record, version: int | None = None) -> bytes:
    """A record of these field values (every schema field, in order, counts as given) with a valid
    header and checksum; ``version`` defaults to the current format version."""
    from .layout import state_format_version
    parts = []
    for index, field in enumerate(schema.STATE_FIELDS):
        values = fields[field.name]
        code = _FORMATS[field.dtype]
        parts.append(_FIELD.pack(index, list(_FORMATS).index(field.dtype), 0, len(values)))
        parts.append(struct.pack(f"<{len(values)}{code}", *values))
    payload = b"".join(parts)
    version = state_format_version() if version is None else version
    return _HEADER.pack(schema.STATE_MAGIC, version, len(payload), zlib.crc32(payload)) + payload
