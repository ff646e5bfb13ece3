"""What the autopilot knows of its vehicle: the latest telemetry, and the measurement it makes.

Owns :class:`VehicleState`: fed every message from the flight controller (or the SITL) —
already range-checked (:mod:`ppf.protocol.inbound`) and decoded to SI
(:mod:`ppf.protocol.sensors`) — or the NMEA GPS's fixes; it keeps the home, the position with
its time, the attitude, the GPS fix, and the latest vehicle time, and builds the flight
computer's :class:`~ppf.autopilot.flight.Measurement` from them. Pure: fields in, values out,
so the in-process experiments and the MAVLink autopilot run the same conversion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ppf.missions.geo import Home
from ppf.protocol.sensors import attitude_from, home_from, position_from_global_int, value_of

from .flight import Measurement


@dataclass
class VehicleState:
    """The latest of each telemetry message from the vehicle, and the measurement they make."""

    home: Home | None = None
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_m_s: tuple[float, float, float] | None = None
    attitude_rad: tuple[float, float, float] | None = None
    position_time_ms: int = -1
    attitude_time_ms: int = -1
    gps_fix_type: int = 0
    gps_satellites: int = 0
    gps_time_ms: int = -1
    time_ms: int = -1  # the latest vehicle time stamp seen
    counts: dict[str, int] = field(default_factory=dict)
    last: dict[str, object] = field(default_factory=dict)  # the latest message of each kind used
    position_from_mavlink: bool = True  # False: the position comes from NMEA (use_nmea)

    def update(self, msg) -> bool:
        """Take one message; returns whether it was one this state uses."""
        kind = msg.get_type() if not isinstance(msg, dict) else msg["mavpackettype"]
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "GPS_RAW_INT"):
            self.last[kind] = msg
        if kind == "ATTITUDE":
            self.attitude_rad = attitude_from(msg)
            self.attitude_time_ms = value_of(msg, "time_boot_ms")
            self.time_ms = max(self.time_ms, self.attitude_time_ms)
        elif kind == "GLOBAL_POSITION_INT":
            if self.home is None or not self.position_from_mavlink:
                return True
            self.position_ned_m, self.velocity_ned_m_s = position_from_global_int(msg, self.home)
            self.position_time_ms = value_of(msg, "time_boot_ms")
            self.time_ms = max(self.time_ms, self.position_time_ms)
        elif kind == "GPS_RAW_INT":
            if not self.position_from_mavlink:
                return True
            self.gps_fix_type = value_of(msg, "fix_type")
            self.gps_satellites = value_of(msg, "satellites_visible")
            self.gps_time_ms = self.time_ms
        elif kind == "HOME_POSITION":
            self.home = home_from(msg)
        elif kind == "SYSTEM_TIME":
            self.time_ms = max(self.time_ms, value_of(msg, "time_boot_ms"))
        else:
            return False
        return True

    def measurement(self, t_ms: int | None = None) -> Measurement | None:
        """The measurement at vehicle time ``t_ms`` (default: the latest), or None until the
        home, a position and an attitude have all arrived."""
        if self.home is None or self.position_ned_m is None or self.velocity_ned_m_s is None:
            return None  # NMEA can give a position before the home: it is about a guessed home then
        attitude = self.attitude_rad
        if attitude is None:
            if self.position_from_mavlink:
                return None
            vn, ve, _ = self.velocity_ned_m_s  # NMEA alone: the heading is the course over ground
            attitude = (0.0, 0.0, math.atan2(ve, vn))
        t = self.time_ms if t_ms is None else t_ms
        age_ms = t - self.position_time_ms
        return Measurement(
            t / 1000.0,
            self.position_ned_m,
            self.velocity_ned_m_s,
            attitude,
            self.gps_fix_type,
            age_ms / 1000.0,
        )

    def use_nmea(self, position_ned_m, velocity_ne_m_s, quality: int, satellites: int) -> None:
        """A GGA (+ RMC) fix from an NMEA port, at the latest vehicle time."""
        self.position_from_mavlink = False
        self.gps_fix_type = 3 if quality >= 1 else 0
        self.gps_satellites = satellites
        if position_ned_m is not None:
            self.position_ned_m = tuple(position_ned_m)
            self.position_time_ms = max(0, self.time_ms)
        if velocity_ne_m_s is not None:
            self.velocity_ned_m_s = (velocity_ne_m_s[0], velocity_ne_m_s[1], 0.0)
