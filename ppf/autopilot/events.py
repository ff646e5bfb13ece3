"""What the flight computer says, by code: one table for the reference (:mod:`.flight`,
:mod:`.failsafe`) and the compiled flight computer (:mod:`.compiled`), which reports codes
from inside its compiled step and turns them into text only when they are read.

Each code's text may use one integer argument (a segment number) and the configuration (the
failsafes' settings).
"""

from __future__ import annotations

from ppf.protocol.severity import CRITICAL, INFO

from .config import FlightConfig

# The flight computer's own events (time-stamped) ...
NOT_FINITE, NO_MISSION, SEGMENT_STARTED, MISSION_COMPLETE, CONTROL_ACTIVE = 1, 2, 3, 4, 5
# ... and the vehicle-time failsafes' (reported after them, without a time).
GPS_BACK, GPS_LOST, BELOW_FLOOR, ABOVE_FLOOR = 11, 12, 13, 14
FIRST_FAILSAFE = GPS_BACK


#: Each code's severity and text (``str.format`` with ``arg`` and ``cfg``, the FlightConfig).
TEXTS: dict[int, tuple[int, str]] = {
    NOT_FINITE: (INFO, "measurement not finite: neutral command"),
    NO_MISSION: (INFO, "auto: no mission loaded: idle"),
    SEGMENT_STARTED: (INFO, "segment {arg} started"),
    MISSION_COMPLETE: (INFO, "mission complete: holding"),
    CONTROL_ACTIVE: (INFO, "control active"),
    GPS_BACK: (INFO, "GPS back: controllers restarted, mission resumed"),
    GPS_LOST: (CRITICAL, "GPS lost {cfg.fs_gps_timeout_s:g} s: neutral brakes, {cfg.fs_level_thrust_N:g} N"),
    BELOW_FLOOR: (CRITICAL, "below the altitude floor {cfg.fs_alt_floor_m:g} m: full thrust"),
    ABOVE_FLOOR: (INFO, "above the altitude floor again: mission resumed"),
}


def text(code: int, cfg: FlightConfig, arg: int = 0) -> tuple[int, str]:
    """(MAV_SEVERITY, text) of event ``code``."""
    severity, template = TEXTS[code]
    return severity, template.format(arg=arg, cfg=cfg)
