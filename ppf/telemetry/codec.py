"""How ppf's logs encode records: flat records as ROS 1 messages, JSON, MAVLink decoded on read.

Owns the codecs :mod:`.log` uses (the format itself, topics and channels, is its):

- :class:`FlatLayout`: a flat record (a mapping of names to numbers, booleans, strings) as
  the bytes of a ROS 1 message (``ros1`` encoding, ``ros1msg`` schema: little-endian, packed,
  a string as a u32 length and its UTF-8 bytes), which Foxglove decodes like JSON. The layout
  is taken from a topic's first record: an ``int`` is ``int64``, a ``bool`` ``bool``, a ``str``
  ``string``, any other number (or None) ``float64``; the fixed-size fields come first, the
  strings after them (so the fixed part of every record lies at the same offsets and numpy
  reads a column of 20 000 records at once). A record encodes to one ``struct.pack`` — about
  a tenth of ``json.dumps`` on the same floats. A number keeps its field's type: an int in a
  ``float64`` field is written as a float, a bool in a number field as 0 or 1. A record that
  does not fit (other keys, a string where a number was, a float in an ``int64`` field) encodes
  to None, and the log writes it as JSON instead. Decoded, a non-finite float is None, as JSON
  would have it.
- MAVLink frames decoded on read: :func:`frame_message` (the name from the header's id),
  :func:`frame_fields` / :func:`frame_json` (pymavlink's ``to_dict()`` of the frame as the log's
  JSON has it, exactly what the writer once stored), and :func:`frame_columns` (many frames of
  one message as numpy columns, straight from the payload bytes: the wire's types, MAVLink 2's
  truncated trailing zeros restored, a float32 field widened to float64 as pymavlink does).
- :func:`encode_json`: JSON without NaN or infinity (they become ``null``) and with bytes as
  pymavlink renders a char field.
"""

from __future__ import annotations

import json
import math
import numbers
import operator
import re
import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ppf.protocol.dialect import mavlink, parser

FLOAT64, INT64, BOOL, STRING = "float64", "int64", "bool", "string"
_STRUCT_CODES = {FLOAT64: "d", INT64: "q", BOOL: "?"}
_NUMPY_TYPES = {FLOAT64: "<f8", INT64: "<i8", BOOL: "?"}
# A ROS 1 field name, as Foxglove's message-definition parser accepts it.
_FIELD_NAME = re.compile(r"[a-zA-Z](?:_?[a-zA-Z0-9]+)*\Z")
_ROS1_TYPE_WORDS = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
     "int64", "uint64", "string", "time", "duration")
)  # fmt: skip
_U32 = struct.Struct("<I")


