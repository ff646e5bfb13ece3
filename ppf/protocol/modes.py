"""ppf's flight modes and how MAVLink carries them: PX4's custom-mode encoding, both ways.

A generic autopilot has no mode numbers of its own that ground stations know, so ppf uses
PX4's: the heartbeat's ``custom_mode`` holds the main mode in bits 16–23 and the sub mode in
bits 24–31, and MAV_CMD_DO_SET_MODE carries base mode, main mode and sub mode in param1..3.
MAVSDK decodes and sends a generic autopilot's modes exactly this way, so its
``start_mission``/``pause_mission`` work against ppf.

| ppf mode | PX4 mode | custom_mode |
|---|---|---|
| idle | MANUAL | main 1 |
| auto | AUTO.MISSION | main 4, sub 4 |
| hold | AUTO.LOITER | main 4, sub 3 |
| rtl | AUTO.RTL | main 4, sub 5 |

The heartbeat says MAV_AUTOPILOT_GENERIC, so MAVSDK and QGroundControl treat ppf as what it is
(not as a PX4 with PX4's parameters). MAVProxy and pymavlink name a generic vehicle's modes
from a table keyed by vehicle type, which has no parafoil; pymavlink reads extra tables from
``~/.pymavlink/custom_mode_map.json``, and :func:`pymavlink_mode_map` is ppf's entry for it
(``ppf mavproxy-modes`` writes it). With it, MAVProxy shows :data:`MAVPROXY_NAMES` and its
``mode AUTO``, ``auto``, ``rtl`` and ``loiter`` send DO_SET_MODE with the whole custom mode in
param2, ArduPilot's form, which :func:`decode_set_mode` takes beside PX4's (docs/modes.md).
"""

from __future__ import annotations

import math
from enum import Enum

from .dialect import mavlink


class Mode(str, Enum):
    IDLE = "idle"  # neutral brakes, no thrust; the observers keep running
    AUTO = "auto"  # fly the mission
    HOLD = "hold"  # loiter about where the mode began
    RTL = "rtl"  # return to launch: a line to home, then a loiter about it


FLYING_MODES = (Mode.AUTO, Mode.HOLD, Mode.RTL)  # the modes that fly the vehicle: armed only


FORCE_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight (PX4, ArduPilot)
PX4_MAIN_MANUAL, PX4_MAIN_AUTO = 1, 4
PX4_SUB_LOITER, PX4_SUB_MISSION, PX4_SUB_RTL = 3, 4, 5
_MAIN_SUB = {
    Mode.IDLE: (PX4_MAIN_MANUAL, 0),
    Mode.AUTO: (PX4_MAIN_AUTO, PX4_SUB_MISSION),
    Mode.HOLD: (PX4_MAIN_AUTO, PX4_SUB_LOITER),
    Mode.RTL: (PX4_MAIN_AUTO, PX4_SUB_RTL),
}
CUSTOM_MODES = {mode: (main << 16) | (sub << 24) for mode, (main, sub) in _MAIN_SUB.items()}
_BY_CUSTOM = {code: mode for mode, code in CUSTOM_MODES.items()}
# The names MAVProxy shows and takes (ArduPilot's words for hold and return, which its
# ``loiter`` and ``rtl`` commands type for the user).
MAVPROXY_NAMES = {Mode.IDLE: "IDLE", Mode.AUTO: "AUTO", Mode.HOLD: "LOITER", Mode.RTL: "RTL"}


def custom_mode(mode: Mode) -> int:
    """The heartbeat's ``custom_mode`` for ``mode``."""
    return CUSTOM_MODES[mode]


def mode_of(custom: int) -> Mode | None:
    """The mode a ppf heartbeat's ``custom_mode`` says, or None if it is not one of ours."""
    return _BY_CUSTOM.get(custom)


def set_mode_params(mode: Mode) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE's param1..3 for ``mode``, as MAVSDK sends them."""
    main, sub = _MAIN_SUB[mode]
    return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)


def pymavlink_mode_map() -> dict[str, dict[str, str]]:
    """ppf's entry for pymavlink's ``custom_mode_map.json``: {vehicle type: {custom_mode: name}}."""
    names = {str(CUSTOM_MODES[mode]): name for mode, name in MAVPROXY_NAMES.items()}
    return {str(mavlink.MAV_TYPE_PARAFOIL): names}


def decode_set_mode(base: float, main: float, sub: float) -> Mode | None:
    """The mode MAV_CMD_DO_SET_MODE's param1..3 (or SET_MODE's base and custom mode) ask for,
    or None if not one of ours. param2 is PX4's main mode, with the sub mode in param3 (MANUAL's
    sub mode is ignored, as PX4 does), or the whole custom mode, as ArduPilot's ground stations
    send it (pymavlink with ppf's mode map, :func:`pymavlink_mode_map`)."""
    if not all(math.isfinite(v) and 0 <= v < 2**32 for v in (base, main, sub)):
        return None
    if not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    main_i, sub_i = int(main), int(sub)
    if main_i > 0xFF:  # not a main mode: a whole custom mode
        return mode_of(main_i)
    if main_i == PX4_MAIN_MANUAL:
        return Mode.IDLE
    return next((m for m, ms in _MAIN_SUB.items() if main_i == PX4_MAIN_AUTO and ms == (main_i, sub_i)), None)
