"""Failsafes: what the autopilot does when a sensor, a link or the altitude goes wrong.

Owns the decisions, as a pure state machine fed times and the vehicle state (no clock, no
I/O; vehicle time for the GPS and altitude checks, wall time for the links):

- GPS lost (no 3D fix, or the position older than ``fs_gps_timeout_s``): neutral brakes and
  level-flight thrust (``fs_level_thrust_N``) instead of the controllers' command, a
  STATUSTEXT; when the fix is back, the controllers restart from the new measurement and the
  mission goes on.
- Altitude floor (``fs_alt_floor_m`` > 0): below it, full thrust and neutral brakes until
  ``fs_alt_hysteresis_m`` above it.
- GCS link lost (nothing from the GCS for ``fs_gcs_timeout_s`` after it was heard): keep
  flying the mission, hold or return to launch (``fs_gcs_action``; only from auto). When the GCS
  is back, a hold goes back to the mission; a return to launch carries on (as PX4's and
  ArduPilot's do), until the operator changes the mode.
- Vehicle link lost (nothing for ``fs_vehicle_timeout_s``): a CRITICAL status; the link
  layer keeps listening, so when the vehicle is back it says so and carries on.

Whatever the inputs, the command it returns is finite and within the actuators' ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .flight import Command, FlightConfig, Mode
from .link.decode import VehicleState

INFO, WARNING, CRITICAL = 6, 4, 2  # MAV_SEVERITY


@dataclass
class Failsafes:
    gps_lost: bool = False
    below_floor: bool = False
    gcs_lost: bool = False
    vehicle_lost: bool = False
    last_fix_ms: int | None = None
    last_gcs_s: float | None = None
    last_vehicle_s: float | None = None
    events: list[tuple[int, str]] = field(default_factory=list)

    # ---- vehicle time ---------------------------------------------------------------------------

    def gps_ok(self, cfg: FlightConfig, v: VehicleState, t_ms: int) -> bool:
        """Track the GPS; False while the GPS failsafe is active."""
        fresh = v.position_time_ms >= 0 and t_ms - v.position_time_ms <= 1000.0 * cfg.fs_gps_timeout_s
        if v.gps_fix_type >= 3 and fresh and v.finite():
            self.last_fix_ms = t_ms
            if self.gps_lost:
                self.gps_lost = False
                self.events.append((INFO, "GPS back: controllers restarted, mission resumed"))
            return True
        if self.last_fix_ms is None:  # never had a fix: nothing to fail over from
            return True
        if not self.gps_lost and t_ms - self.last_fix_ms > 1000.0 * cfg.fs_gps_timeout_s:
            self.gps_lost = True
            self.events.append(
                (
                    CRITICAL,
                    f"GPS lost {cfg.fs_gps_timeout_s:g} s: neutral brakes, {cfg.fs_level_thrust_N:g} N",
                )
            )
        return not self.gps_lost

    def gps_command(self, cfg: FlightConfig) -> Command:
        return Command(0.0, 0.0, min(cfg.thrust_max_N, max(0.0, cfg.fs_level_thrust_N)))

    def floor(self, cfg: FlightConfig, height_m: float, command: Command) -> Command:
        """The command, or full thrust and neutral brakes below the altitude floor."""
        if cfg.fs_alt_floor_m <= 0 or not math.isfinite(height_m):
            return command
        if not self.below_floor and height_m < cfg.fs_alt_floor_m:
            self.below_floor = True
            self.events.append((CRITICAL, f"below the altitude floor {cfg.fs_alt_floor_m:g} m: full thrust"))
        elif self.below_floor and height_m > cfg.fs_alt_floor_m + cfg.fs_alt_hysteresis_m:
            self.below_floor = False
            self.events.append((INFO, "above the altitude floor again: mission resumed"))
        return Command(0.0, 0.0, cfg.thrust_max_N) if self.below_floor else command

    # ---- wall time (links) ----------------------------------------------------------------------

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

    def check_links(self, cfg: FlightConfig, now_s: float, mode: Mode) -> Mode | None:
        """Look for silent links. When the GCS has just been declared lost while flying the
        mission (``mode`` auto), the mode ``fs_gcs_action`` asks for (None: carry on)."""
        silent_s = math.inf if self.last_vehicle_s is None else now_s - self.last_vehicle_s
        if not self.vehicle_lost and math.isfinite(silent_s) and silent_s > cfg.fs_vehicle_timeout_s:
            self.vehicle_lost = True
            self.events.append((CRITICAL, f"vehicle link lost ({cfg.fs_vehicle_timeout_s:g} s silent)"))
        if (
            self.last_gcs_s is not None
            and not self.gcs_lost
            and now_s - self.last_gcs_s > cfg.fs_gcs_timeout_s
        ):
            self.gcs_lost = True
            target = (None, Mode.HOLD, Mode.RTL)[cfg.fs_gcs_action] if mode is Mode.AUTO else None
            if target is not None:
                action = "holding" if target is Mode.HOLD else "returning to launch"
            else:
                action = "continuing the mission" if mode is Mode.AUTO else f"staying in {mode.value}"
            self.events.append((WARNING, f"GCS link lost ({cfg.fs_gcs_timeout_s:g} s silent): {action}"))
            return target
        return None