class FlatLayout:
    """The fields of a flat record, in wire order: ``(name, type)``, fixed-size types first."""

    def __init__(self, fields: Sequence[tuple[str, str]]) -> None:
        kinds = [kind for _, kind in fields]
        if not fields or any(kind not in (*_STRUCT_CODES, STRING) for kind in kinds):
            raise ValueError(f"a flat layout needs fields of {FLOAT64}, {INT64}, {BOOL}, {STRING}")
        n_fixed = sum(kind != STRING for kind in kinds)
        if any(kind == STRING for kind in kinds[:n_fixed]):
            raise ValueError("a flat layout has its strings after its fixed-size fields")
        self.fields = tuple((str(name), kind) for name, kind in fields)
        self.names = tuple(name for name, _ in self.fields)
        if len(set(self.names)) != len(self.names):
            raise ValueError("a flat layout's field names must differ")
        self._n = len(self.names)
        self._n_fixed = n_fixed
        self._get = operator.itemgetter(*self.names)
        self._fixed = struct.Struct("<" + "".join(_STRUCT_CODES[kind] for kind in kinds[:n_fixed]))
        self._bools = [i for i, kind in enumerate(kinds[:n_fixed]) if kind == BOOL]
        self._floats = [i for i, kind in enumerate(kinds[:n_fixed]) if kind == FLOAT64]
        self.fixed_bytes = self._fixed.size
        self.dtype = np.dtype([(name, _NUMPY_TYPES[kind]) for name, kind in self.fields[:n_fixed]])

    @classmethod
    def of(cls, data: Mapping[Any, Any]) -> FlatLayout | None:
        """The layout a record sets for its topic; None if it is not flat (nested values,
        bytes, keys that are no ROS 1 field names) or does not encode."""
        fixed: list[tuple[str, str]] = []
        strings: list[tuple[str, str]] = []
        for key, value in data.items():
            if not isinstance(key, str) or not _FIELD_NAME.match(key) or key in _ROS1_TYPE_WORDS:
                return None
            if isinstance(value, (bool, np.bool_)):
                fixed.append((key, BOOL))
            elif isinstance(value, numbers.Integral):
                fixed.append((key, INT64))
            elif value is None or isinstance(value, numbers.Real):
                fixed.append((key, FLOAT64))
            elif isinstance(value, str):
                strings.append((key, STRING))
            else:
                return None
        if not fixed and not strings:
            return None
        layout = cls(fixed + strings)
        return layout if layout.encode(data) is not None else None

    @classmethod
    def from_schema(cls, text: str) -> FlatLayout:
        """The layout a ``ros1msg`` schema written by :meth:`schema` describes (ValueError if
        it is any other message definition)."""
        fields = []
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) != 2 or parts[0] not in (*_STRUCT_CODES, STRING) or not _FIELD_NAME.match(parts[1]):
                raise ValueError(f"not a flat record's field: {line!r}")
            fields.append((parts[1], parts[0]))
        return cls(fields)

    def schema(self) -> bytes:
        """The ``ros1msg`` message definition: one ``type name`` line per field."""
        return "".join(f"{kind} {name}\n" for name, kind in self.fields).encode()

    def encode(self, data: Mapping[Any, Any]) -> bytes | None:
        """The record as the message's bytes; None if it does not fit this layout."""
        if len(data) != self._n:
            return None
        try:
            values = self._get(data)
        except (KeyError, TypeError):
            return None
        if self._n == 1:
            values = (values,)
        n_fixed = self._n_fixed
        fixed = values[:n_fixed] if n_fixed < self._n else values
        try:
            head = self._fixed.pack(*fixed)
        except (struct.error, TypeError, OverflowError):
            head = self._pack_with_nones(fixed)
            if head is None:
                return None
        if self._bools and not all(isinstance(fixed[i], (bool, np.bool_)) for i in self._bools):
            return None
        if n_fixed == self._n:
            return head
        parts = [head]
        for text in values[n_fixed:]:
            if not isinstance(text, str):
                return None
            try:
                raw = text.encode()
            except UnicodeEncodeError:  # a lone surrogate: JSON can say it, UTF-8 cannot
                return None
            parts += (_U32.pack(len(raw)), raw)
        return b"".join(parts)

    def _pack_with_nones(self, fixed: Sequence[Any]) -> bytes | None:
        """None in a float64 field is NaN (JSON would have said null); anything else that
        struct refused does not fit."""
        floats = set(self._floats)
        patched = [math.nan if v is None and i in floats else v for i, v in enumerate(fixed)]
        try:
            return self._fixed.pack(*patched)
        except (struct.error, TypeError, OverflowError):
            return None

    def decode(self, data: bytes) -> dict[str, Any]:
        """The record as a dict, in wire order; a non-finite float is None (JSON's null)."""
        values = list(self._fixed.unpack_from(data, 0))
        for i in self._floats:
            if not math.isfinite(values[i]):
                values[i] = None
        out = dict(zip(self.names, values, strict=False))  # the strings follow
        at = self.fixed_bytes
        for name in self.names[self._n_fixed :]:
            (n,) = _U32.unpack_from(data, at)
            out[name] = bytes(data[at + 4 : at + 4 + n]).decode(errors="replace")
            at += 4 + n
        return out

    def columns(self, records: bytes, starts: np.ndarray, names: Sequence[str] | None = None) -> dict:
        """The fields of the records whose data start at ``starts`` in ``records``, as numpy
        arrays (float64 keeps NaN; a string field is a list of str)."""
        wanted = self.names if names is None else [n for n in names if n in self.names]
        out: dict[str, Any] = {}
        if self.fixed_bytes:
            u8 = np.frombuffer(records, np.uint8)
            rows = u8[starts[:, None] + np.arange(self.fixed_bytes)].view(self.dtype)[:, 0]
            for name in wanted:
                if name in self.dtype.names:
                    out[name] = rows[name].copy()
        string_names = self.names[self._n_fixed :]
        if any(name in wanted for name in string_names):
            texts: list[list[str]] = [[] for _ in string_names]
            unpack = _U32.unpack_from
            for at in (starts + self.fixed_bytes).tolist():
                for column in texts:
                    (n,) = unpack(records, at)
                    column.append(records[at + 4 : at + 4 + n].decode(errors="replace"))
                    at += 4 + n
            for name, column in zip(string_names, texts, strict=True):
                if name in wanted:
                    out[name] = column
        return out


