"""The autopilot's parameters as MAVLink carries them: the schema, and the wire's value rules.

Owns:

- :data:`SCHEMA`: every ppf parameter's name (≤ 16 characters), range, whether it is a whole
  number, unit, description, default (the flight computer's own value) and a choice's names,
  in the order of their PARAM_VALUE indexes. The autopilot maps
  them onto its flight configuration (``ppf.autopilot.params``); a ground station checks a
  value against the same table before sending it. Every ppf value is a float on the wire
  (MAV_PARAM_TYPE_REAL32), switches too.
- The wire helpers any autopilot needs: ``param_id`` as text, and PX4's *bytewise* encoding of
  integer parameters (the integer's bytes in the float's place) next to ArduPilot's and ppf's
  C cast, both ways (:func:`param_to_wire` / :func:`param_from_wire`).

Parameter names, units and what each one does are listed in ``docs/mavlink.md`` §6.2.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ppf.missions.model import MIN_LOITER_RADIUS_M

from .dialect import mavlink

FLOAT32_MAX = 3.4028234663852886e38  # MAVLink carries parameters and item fields as float32
INTEGER_TYPES = frozenset(range(1, 9))  # MAV_PARAM_TYPE UINT8 .. INT64 (9, 10: REAL32, REAL64)
# MAV_PARAM_TYPE → struct format of the integer types that fit the 4-byte field bytewise.
PARAM_INTS = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


def as_float32(value: float) -> float:
    """``value`` as a REAL32 parameter carries it (272.7 arrives as 272.70001220703125)."""
    if not math.isfinite(value) or abs(value) > FLOAT32_MAX:
        return value
    return struct.unpack("<f", struct.pack("<f", value))[0]


@dataclass(frozen=True)
class ParamSchema:
    name: str
    low: float
    high: float
    unit: str = ""
    description: str = ""
    integer: bool = False  # a whole number (a choice or a switch), still REAL32 on the wire
    # The flight computer's own value (``FlightConfig()``, the first gain set's gains), which
    # ``ppf.autopilot.params`` checks against when it is imported: a ground station's "default".
    default: float = math.nan
    labels: tuple[str, ...] = ()  # a choice's names, by value (0, 1, ...)
    by_gain_set: bool = False  # GAIN_SET loads it: its default is the first gain set's value

    def label(self, value: float) -> str:
        """The name of the choice ``value`` ("" when it names none)."""
        if math.isfinite(value) and value == int(value) and 0 <= value < len(self.labels):
            return self.labels[int(value)]
        return ""

    def is_default(self, value: float) -> bool:
        """Whether ``value`` is the default as the wire carries it (a float32)."""
        return as_float32(value) == as_float32(self.default)

    def check(self, value: float) -> str | None:
        """Why ``value`` is not acceptable, or None."""
        if not math.isfinite(value):
            return f"{self.name}: {value!r} is not a number"
        if not self.low <= value <= self.high:
            return f"{self.name}: {value:g} outside {self.low:g}..{self.high:g}"
        if self.integer and value != int(value):
            return f"{self.name}: must be a whole number, got {value:g}"
        return None


def _channel(prefix: str, what: str, e1_unit: str, defaults: tuple[float, ...]) -> list[ParamSchema]:
    """One channel's gains; ``defaults``: the first gain set's, in the order below."""
    rows = [
        ("WO", 0.01, 100.0, "rad/s", "LESO bandwidth ω_o"),
        ("B0", 1e-3, 100.0, "", "nominal input gain b0"),
        ("LAG", 0.0, 10.0, "s", "input lag modelled in the LESO"),
        ("C0", 0.0, 100.0, "", "SMC manifold gain c0"),
        ("K1", 0.0, 100.0, "", "SMC reaching gain k1"),
        ("K2", 0.0, 100.0, "", "SMC switching gain k2"),
        ("KS", 0.0, 100.0, "", "SMC integral gain k_s"),
        ("PHI_S", 0.0, 100.0, "", "SMC boundary layer on σ"),
        ("PHI_E", 0.0, 1000.0, e1_unit, "SMC boundary layer on e1"),
        ("WC", 0.01, 100.0, "rad/s", "LADRC bandwidth ω_c"),
    ]
    return [
        ParamSchema(f"{prefix}_{key}", low, high, unit, f"{what} {text}", default=d, by_gain_set=True)
        for (key, low, high, unit, text), d in zip(rows, defaults, strict=True)
    ]


def _choice(name: str, description: str, default: int, labels: tuple[str, ...], **kw) -> ParamSchema:
    """A whole number naming one of ``labels`` (0, 1, ...)."""
    return ParamSchema(name, 0, len(labels) - 1, "", description, True, default=default, labels=labels, **kw)


OFF_ON = ("off", "on")
SCHEMA: tuple[ParamSchema, ...] = (
    _choice("CTRL_TYPE", "control law: 0 = LESO + sliding mode (the paper), 1 = LADRC", 0, ("smc", "ladrc")),
    ParamSchema("GUID_KE", 1.0, 500.0, "m", "guidance length k_e", default=20.0),
    ParamSchema("HOLD_RADIUS", MIN_LOITER_RADIUS_M, 1000.0, "m", "hold and RTL loiter radius", default=60.0),
    ParamSchema(
        "RTL_ALT", 0.0, 5000.0, "m", "RTL height above home (0 = the height when RTL began)", default=0.0
    ),
    ParamSchema(
        "START_DELAY", 0.0, 600.0, "s", "zero inputs for this long after the first arming", default=20.0
    ),
    ParamSchema("THR_MAX", 1.0, 2000.0, "N", "thrust at full throttle", default=272.7),
    ParamSchema("THR_RATE", 1.0, 10000.0, "N/s", "thrust command rate limit", default=300.0),
    ParamSchema("BRK_RATE", 0.05, 100.0, "1/s", "brake command rate limit", default=1.0),
    _choice("CRAB_COMP", "add the crab angle to the heading reference (0/1)", 1, OFF_ON),
    _choice(
        "CRAB_SRC",
        "crab angle: 0 = measured (course − heading), 1 = wind triangle",
        0,
        ("measured", "wind"),
        by_gain_set=True,
    ),
    ParamSchema("PREF_OMEGA", 0.01, 2.0, "rad/s", "altitude reference prefilter ω", default=0.15),
    ParamSchema("FS_GPS_TIMEOUT", 0.5, 30.0, "s", "GPS lost after this long without a 3D fix", default=2.0),
    ParamSchema("FS_THR_LEVEL", 0.0, 2000.0, "N", "thrust while the GPS is lost", default=150.0),
    ParamSchema("FS_ALT_MIN", 0.0, 5000.0, "m", "altitude floor above home (0 = off)", default=0.0),
    ParamSchema("FS_GCS_TIMEOUT", 1.0, 600.0, "s", "GCS lost after this long silent", default=5.0),
    _choice(
        "FS_GCS_ACTION",
        "on GCS loss in auto: 0 = continue, 1 = hold, 2 = return to launch",
        0,
        ("continue", "hold", "rtl"),
    ),
    ParamSchema("PREF_VMAX", 0.1, 10.0, "m/s", "altitude reference prefilter rate limit", default=1.2),
    ParamSchema(
        "GCS_SYSID", 1, 255, "", "lowest ground-station system id the vehicle obeys", True, default=245
    ),
    ParamSchema("GCS_SYSID_HI", 1, 255, "", "highest ground-station system id it obeys", True, default=255),
    _choice(
        "GAIN_SET",
        "load the gains made for: 0 = 50 Hz, 1 = 1 Hz, 2 = 50 Hz control on 1 Hz GPS",
        0,
        ("50hz", "1hz", "50hz-gps1hz"),
    ),
    *_channel("LAT", "heading", "rad", (2.5, 0.8, 0.0, 1.9, 0.1, 0.05, 0.02, 0.1, 0.1, 1.0)),
    *_channel("ALT", "altitude", "m", (20.0, 0.12, 1.0, 0.05, 0.45, 0.1, 0.1, 0.0, 10.0, 0.3)),
    _choice(
        "ARMING_REQUIRE", "1 = auto, hold and RTL need arming first; 0 = they arm the vehicle", 1, OFF_ON
    ),
)
BY_NAME: dict[str, ParamSchema] = {s.name: s for s in SCHEMA}
NAMES: tuple[str, ...] = tuple(BY_NAME)


def param_name(raw: str | bytes) -> str:
    """A PARAM_* message's ``param_id`` as text (pymavlink gives str or NUL-padded bytes)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.rstrip("\x00")


