"""The check every received message passes before anything uses it: decoded, and in range.

:func:`check` gives the reason a message must be dropped, or None. It refuses what is not a
common.xml message (a frame pymavlink could not name, or bytes that are not a frame) and the
telemetry whose values cannot be true: a latitude beyond ±90°, a longitude beyond ±180°, an
attitude that is not a finite angle, an unknown GPS fix type. A receiver drops such a message
and keeps what it had (a bad sample must not become the vehicle's position), and counts it;
the autopilot's vehicle link also says so, on the first and every 1000th. Requests whose
fields are wrong are not dropped here but answered by their handlers (a mission item with its
MAV_MISSION_RESULT, a parameter with the value in force), since the sender is owed a reply.
"""

from __future__ import annotations

import math
from collections.abc import Callable

LAT_LIMIT_E7 = 90 * 10**7
LON_LIMIT_E7 = 180 * 10**7
ANGLE_LIMIT_RAD = 2 * math.pi  # MAVLink says ±π; some flight controllers send yaw in 0..2π
GPS_FIX_MAX = 8  # GPS_FIX_TYPE_PPP


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _attitude(m) -> str | None:
    if not _finite(m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed):
        return "an angle or rate is not a number"
    if max(abs(m.roll), abs(m.pitch), abs(m.yaw)) > ANGLE_LIMIT_RAD:
        return f"an angle beyond ±2π ({m.roll:.3g}, {m.pitch:.3g}, {m.yaw:.3g} rad)"
    return None


def _lat_lon(lat: int, lon: int) -> str | None:
    if abs(lat) > LAT_LIMIT_E7:
        return f"latitude {lat / 1e7:g}° beyond ±90°"
    if abs(lon) > LON_LIMIT_E7:
        return f"longitude {lon / 1e7:g}° beyond ±180°"
    return None


def _gps_raw(m) -> str | None:
    if m.fix_type > GPS_FIX_MAX:
        return f"fix type {m.fix_type} is not a GPS_FIX_TYPE"
    return _lat_lon(m.lat, m.lon)


RULES: dict[str, Callable[[object], str | None]] = {
    "ATTITUDE": _attitude,
    "GLOBAL_POSITION_INT": lambda m: _lat_lon(m.lat, m.lon),
    "GPS_RAW_INT": _gps_raw,
    "HOME_POSITION": lambda m: _lat_lon(m.latitude, m.longitude),
}


def check(msg) -> str | None:
    """Why ``msg`` must be dropped (one line naming the message), or None if it may be used."""
    kind = msg.get_type()
    if kind == "BAD_DATA":
        return "bytes that are not a MAVLink frame"
    if kind.startswith("UNKNOWN"):
        return f"a message common.xml does not define ({kind})"
    rule = RULES.get(kind)
    reason = rule(msg) if rule is not None else None
    return None if reason is None else f"{kind}: {reason}"
