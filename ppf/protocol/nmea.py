"""NMEA 0183 GPS on a serial line, both ways: GGA and RMC as the paper's semi-physical rig fed them.

- Encoding (:func:`sentences`, the SITL's GPS): GGA (fix, position with 6 decimals of minutes,
  ~2 mm — 4 decimals would be ~0.19 m —, altitude AMSL, satellites) and RMC (speed and course
  over ground) through pynmea2. The clock is sim time from a fixed epoch (2026-06-01 12:00:00
  UTC at t = 0), so a run is reproducible.
- Decoding (:class:`NmeaReader`, the autopilot's GPS input): text in any chunking, checksums
  checked; a sentence with a bad checksum or a malformed one is counted and skipped, never
  fatal. GGA gives the fix and the position (altitude AMSL → height above home), RMC speed and
  course over ground. A GGA and an RMC with the same time stamp make one complete *epoch*
  (:attr:`NmeaReader.epochs`), whatever order they come in: a lockstep autopilot waits for one
  per fix it is owed. A burst repeated with the same time stamp (a GPS, or a held SITL tick,
  saying its fix again) is not a new epoch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pynmea2

from ppf.missions.geo import Home

KNOT_M_S = 1852.0 / 3600.0
EPOCH_S = 12 * 3600.0  # sim t = 0 is 12:00:00 UTC
DATE = "010626"  # ddmmyy

Vector3 = tuple[float, float, float]


# ---- encoding (the GPS) -----------------------------------------------------------------------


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


def sentences(
    t_s: float,
    position_ned_m: Vector3,
    velocity_ned_m_s: Vector3,
    home: Home,
    fix: bool = True,
    satellites: int = 12,
) -> list[str]:
    """GGA and RMC for one fix at sim time ``t_s``, each ending in CRLF, checksums included."""
    n, e, d = position_ned_m
    lat, lon, alt = home.to_global(n, e, d)
    vn, ve, _ = velocity_ned_m_s
    clock = _clock(t_s)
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


# ---- decoding (the autopilot) ----------------------------------------------------------------


@dataclass
class NmeaFix:
    """The latest position and velocity from NMEA, in the local frame."""

    position_ned_m: tuple[float, float, float] | None = None
    velocity_ne_m_s: tuple[float, float] | None = None
    quality: int = 0
    satellites: int = 0


@dataclass
class NmeaReader:
    """Feeds NMEA text (any chunking) and keeps the latest fix; bad sentences are counted."""

    home: Home | None  # None until known: a GGA then gives no position (it is about the home)
    fix: NmeaFix
    sentences: int = 0
    checksum_errors: int = 0
    parse_errors: int = 0
    epochs: int = 0  # GGA + RMC pairs of one time stamp, each stamp counted once
    updates: int = 0  # sentences that changed the fix
    _buffer: str = ""
    _stamps: dict = field(default_factory=dict)  # sentence type → its latest time stamp
    _epoch_stamp: object = None  # the time stamp of the latest epoch

    def set_home(self, home: Home | None) -> None:
        """A new home: the position from before it was about the old one, so it is dropped."""
        if home != self.home:
            self.home = home
            self.fix.position_ned_m = None

    def feed(self, text: str) -> int:
        """Take bytes as text; returns how many GGA fixes it completed."""
        self._buffer += text
        *lines, self._buffer = self._buffer.split("\n")
        if len(self._buffer) > 1024:  # no line end in a kilobyte: not NMEA
            self._buffer, self.parse_errors = "", self.parse_errors + 1
        fixes = 0
        for line in lines:
            line = line.strip()
            if not line.startswith("$"):
                continue
            try:
                msg = pynmea2.parse(line, check=True)
            except pynmea2.ChecksumError:
                self.checksum_errors += 1
                continue
            except (pynmea2.ParseError, ValueError, TypeError):
                self.parse_errors += 1
                continue
            self.sentences += 1
            fixes += self._use(msg)
        return fixes

    def _use(self, msg) -> int:
        kind = type(msg).__name__
        if kind in ("GGA", "RMC"):
            self._stamps[kind] = msg.timestamp
            other = self._stamps.get("RMC" if kind == "GGA" else "GGA")
            if other is not None and other == msg.timestamp:
                self._stamps.clear()
                if msg.timestamp != self._epoch_stamp:
                    self.epochs += 1
                    self._epoch_stamp = msg.timestamp
        f = self.fix
        if isinstance(msg, pynmea2.GGA):
            f.quality = int(msg.gps_qual or 0)
            f.satellites = int(msg.num_sats or 0)
            if f.quality <= 0 or msg.altitude is None or self.home is None:
                return 0
            f.position_ned_m = self.home.to_local(msg.latitude, msg.longitude, float(msg.altitude))
            self.updates += 1
            return 1
        if isinstance(msg, pynmea2.RMC) and msg.status == "A" and msg.spd_over_grnd is not None:
            speed = float(msg.spd_over_grnd) * KNOT_M_S
            course = math.radians(float(msg.true_course or 0.0))
            f.velocity_ne_m_s = (speed * math.cos(course), speed * math.sin(course))
            self.updates += 1
        return 0