def param_value_message(name: str, value: float, index: int, count: int):
    """ppf's PARAM_VALUE: every value a REAL32."""
    return mavlink.MAVLink_param_value_message(
        name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32, count, index
    )


def value_bytes(msg) -> bytes | None:
    """PARAM_VALUE's ``param_value`` field as received: the frame's first 4 payload bytes (after
    a 10-byte MAVLink 2 or 6-byte MAVLink 1 header), or None for a message not from the wire.
    A float32 that is a signalling NaN does not survive the trip through a Python float."""
    frame = msg.get_msgbuf() if hasattr(msg, "get_msgbuf") else None
    if not frame or frame[0] not in (0xFD, 0xFE):
        return None
    start, length = (10 if frame[0] == 0xFD else 6), frame[1]
    return bytes(frame[start : start + min(4, length)]).ljust(4, b"\x00")  # v2 trims trailing zeros


def param_from_wire(value: float, kind: int, bytewise: bool, raw: bytes | None = None) -> float:
    """A PARAM_VALUE's float as the value it stands for: with bytewise encoding an integer type
    is the integer in the float's first bytes (little-endian); otherwise the float is the value.
    ``raw``: the field's 4 bytes as received (:func:`value_bytes`)."""
    fmt = PARAM_INTS.get(kind)
    if not bytewise or fmt is None:
        return float(value)
    raw = raw if raw is not None and len(raw) == 4 else struct.pack("<f", value)
    return float(struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0])


def param_to_wire(value: float, kind: int, bytewise: bool) -> float:
    """The inverse, for PARAM_SET; raises ValueError for an integer type given a value that is
    not a whole number within the type's range, or one whose bytes a float cannot carry."""
    fmt = PARAM_INTS.get(kind)
    if fmt is None:
        return float(value)
    if value != int(value):
        raise ValueError(f"{value:g} is not a whole number (an integer parameter)")
    try:
        raw = struct.pack(fmt, int(value)).ljust(4, b"\x00")
    except struct.error:
        raise ValueError(
            f"{value:g} does not fit the parameter's {struct.calcsize(fmt) * 8}-bit type"
        ) from None
    if not bytewise:
        return float(value)
    wire = struct.unpack("<f", raw)[0]
    if struct.pack("<f", wire) != raw:  # the bits are a signalling NaN, which a float cannot carry
        raise ValueError(f"{value:g} cannot be sent bytewise through pymavlink (its bits are a NaN)")
    return wire
