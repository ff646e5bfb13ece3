"""Failsafes: what the vehicle does when its GPS, its altitude or one of its links goes wrong.

Owns the decisions, as pure state machines fed times (no clock, no I/O):

- :class:`Failsafes`, on vehicle time, inside the flight computer (so an in-process run and
  the MAVLink autopilot run the same ones):
  - GPS lost — no 3D fix, or the position older than ``fs_gps_timeout_s``, for longer than
    ``fs_gps_timeout_s`` since the last good fix: neutral brakes and level-flight thrust
    (``fs_level_thrust_N``) instead of the controllers' command; when the fix is back, the
    controllers restart from the new measurement and the mission goes on.
  - Altitude floor (``fs_alt_floor_m`` > 0): below it, full thrust and neutral brakes until
    ``fs_alt_hysteresis_m`` above it.
- :class:`LinkWatch`, on wall time, beside the links:
  - GCS link lost (nothing from the GCS for ``fs_gcs_timeout_s`` after it was heard): in auto,
    keep flying the mission, hold or return to launch (``fs_gcs_action``). When the GCS is
    back, a hold goes back to the mission; a return to launch carries on (as PX4's and
    ArduPilot's do), until the operator changes the mode.
  - Vehicle link lost (nothing for ``fs_vehicle_timeout_s``): a CRITICAL status; the link
    keeps listening, so when the vehicle is back it says so and carries on.

Whatever the inputs, a command a failsafe gives is finite and within the actuators' ranges.
Times are compared in whole milliseconds, as the vehicle stamps them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ppf.protocol.modes import Mode
from ppf.protocol.sensors import GPS_FIX_3D
from ppf.protocol.severity import CRITICAL, INFO, WARNING

from . import events as ev
from .config import FlightConfig
from .events import text as event

Event = tuple[int, str]  # (MAV_SEVERITY, text)


@dataclass
class Failsafes:
    """The vehicle-time failsafes' state; :attr:`events` collects what they say."""

    gps_lost: bool = False
    below_floor: bool = False
    last_fix_ms: int | None = None
    events: list[Event] = field(default_factory=list)
    _reanchor: bool = False  # the vehicle's clock restarted: the last fix is "now" on the new one

    def clock_restarted(self) -> None:
        """The vehicle rebooted: its times start again. A fix held before counts as held at the
        first tick after (the loss timeout runs from there); a loss goes on until a fix."""
        self._reanchor = True

    def gps_ok(
        self, cfg: FlightConfig, t_ms: int, fix_type: int, position_age_ms: float, finite: bool
    ) -> bool:
        """Track the GPS; False while the GPS failsafe is active."""
        if self._reanchor:
            self._reanchor = False
            if self.last_fix_ms is not None:
                self.last_fix_ms = t_ms
        fresh = position_age_ms <= 1000.0 * cfg.fs_gps_timeout_s
        if fix_type >= GPS_FIX_3D and fresh and finite:
            self.last_fix_ms = t_ms
            if self.gps_lost:
                self.gps_lost = False
                self.events.append(event(ev.GPS_BACK, cfg))
            return True
        if self.last_fix_ms is None:  # never had a fix: nothing to fail over from
            return True
        if not self.gps_lost and t_ms - self.last_fix_ms > 1000.0 * cfg.fs_gps_timeout_s:
            self.gps_lost = True
            self.events.append(event(ev.GPS_LOST, cfg))
        return not self.gps_lost

    def below(self, cfg: FlightConfig, height_m: float) -> bool:
        """Track the altitude floor; True while the floor failsafe is active."""
        if cfg.fs_alt_floor_m <= 0 or not math.isfinite(height_m):
            return False
        if not self.below_floor and height_m < cfg.fs_alt_floor_m:
            self.below_floor = True
            self.events.append(event(ev.BELOW_FLOOR, cfg))
        elif self.below_floor and height_m > cfg.fs_alt_floor_m + cfg.fs_alt_hysteresis_m:
            self.below_floor = False
            self.events.append(event(ev.ABOVE_FLOOR, cfg))
        return self.below_floor


def gcs_loss_action(cfg: FlightConfig, mode: Mode) -> Mode | None:
    """The mode ``fs_gcs_action`` asks for when the GCS is lost in ``mode`` (None: carry on)."""
    return (None, Mode.HOLD, Mode.RTL)[cfg.fs_gcs_action] if mode is Mode.AUTO else None


@dataclass
class LinkWatch:
    """Silence on the GCS and vehicle links, in wall seconds."""

    gcs_lost: bool = False
    vehicle_lost: bool = False
    last_gcs_s: float | None = None
    last_vehicle_s: float | None = None
    events: list[Event] = field(default_factory=list)

    def heard_gcs(self, now_s: float) -> bool:
        """A GCS message arrived; True if that ends a GCS-lost episode."""
        self.last_gcs_s = now_s
        if self.gcs_lost:
            self.gcs_lost = False
            self.events.append((INFO, "GCS link regained"))
            return True
        return False

    def heard_vehicle(self, now_s: float) -> None:
        self.last_vehicle_s = now_s
        if self.vehicle_lost:
            self.vehicle_lost = False
            self.events.append((INFO, "vehicle link regained"))

    def check(self, cfg: FlightConfig, now_s: float, mode: Mode) -> Mode | None:
        """Look for silent links. When the GCS has just been declared lost, the mode the
        GCS-loss action asks for (None: carry on)."""
        silent_s = math.inf if self.last_vehicle_s is None else now_s - self.last_vehicle_s
        if not self.vehicle_lost and math.isfinite(silent_s) and silent_s > cfg.fs_vehicle_timeout_s:
            self.vehicle_lost = True
            self.events.append((CRITICAL, f"vehicle link lost ({cfg.fs_vehicle_timeout_s:g} s silent)"))
        if self.last_gcs_s is None or self.gcs_lost or now_s - self.last_gcs_s <= cfg.fs_gcs_timeout_s:
            return None
        self.gcs_lost = True
        target = gcs_loss_action(cfg, mode)
        if target is not None:
            action = "holding" if target is Mode.HOLD else "returning to launch"
        else:
            action = "continuing the mission" if mode is Mode.AUTO else f"staying in {mode.value}"
        self.events.append((WARNING, f"GCS link lost ({cfg.fs_gcs_timeout_s:g} s silent): {action}"))
        return target
