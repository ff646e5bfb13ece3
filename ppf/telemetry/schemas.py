"""The schema of every channel in ppf's logs, as MCAP Schema records carry them.

Owns what :mod:`.log` declares each channel to be (docs/logs.md has the table). Every
channel has a schema, so a reader (Foxglove, ``mcap info``) knows each topic's type without
guessing from its bytes:

- MAVLink frames (``mavlink2`` message encoding): :data:`MAVLINK_FRAME`, a ``ros1msg`` text
  that describes the MAVLink 2 frame's bytes field by field. No reader decodes ``mavlink2``
  (Foxglove lists the topic, says it cannot decode it, and opens the rest), but the schema
  names the type and says where its definition is; the decoded fields come as JSON from
  ``ppf replay LOG --export`` (or :class:`~ppf.telemetry.LogFile`, which decodes on read).
  The frame stays the record's bytes, exactly as on the wire, so replay re-sends it unchanged.
- Foxglove's own types, as its JSON schemas define them (github.com/foxglove/schemas,
  ``schemas/jsonschema``), on ``json`` channels, which Foxglove decodes natively:
  ``foxglove.LocationFix`` (the tracks, Map panel), ``foxglove.Log`` (STATUSTEXT and the
  SITL's events, Log panel), ``foxglove.GeoJSON`` (the mission, Map panel).
- A decoded MAVLink message (``/mavlink/{link}/{dir}/{MSG}``): a JSON schema from ppf's dialect
  (:func:`mavlink_message`), pymavlink's ``to_dict()`` field by field.
- Bytes that are no MAVLink 2 frame (``.../raw``): :data:`RAW_BYTES`.
- Any other JSON record: :func:`json_record`, the fields of its channel's first record.

Foxglove's JSON-schema reader takes one type per field (``"number"``, not ``["number",
"null"]``), an object's ``properties`` always, and ``oneOf`` only of numeric constants; these
schemas keep to that. JSON has no NaN: a non-finite number is ``null`` in the record, which
the schema's ``number`` does not admit strictly (Foxglove does not validate values).

Also :func:`foxglove_level`: a STATUSTEXT's MAV_SEVERITY as a foxglove.Log level.
"""

from __future__ import annotations

import functools
import json
import numbers
from collections.abc import Mapping
from typing import Any, NamedTuple

from ppf.protocol.dialect import mavlink

from .codec import message_id

JSON_SCHEMA_ENCODING = "jsonschema"
ROS1_SCHEMA_ENCODING = "ros1msg"


class Schema(NamedTuple):
    """An MCAP Schema record's name, encoding and data."""

    name: str
    encoding: str
    data: bytes


def _json_schema(title: str, description: str, properties: Mapping[str, Any]) -> Schema:
    """The JSON schema of an object with ``properties`` (Foxglove reads only objects)."""
    body = {"title": title, "description": description, "type": "object", "properties": properties}
    return Schema(title, JSON_SCHEMA_ENCODING, json.dumps(body).encode())


# ---- MAVLink frames ----------------------------------------------------------------------------------

MAVLINK_FRAME = Schema(
    "ppf/MavlinkFrame",
    ROS1_SCHEMA_ENCODING,
    b"""\
# A MAVLink 2 frame, byte for byte as it was sent or received (mavlink.io/en/guide/serialization.html).
# The record is the frame itself, not a ROS 1 serialization: the payload has no length prefix
# (its length is len), and the signature is there only when incompat_flags bit 0 is set. The
# messages are ppf's dialect (MAVLink common); ppf replay LOG --export writes each one decoded.
uint8 magic             # 0xFD
uint8 len               # payload bytes
uint8 incompat_flags    # bit 0: signed
uint8 compat_flags
uint8 seq
uint8 sysid
uint8 compid
uint8[3] msgid          # little-endian, 24 bits
uint8[] payload         # len bytes, trailing zeros truncated
uint16 checksum         # CRC-16/MCRF4XX over the frame after magic, and the message's CRC_EXTRA
uint8[13] signature     # link id, 48-bit timestamp, 48-bit signature (signed frames only)
""",
)


# ---- Foxglove's types --------------------------------------------------------------------------------

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}

LOCATION_FIX = _json_schema(
    "foxglove.LocationFix",
    "A navigation satellite fix for any Global Navigation Satellite System",
    {
        "timestamp": {**_TIME, "description": "Timestamp of the message"},
        "frame_id": {"type": "string", "description": "Frame for the sensor"},
        "latitude": {"type": "number", "description": "Latitude in degrees"},
        "longitude": {"type": "number", "description": "Longitude in degrees"},
        "altitude": {"type": "number", "description": "Altitude in meters"},
        "position_covariance": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 9,
            "maxItems": 9,
            "description": "Position covariance (m^2), ENU tangent plane, row-major",
        },
        "position_covariance_type": {
            "title": "foxglove.PositionCovarianceType",
            "description": "Type of position_covariance",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "APPROXIMATED", "const": 1},
                {"title": "DIAGONAL_KNOWN", "const": 2},
                {"title": "KNOWN", "const": 3},
            ],
        },
    },
)

