"""What the vehicle's sensors report, and how a flight controller puts it on the wire.

Owns two things, both pure (no sockets, no clock; the RNG is seeded here and passed nothing
global):

- :class:`Sensors`: samples the truth state at a fixed rate and holds the sample between
  ticks — position, NED velocity and payload attitude, with optional seeded GPS noise. The
  in-process experiments and the SITL process use this one class, so both see the same
  numbers.
- The MAVLink field encoding a Pixhawk applies (``*_fields`` functions): lat/lon in 1e-7°,
  altitudes in mm, velocities in cm/s, angles as float32, time in ms. The autopilot's link
  layer (``autopilot.link.decode``) inverts it. Keeping the quantisation in plain functions
  lets an in-process run apply exactly what MAVLink does without a socket.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from ppf.missions.geo import Home
from ppf.missions.geometry import wrap_pi
from ppf.sitl.model.dynamics import velocity_ned_of

GPS_FIX_3D = 3
GPS_NO_FIX = 1


@dataclass(frozen=True)
class SensorConfig:
    rate_hz: float = 50.0  # sample rate of position, velocity and attitude
    gps_noise_m: float = 0.0  # 1-σ horizontal and vertical position noise
    gps_velocity_noise_m_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"sensor rate: must be > 0 Hz, got {self.rate_hz!r}")
        for name in ("gps_noise_m", "gps_velocity_noise_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0, got {value!r}")


@dataclass(frozen=True)
class SensorSample:
    """One sample: time (s), position NED from home (m), velocity NED (m/s), payload attitude
    (roll, pitch, yaw in rad, yaw as integrated by the model: not wrapped) and body rates."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    rates_rad_s: tuple[float, float, float]


class Sensors:
    """Samples at ``rate_hz`` (the first call samples at once) and holds between samples."""

    def __init__(self, cfg: SensorConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.period = 1.0 / cfg.rate_hz
        self.next_t = -math.inf
        self.last: SensorSample | None = None

    def due(self, t_s: float) -> bool:
        return self.last is None or t_s >= self.next_t - 1e-9

    def sample(self, t_s: float, x: np.ndarray) -> SensorSample:
        if self.due(t_s):
            x = x.tolist() if isinstance(x, np.ndarray) else x  # plain floats: numpy scalars are slow
            v = velocity_ned_of(x)
            pos = (float(x[0]), float(x[1]), float(x[2]))
            if self.cfg.gps_noise_m > 0:
                pos = tuple(pos + self.rng.normal(0.0, self.cfg.gps_noise_m, 3))
            if self.cfg.gps_velocity_noise_m_s > 0:
                v = tuple(v + self.rng.normal(0.0, self.cfg.gps_velocity_noise_m_s, 3))
            self.last = SensorSample(
                t_s, pos, v, (float(x[3]), float(x[4]), float(x[5])), (float(x[6]), float(x[7]), float(x[8]))
            )
            self.next_t = (self.next_t if math.isfinite(self.next_t) else t_s) + self.period
        return self.last


# ---- MAVLink encoding (what a flight controller sends) -------------------------------------------


def f32(value: float) -> float:
    """``value`` rounded to float32, as a MAVLink float field carries it."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def time_boot_ms(t_s: float) -> int:
    return round(t_s * 1000.0)


def attitude_fields(t_ms: int, s: SensorSample) -> dict:
    """ATTITUDE (30): float32 angles, yaw wrapped to (−π, π]."""
    roll, pitch, yaw = s.attitude_rad
    p, q, r = s.rates_rad_s
    return {
        "time_boot_ms": t_ms,
        "roll": f32(roll),
        "pitch": f32(pitch),
        "yaw": f32(wrap_pi(yaw)),
        "rollspeed": f32(p),
        "pitchspeed": f32(q),
        "yawspeed": f32(r),
    }


def _cm_s(v: float) -> int:
    return max(-32767, min(32767, round(v * 100.0)))


def global_position_fields(t_ms: int, s: SensorSample, home: Home) -> dict:
    """GLOBAL_POSITION_INT (33): lat/lon 1e-7°, alt AMSL and relative in mm, velocity cm/s,
    heading (of the velocity over ground here, as no compass is modelled) in centidegrees."""
    n, e, d = s.position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, vd = s.velocity_ned_m_s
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


def gps_raw_fields(t_us: int, s: SensorSample, home: Home, fix: bool = True, satellites: int = 12) -> dict:
    """GPS_RAW_INT (24): fix type, position, ground speed and course over ground."""
    n, e, d = s.position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, _ = s.velocity_ned_m_s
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
