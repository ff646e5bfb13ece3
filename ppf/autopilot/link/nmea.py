"""NMEA 0183 GPS input: GGA and RMC lines → the vehicle's position and velocity (local frame).

Owns parsing (pynmea2, checksums checked): a sentence with a bad checksum or a malformed one
is counted and skipped, never fatal; text may arrive in any chunking. GGA gives the fix and
position (altitude AMSL → height above home), RMC speed and course over ground. A GGA and an
RMC with the same time stamp make one complete *epoch* (:attr:`NmeaReader.epochs`), whatever
order they come in: a lockstep autopilot waits for one per fix it is owed. A burst repeated
with the same time stamp (a GPS, or a held SITL tick, saying its fix again) is not a new epoch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pynmea2

from ppf.missions.geo import Home

KNOT_M_S = 1852.0 / 3600.0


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