# ---- JSON ----------------------------------------------------------------------------------------


def encode_json(data: Any) -> bytes:
    # Fast path: plain JSON data (nearly every record) is dumped directly; only data json
    # refuses (NaN, bytes, numpy values, odd keys) pays for the sanitising walk.
    try:
        return json.dumps(data, allow_nan=False, separators=(",", ":")).encode()
    except (TypeError, ValueError):
        return json.dumps(json_safe(data), allow_nan=False, separators=(",", ":")).encode()


def json_safe(value: Any) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        as_float = float(value)
        return as_float if math.isfinite(as_float) else None
    if isinstance(value, (bytes, bytearray, memoryview)):
        # The rule pymavlink's to_dict applies to a char field held as bytes.
        return bytes(value).decode(errors="backslashreplace").rstrip("\x00")
    if isinstance(value, Mapping):
        safe = {}
        for key, item in value.items():
            if isinstance(key, bool) or not isinstance(key, (str, int)):
                raise ValueError(f"JSON object keys must be strings or ints, got {key!r}")
            safe[str(key)] = json_safe(item)
        return safe
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    if hasattr(value, "tolist"):
        # numpy arrays and scalars
        return json_safe(value.tolist())
    raise ValueError(f"cannot log a {type(value).__name__} as JSON")


# ---- MAVLink, decoded on read ----------------------------------------------------------------------

UNKNOWN = "UNKNOWN"  # the name of every message id the dialect does not define
MAVLINK2_STX = 0xFD
_NAMES = {msgid: cls.msgname for msgid, cls in mavlink.mavlink_map.items()}
_IDS = {name: msgid for msgid, name in _NAMES.items()}
_decoder = parser()
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")
_WIRE_TYPES = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8", "q": "<i8",
               "f": "<f4", "d": "<f8", "c": "S1"}  # fmt: skip


def frame_msgid(frame: bytes) -> int:
    """The message id in a MAVLink 2 frame's header."""
    return frame[7] | frame[8] << 8 | frame[9] << 16


def frame_message(frame: bytes) -> str:
    """The message name of a MAVLink 2 frame, or UNKNOWN for an id the dialect lacks."""
    return _NAMES.get(frame_msgid(frame), UNKNOWN)


def message_id(name: str) -> int | None:
    """The id of message ``name`` in ppf's dialect, None if it has none."""
    return _IDS.get(name)


def frame_fields(frame: bytes) -> dict[str, Any] | None:
    """pymavlink's ``to_dict()`` of the frame as the log's JSON gives it back (NaN and infinity
    None, bytes as text): exactly the record the writer once stored beside the frame, decoded;
    None if pymavlink cannot decode the frame."""
    try:
        fields = _decoder.decode(bytearray(frame)).to_dict()
    except Exception:  # whatever bytes make pymavlink raise: there is no decoded record
        return None
    return _as_from_json(fields)


