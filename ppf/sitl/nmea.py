"""NMEA 0183 GPS sentences, as the paper's semi-physical rig fed its flight computer.

Owns the encoding (GGA: fix, position, altitude, satellites; RMC: speed and course over
ground) through pynmea2, with 6 decimals of minutes (~2 mm; 4 decimals would be ~0.19 m); the
autopilot's side is ``autopilot.link.nmea``. Pure functions of a sensor sample and a home point; the clock
is sim time from a fixed epoch (2026-06-01 12:00:00 UTC at t = 0), so a run is reproducible.
"""

from __future__ import annotations

import math

import pynmea2

from ppf.missions.geo import Home

from .sensors import SensorSample

KNOT_M_S = 1852.0 / 3600.0
EPOCH_S = 12 * 3600.0  # sim t = 0 is 12:00:00 UTC
DATE = "010626"  # ddmmyy


def _clock(t_s: float) -> str:
    s = (EPOCH_S + t_s) % 86400.0
    h, rem = divmod(s, 3600.0)
    m, sec = divmod(rem, 60.0)
    return f"{int(h):02d}{int(m):02d}{sec:05.2f}"


def _coordinate(deg: float, width: int, positive: str, negative: str) -> tuple[str, str]:
    hemisphere = positive if deg >= 0 else negative
    deg = abs(deg)
    whole = int(deg)
    minutes = (deg - whole) * 60.0
    return f"{whole:0{width}d}{minutes:09.6f}", hemisphere


def sentences(sample: SensorSample, home: Home, fix: bool = True, satellites: int = 12) -> list[str]:
    """GGA and RMC for one sample, each ending in CRLF, checksums included."""
    n, e, d = sample.position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, _ = sample.velocity_ned_m_s
    clock = _clock(sample.t_s)
    lat_s, ns = _coordinate(lat, 2, "N", "S")
    lon_s, ew = _coordinate(lon, 3, "E", "W")
    if not fix:
        lat_s = ns = lon_s = ew = ""
    gga = pynmea2.GGA("GP", "GGA", (
        clock, lat_s, ns, lon_s, ew, "1" if fix else "0", f"{satellites if fix else 0:02d}", "0.8",
        f"{alt:.3f}" if fix else "", "M", "0.0", "M", "", "",
    ))  # fmt: skip
    speed_kn = math.hypot(vn, ve) / KNOT_M_S
    course = math.degrees(math.atan2(ve, vn)) % 360.0
    rmc = pynmea2.RMC("GP", "RMC", (
        clock, "A" if fix else "V", lat_s, ns, lon_s, ew,
        f"{speed_kn:.3f}" if fix else "", f"{course:.2f}" if fix else "", DATE, "", "", "A" if fix else "N",
    ))  # fmt: skip
    return [gga.render(newline=True), rmc.render(newline=True)]
