"""Actuator backends: how a :class:`~autopilot.flight.Command` goes out on the vehicle link.

Owns the mapping from brake deflections (0..1) and throttle (thrust / thrust_max, 0..1) to
each backend's messages. Pure: message objects out, no I/O; a command is never NaN or out of
range whatever the input (non-finite values become 0, everything is clamped).

- ``sitl``: HIL_ACTUATOR_CONTROLS, controls[0..2] = left brake, right brake, throttle in 0..1
  (the lockstep path of ``ppf sitl``; PX4's simulator interface reads the same message).
- ``ardupilot``: one COMMAND_LONG MAV_CMD_DO_SET_SERVO per output (p1 servo number, p2 PWM µs).
  On the flight controller each servo's SERVOn_FUNCTION must be 0 (disabled), 1 (RCPassThru)
  or 51–66 (RCIN1–16), or ArduPilot overrides what we set.
- ``px4``: COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR, p1..p3 = left, right, throttle in −1..1
  (brake 0 → −1, full → +1), p4..p6 NaN (unchanged), p7 = 0 (actuator set 1). The outputs
  must be assigned to "Offboard Actuator Set 1–3" (PX4 ≥ 1.14).
- ``rc-override``: RC_CHANNELS_OVERRIDE channels 1..3 as PWM, the rest 0 (released)
  or UINT16_MAX (ignored); ArduPilot only takes it from its GCS sysid (SYSID_MYGCS, 255).

Servo numbers, PWM ranges and RC channels are :class:`OutputMap` settings.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from ..flight import Command

BACKENDS = ("sitl", "ardupilot", "px4", "rc-override")
RC_IGNORE = 65535  # RC_CHANNELS_OVERRIDE: leave this channel alone


@dataclass(frozen=True)
class OutputMap:
    """Where each actuator is on the flight controller, and its PWM range."""

    left_servo: int = 1
    right_servo: int = 2
    throttle_servo: int = 3
    pwm_min_us: int = 1000
    pwm_max_us: int = 2000

    def __post_init__(self) -> None:
        servos = (self.left_servo, self.right_servo, self.throttle_servo)
        if len(set(servos)) != 3 or not all(1 <= s <= 16 for s in servos):
            raise ValueError(f"servo numbers: three different outputs in 1..16, got {servos}")
        if not 500 <= self.pwm_min_us < self.pwm_max_us <= 2500:
            raise ValueError(
                f"PWM range: 500 <= min < max <= 2500 µs, got {self.pwm_min_us}..{self.pwm_max_us}"
            )

    def pwm(self, fraction: float) -> int:
        return round(self.pwm_min_us + (self.pwm_max_us - self.pwm_min_us) * fraction)


def fractions(command: Command, thrust_max_N: float) -> tuple[float, float, float]:
    """(left brake, right brake, throttle) in 0..1 — never NaN, never out of range."""
    values = (command.delta_left, command.delta_right, command.thrust_N / thrust_max_N)
    return tuple(min(1.0, max(0.0, v)) if math.isfinite(v) else 0.0 for v in values)  # type: ignore[return-value]


def hil_controls(command: Command, thrust_max_N: float) -> list[float]:
    """The 16 HIL_ACTUATOR_CONTROLS values for ``command``."""
    return [*fractions(command, thrust_max_N), *([0.0] * 13)]


def actuator_messages(
    backend: str,
    command: Command,
    thrust_max_N: float,
    outputs: OutputMap | None = None,
    time_us: int = 0,
    lockstep: bool = False,
    target: tuple[int, int] = (1, 1),
) -> list:
    """The messages that apply ``command`` through ``backend``."""
    left, right, throttle = fractions(command, thrust_max_N)
    out = outputs or OutputMap()
    if backend == "sitl":
        flags = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0
        return [
            mavlink.MAVLink_hil_actuator_controls_message(
                time_us, hil_controls(command, thrust_max_N), 0, flags
            )
        ]
    if backend == "ardupilot":
        return [
            mavlink.MAVLink_command_long_message(
                *target, mavlink.MAV_CMD_DO_SET_SERVO, 0, servo, out.pwm(value), 0, 0, 0, 0, 0
            )
            for servo, value in (
                (out.left_servo, left),
                (out.right_servo, right),
                (out.throttle_servo, throttle),
            )
        ]
    if backend == "px4":
        nan = math.nan
        values = (2 * left - 1, 2 * right - 1, 2 * throttle - 1, nan, nan, nan, 0)
        return [mavlink.MAVLink_command_long_message(*target, mavlink.MAV_CMD_DO_SET_ACTUATOR, 0, *values)]
    if backend == "rc-override":
        channels = [RC_IGNORE] * 18
        channels[0], channels[1], channels[2] = out.pwm(left), out.pwm(right), out.pwm(throttle)
        return [mavlink.MAVLink_rc_channels_override_message(*target, *channels)]
    raise ValueError(f"backend: one of {', '.join(BACKENDS)}, got {backend!r}")


def frame_bytes(backend: str) -> int:
    """Bytes on the wire per command set: an upper bound (MAVLink 2 frames, unsigned, before
    trailing-zero truncation), for the rate limit."""
    per_message = {"sitl": 12 + 81, "ardupilot": 3 * (12 + 33), "px4": 12 + 33, "rc-override": 12 + 38}
    return per_message[backend]