def frame_json(frame: bytes) -> bytes | None:
    """The JSON of :func:`frame_fields` (what the writer once stored), None if undecodable."""
    fields = frame_fields(frame)
    return None if fields is None else encode_json(fields)


def _as_from_json(fields: dict[str, Any]) -> dict[str, Any]:
    """``json.loads(encode_json(fields))`` for pymavlink's plain values (ints, floats, str and
    lists of them) without the round trip; anything else takes it."""
    for key, value in fields.items():
        kind = type(value)
        if kind is float:
            if not math.isfinite(value):
                fields[key] = None
        elif kind is list:
            if any(type(v) is float and not math.isfinite(v) for v in value):
                fields[key] = [None if type(v) is float and not math.isfinite(v) else v for v in value]
            elif not all(type(v) in (int, float, str) for v in value):
                return json.loads(encode_json(fields))
        elif kind not in (int, str):
            return json.loads(encode_json(fields))
    return fields


def _payload_dtype(msgid: int) -> tuple[np.dtype, list[str], list[str]]:
    cls = mavlink.mavlink_map[msgid]
    types = []
    chars = []
    for (count, code), name in zip(
        _TOKEN.findall(cls.unpacker.format.lstrip("<")), cls.ordered_fieldnames, strict=True
    ):
        n = int(count) if count else 1
        if code == "s" or (code == "c" and n > 1):
            types.append((name, f"S{n}"))
            chars.append(name)
        elif code == "c":
            types.append((name, "S1"))
            chars.append(name)
        else:
            types.append((name, _WIRE_TYPES[code]) if n == 1 else (name, _WIRE_TYPES[code], (n,)))
    dtype = np.dtype(types)
    if dtype.itemsize != cls.unpacker.size:
        raise ValueError(f"{cls.msgname}: the payload layout does not match pymavlink's")
    return dtype, list(cls.ordered_fieldnames), chars


def frame_columns(
    records: bytes, starts: np.ndarray, ends: np.ndarray, msgid: int, names: Sequence[str] | None = None
) -> tuple[np.ndarray, dict[str, Any]]:
    """The frames of message ``msgid`` among those at ``records[starts[i]:ends[i]]``: which
    rows they are (a boolean mask) and their fields as numpy columns, decoded as pymavlink
    decodes them (the CRC is not checked: the log took only frames a link had accepted or a
    packer had made). A char field is a list of str; an array field a 2-D column."""
    u8 = np.frombuffer(records, np.uint8)
    whole = (ends - starts) >= 12
    mask = whole.copy()
    if whole.any():
        s = starts[whole]
        ids = u8[s + 7].astype(np.int64) | u8[s + 8].astype(np.int64) << 8 | u8[s + 9].astype(np.int64) << 16
        mask[whole] = (u8[s] == MAVLINK2_STX) & (ids == msgid)
    dtype, wire_names, chars = _payload_dtype(msgid)
    s = starts[mask]
    size = dtype.itemsize
    lengths = np.minimum(u8[s + 1].astype(np.int64), size)
    col = np.arange(size)
    at = np.minimum(s[:, None] + 10 + col, len(u8) - 1)
    payload = np.where(col < lengths[:, None], u8[at], 0).astype(np.uint8)
    rows = np.ascontiguousarray(payload).view(dtype)[:, 0] if len(s) else np.zeros(0, dtype)
    out: dict[str, Any] = {}
    for name in wire_names if names is None else [n for n in names if n in wire_names]:
        column = rows[name]
        if name in chars:
            out[name] = [v.decode(errors="backslashreplace") for v in column.tolist()]
        elif column.dtype.kind == "f":
            out[name] = column.astype(np.float64)
        else:
            out[name] = column.astype(np.int64) if column.dtype != np.uint64 else column.copy()
    return mask, out