# foxglove.LogLevel
LOG_UNKNOWN, LOG_DEBUG, LOG_INFO, LOG_WARNING, LOG_ERROR, LOG_FATAL = range(6)
LOG_LEVELS = ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")

LOG = _json_schema(
    "foxglove.Log",
    "A log message",
    {
        "timestamp": {**_TIME, "description": "Timestamp of log message"},
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [{"title": name, "const": value} for value, name in enumerate(LOG_LEVELS)],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
)

GEOJSON = _json_schema(
    "foxglove.GeoJSON",
    "GeoJSON data for annotating maps",
    {"geojson": {"type": "string", "description": "GeoJSON data encoded as a UTF-8 string"}},
)

# MAV_SEVERITY (0 emergency .. 7 debug) → foxglove.LogLevel: emergency, alert and critical are
# FATAL; notice is INFO.
_SEVERITY_LEVELS = (LOG_FATAL, LOG_FATAL, LOG_FATAL, LOG_ERROR, LOG_WARNING, LOG_INFO, LOG_INFO, LOG_DEBUG)


def foxglove_level(severity: int) -> int:
    """A MAV_SEVERITY as a foxglove.Log level; UNKNOWN for a value MAVLink does not define."""
    if isinstance(severity, numbers.Integral) and 0 <= severity < len(_SEVERITY_LEVELS):
        return _SEVERITY_LEVELS[int(severity)]
    return LOG_UNKNOWN


# ---- ppf's JSON records ------------------------------------------------------------------------------

RAW_BYTES = _json_schema(
    "ppf.RawBytes",
    "Bytes a link delivered that are not one whole MAVLink 2 frame",
    {
        "length": {"type": "integer", "minimum": 0, "description": "how many bytes"},
        "hex": {"type": "string", "description": "the bytes, in hex"},
        "reason": {"type": "string", "description": "why they are not a frame"},
    },
)


def _value_schema(value: Any) -> dict[str, Any] | None:
    """One value's JSON schema as Foxglove reads it; None for what it cannot express (a list
    of lists, a list of mixed kinds)."""
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, numbers.Integral):
        return {"type": "integer"}
    if value is None or isinstance(value, numbers.Real):
        return {"type": "number"}
    if isinstance(value, (str, bytes, bytearray)):
        return {"type": "string"}
    if isinstance(value, Mapping):
        return _object_schema(value)
    if isinstance(value, (list, tuple)):
        items = [_value_schema(v) for v in value if v is not None]
        if any(item is None or item["type"] == "array" for item in items):
            return None
        if items and all(item == items[0] for item in items):
            return {"type": "array", "items": items[0]}
        if all(item["type"] in ("integer", "number") for item in items):  # an empty list too
            return {"type": "array", "items": {"type": "number"}}
    return None


def _object_schema(record: Mapping[Any, Any]) -> dict[str, Any]:
    properties = {}
    for key, value in record.items():
        schema = _value_schema(value)
        if schema is not None:
            properties[str(key)] = schema
    return {"type": "object", "properties": properties}


def json_record(name: str, first: Mapping[Any, Any] | None, description: str) -> Schema:
    """The schema of a JSON channel: the fields of ``first``, its first record (none if None).
    A later record may carry other fields: Foxglove shows them all the same."""
    return _json_schema(name, description, _object_schema(first or {})["properties"])


# ---- decoded MAVLink messages ------------------------------------------------------------------------

_INTEGER_TYPES = frozenset(
    ("int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "int64_t", "uint64_t")
)


def mavlink_schema_name(message: str) -> str:
    """``mavlink.ATTITUDE``: the schema name of a decoded message's channel."""
    return f"mavlink.{message}"


@functools.cache
def mavlink_message(message: str) -> Schema:
    """The JSON schema of message ``message`` decoded as pymavlink's ``to_dict()`` has it (a
    char array is a string, NaN null); for a name ppf's dialect lacks (``UNKNOWN``), only
    ``mavpackettype``."""
    properties: dict[str, Any] = {"mavpackettype": {"type": "string", "description": "the message name"}}
    msgid = message_id(message)
    cls = None if msgid is None else mavlink.mavlink_map[msgid]
    description = f"MAVLink {message}, decoded"
    if cls is not None:
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            if kind == "char":
                field: dict[str, Any] = {"type": "string"}
            else:
                scalar = {"type": "integer" if kind in _INTEGER_TYPES else "number"}
                field = {"type": "array", "items": scalar} if lengths.get(name) else scalar
            notes = [kind + (f"[{lengths[name]}]" if lengths.get(name) else "")]
            if cls.fieldunits_by_name.get(name):
                notes.append(cls.fieldunits_by_name[name])
            if cls.fieldenums_by_name.get(name):
                notes.append(cls.fieldenums_by_name[name])
            properties[name] = {**field, "description": ", ".join(notes)}
        doc = " ".join((cls.__doc__ or "").split())
        if doc:
            description = f"{description}: {doc}"
    return _json_schema(mavlink_schema_name(message), description, properties)
