"""The check every received message passes before anything uses it, and the count of what fails.

:func:`check` gives the reason a message must be dropped, or None. It refuses what is not a
common.xml message (a frame pymavlink could not name, or bytes that are not a frame) and the
telemetry whose values cannot be true: a latitude beyond ±90°, a longitude beyond ±180°, an
altitude outside -1 km..100 km, an attitude, a quaternion or a local position that is not
finite, an unknown GPS fix type. A receiver drops such a message and keeps what it had (a bad
sample must not become the vehicle's position). Requests whose fields are wrong are not
dropped here but answered by their handlers (a mission item with its MAV_MISSION_RESULT, a
parameter with the value in force), since the sender is owed a reply.

:class:`Drops` counts every dropped frame per link and kind (a MAVLink 1 frame, a bad CRC, an
unsigned frame, a stranger's, an out-of-range value, a fault handling it) and says so at most
once a second per kind: a peer that sends a bad frame 1000 times a second gets one line a
second, each with the running count, never a flood on a radio or a terminal.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

LAT_LIMIT_E7 = 90 * 10**7
LON_LIMIT_E7 = 180 * 10**7
ANGLE_LIMIT_RAD = 2 * math.pi  # MAVLink says ±π; some flight controllers send yaw in 0..2π
GPS_FIX_MAX = 8  # GPS_FIX_TYPE_PPP
# Altitudes a vehicle can have, in mm AMSL: below the Dead Sea shore with margin, and well
# above any balloon drop (a parafoil flies below 10 km).
ALT_MIN_MM = -1_000_000
ALT_MAX_MM = 100_000_000
GPS_ALT_UNKNOWN = 2**31 - 1  # GPS_RAW_INT's alt when the receiver has none (int32 max)
REPORT_PERIOD_S = 1.0


def _finite(*values: float) -> bool:
    return all(map(math.isfinite, values))  # map, not a generator: this runs on every tick's ATTITUDE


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


def _altitude_mm(alt_mm: int, what: str = "altitude") -> str | None:
    if not ALT_MIN_MM <= alt_mm <= ALT_MAX_MM:
        return f"{what} {alt_mm / 1000:g} m outside -1 km..100 km"
    return None


def _global_position(m) -> str | None:
    return _lat_lon(m.lat, m.lon) or _altitude_mm(m.alt) or _altitude_mm(m.relative_alt, "relative altitude")


def _gps_raw(m) -> str | None:
    if m.fix_type > GPS_FIX_MAX:
        return f"fix type {m.fix_type} is not a GPS_FIX_TYPE"
    if m.fix_type < 2:  # no fix: the receiver's position fields mean nothing, and are not used
        return None
    return _lat_lon(m.lat, m.lon) or (None if m.alt == GPS_ALT_UNKNOWN else _altitude_mm(m.alt))


def _home(m) -> str | None:
    reason = _lat_lon(m.latitude, m.longitude) or _altitude_mm(m.altitude)
    if reason is None and not _finite(m.x, m.y, m.z, *m.q):
        reason = "a local position or quaternion is not a number"
    return reason


RULES: dict[str, Callable[[object], str | None]] = {
    "ATTITUDE": _attitude,
    "GLOBAL_POSITION_INT": _global_position,
    "GPS_RAW_INT": _gps_raw,
    "HOME_POSITION": _home,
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


@dataclass
class RateLimited:
    """Counts per key, and whether a line about a key may be said now: at most once every
    :data:`REPORT_PERIOD_S`, the next line carrying the count."""

    counts: dict[tuple[str, str], int] = field(default_factory=dict)
    said_at_s: dict[tuple[str, str], float] = field(default_factory=dict)

    def count(self, key: tuple[str, str], now_s: float) -> int | None:
        """Count one; the running count if a line may be said now, else None."""
        n = self.counts.get(key, 0) + 1
        self.counts[key] = n
        last = self.said_at_s.get(key)
        if last is not None and now_s - last < REPORT_PERIOD_S:
            return None
        self.said_at_s[key] = now_s
        return n


class Drops(RateLimited):
    """Dropped frames of one process, per (link, kind). :meth:`drop` counts one and returns the
    line to say now, or None (the same kind was said less than a second ago)."""

    def drop(self, link: str, kind: str, reason: str, now_s: float) -> str | None:
        n = self.count((link, kind), now_s)
        return None if n is None else f"{link} link: dropped {reason} ({n} {kind} so far)"
