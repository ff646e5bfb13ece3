"""A flight controller's telemetry on the wire, both ways: SI values ↔ MAVLink's scaled fields.

The SITL encodes what its sensors sample as a Pixhawk does; the autopilot decodes it back to
SI once, here, at the link. Both directions are pure functions of plain values, so an
in-process run applies exactly MAVLink's quantisation without a socket:

| message | field | wire | SI |
|---|---|---|---|
| ATTITUDE (30) | roll, pitch, yaw, rates | float32, yaw wrapped to (−π, π] | rad, rad/s |
| GLOBAL_POSITION_INT (33) | lat, lon | 1e-7° | local NED m about home |
| | relative_alt, alt | mm above home, mm AMSL | m (down = −height) |
| | vx, vy, vz | cm/s, ±32767 | m/s NED |
| GPS_RAW_INT (24) | fix_type, satellites, vel, cog | GPS_FIX_TYPE, cm/s, cdeg | |
| HOME_POSITION (242) | latitude, longitude, altitude | 1e-7°, mm AMSL | :class:`Home` |

Times are milliseconds since boot (``time_boot_ms``) or microseconds (``time_usec``).
"""

from __future__ import annotations

import math
import struct

from ppf.missions.geo import Home
from ppf.missions.geometry import wrap_pi

from .dialect import mavlink

GPS_FIX_3D = mavlink.GPS_FIX_TYPE_3D_FIX
GPS_NO_FIX = mavlink.GPS_FIX_TYPE_NO_FIX

Vector3 = tuple[float, float, float]


def f32(value: float) -> float:
    """``value`` rounded to float32, as a MAVLink float field carries it."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def time_boot_ms(t_s: float) -> int:
    return round(t_s * 1000.0)


def _cm_s(v: float) -> int:
    return max(-32767, min(32767, round(v * 100.0)))


# ---- encoding (what a flight controller sends) --------------------------------------------------


def attitude_fields(t_ms: int, attitude_rad: Vector3, rates_rad_s: Vector3) -> dict:
    """ATTITUDE: float32 angles and body rates, yaw wrapped to (−π, π]."""
    roll, pitch, yaw = attitude_rad
    p, q, r = rates_rad_s
    return {
        "time_boot_ms": t_ms,
        "roll": f32(roll),
        "pitch": f32(pitch),
        "yaw": f32(wrap_pi(yaw)),
        "rollspeed": f32(p),
        "pitchspeed": f32(q),
        "yawspeed": f32(r),
    }


def global_position_fields(t_ms: int, position_ned_m: Vector3, velocity_ned_m_s: Vector3, home: Home) -> dict:
    """GLOBAL_POSITION_INT: lat/lon 1e-7°, alt AMSL and relative in mm, velocity cm/s, heading
    (of the velocity over ground here, as no compass is modelled) in centidegrees."""
    n, e, d = position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, vd = velocity_ned_m_s
    hdg = math.degrees(math.atan2(ve, vn)) % 360.0
    return {
        "time_boot_ms": t_ms,
        "lat": round(lat * 1e7),
        "lon": round(lon * 1e7),
        "alt": round(alt * 1000.0),
        "relative_alt": round(-d * 1000.0),
        "vx": _cm_s(vn),
        "vy": _cm_s(ve),
        "vz": _cm_s(vd),
        "hdg": round(hdg * 100.0) % 36000,
    }


def gps_raw_fields(
    t_us: int,
    position_ned_m: Vector3,
    velocity_ned_m_s: Vector3,
    home: Home,
    fix: bool = True,
    satellites: int = 12,
) -> dict:
    """GPS_RAW_INT: fix type, position, ground speed and course over ground."""
    n, e, d = position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, _ = velocity_ned_m_s
    speed = math.hypot(vn, ve)
    cog = math.degrees(math.atan2(ve, vn)) % 360.0
    return {
        "time_usec": t_us,
        "fix_type": GPS_FIX_3D if fix else GPS_NO_FIX,
        "lat": round(lat * 1e7) if fix else 0,
        "lon": round(lon * 1e7) if fix else 0,
        "alt": round(alt * 1000.0) if fix else 0,
        "eph": 80,  # HDOP 0.8 (×100)
        "epv": 120,
        "vel": min(65534, round(speed * 100.0)),
        "cog": round(cog * 100.0) % 36000,
        "satellites_visible": satellites if fix else 0,
    }


def home_position_message(home: Home, time_usec: int):
    """HOME_POSITION: the home point, level (identity quaternion), no approach vector."""
    return mavlink.MAVLink_home_position_message(
        round(home.lat_deg * 1e7), round(home.lon_deg * 1e7), round(home.alt_m * 1000), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec,
    )  # fmt: skip


# ---- decoding (what the autopilot reads) --------------------------------------------------------


def value_of(msg, name: str):
    """A field of a pymavlink message or of its ``to_dict()``."""
    return msg[name] if isinstance(msg, dict) else getattr(msg, name)


def position_from_global_int(msg, home: Home) -> tuple[Vector3, Vector3]:
    """(position NED m, velocity NED m/s) of a GLOBAL_POSITION_INT (a message or its fields)."""
    n, e, _ = home.to_local(value_of(msg, "lat") * 1e-7, value_of(msg, "lon") * 1e-7, home.alt_m)
    down = -value_of(msg, "relative_alt") / 1000.0
    vel = (value_of(msg, "vx") / 100.0, value_of(msg, "vy") / 100.0, value_of(msg, "vz") / 100.0)
    return (n, e, down), vel


def attitude_from(msg) -> Vector3:
    """(roll, pitch, yaw) in rad of an ATTITUDE."""
    return (float(value_of(msg, "roll")), float(value_of(msg, "pitch")), float(value_of(msg, "yaw")))


def home_from(msg) -> Home:
    """The :class:`Home` of a HOME_POSITION: latitude/longitude 1e-7°, altitude mm AMSL."""
    return Home(
        value_of(msg, "latitude") * 1e-7,
        value_of(msg, "longitude") * 1e-7,
        value_of(msg, "altitude") / 1000.0,
    )
