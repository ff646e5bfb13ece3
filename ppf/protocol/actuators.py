"""Brake and throttle commands on the vehicle link, both ways: per backend, encode and decode.

The autopilot commands three outputs as fractions in 0..1 — left brake, right brake, throttle
(thrust / thrust at full throttle) — and a flight controller takes them in one of four ways
(no single message drives both ArduPilot and PX4, so the backend is a choice):

- ``sitl``: HIL_ACTUATOR_CONTROLS, controls[0..2] in 0..1 (float32), ``time_usec`` echoing the
  tick it answers (``ppf sitl``; PX4's simulator interface reads the same message).
- ``ardupilot``: one COMMAND_LONG MAV_CMD_DO_SET_SERVO per output, p1 servo number, p2 PWM µs
  (ArduPilot, with each SERVOn_FUNCTION 0, 1 or 51–66, or it overrides what we set).
- ``px4``: COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR, p1..p3 in −1..1 (brake 0 → −1, full → +1),
  p4..p6 NaN (unchanged), p7 = 0 (actuator set 1) (PX4 ≥ 1.14, Offboard Actuator Set 1–3).
- ``rc-override``: RC_CHANNELS_OVERRIDE, channels 1..3 as PWM, the rest UINT16_MAX (ignored)
  (ArduPilot, only from its GCS sysid).

:func:`encode` never sends NaN or a value out of range (:func:`sanitize`); :func:`decode`, the
flight controller's side, says which outputs a message commands and to what, and refuses with
:class:`ActuatorError` what a flight controller would answer MAV_RESULT_DENIED. Servo
numbers and the PWM range are an :class:`OutputMap`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .dialect import mavlink
from .ids import VEHICLE
from .sensors import f32

BACKENDS = ("sitl", "ardupilot", "px4", "rc-override")
RC_IGNORE = 65535  # RC_CHANNELS_OVERRIDE: leave this channel alone
RC_RELEASE = 0  # RC_CHANNELS_OVERRIDE: give this channel back to the radio
LEFT, RIGHT, THROTTLE = 0, 1, 2  # output indexes

Controls = tuple[float, float, float]  # (left brake, right brake, throttle), each in 0..1


@dataclass(frozen=True)
class OutputMap:
    """Where each actuator is on the flight controller, and its PWM range."""

    left_servo: int = 1
    right_servo: int = 2
    throttle_servo: int = 3
    pwm_min_us: int = 1000
    pwm_max_us: int = 2000

    def __post_init__(self) -> None:
        servos = self.servos
        if len(set(servos)) != 3 or not all(1 <= s <= 16 for s in servos):
            raise ValueError(f"servo numbers: three different outputs in 1..16, got {servos}")
        if not 500 <= self.pwm_min_us < self.pwm_max_us <= 2500:
            raise ValueError(
                f"PWM range: 500 <= min < max <= 2500 µs, got {self.pwm_min_us}..{self.pwm_max_us}"
            )

    @property
    def servos(self) -> tuple[int, int, int]:
        return (self.left_servo, self.right_servo, self.throttle_servo)

    def pwm(self, fraction: float) -> int:
        return round(self.pwm_min_us + (self.pwm_max_us - self.pwm_min_us) * fraction)

    def fraction(self, pwm_us: float) -> float:
        return (pwm_us - self.pwm_min_us) / (self.pwm_max_us - self.pwm_min_us)


def _fraction(v: float) -> float:
    return min(1.0, max(0.0, v)) if math.isfinite(v) else 0.0


def sanitize(left: float, right: float, throttle: float) -> Controls:
    """The three fractions, never NaN (a non-finite value becomes 0), never out of 0..1."""
    return (_fraction(left), _fraction(right), _fraction(throttle))


_UNUSED = (0.0,) * 13


def hil_controls(controls: Controls) -> list[float]:
    """The 16 HIL_ACTUATOR_CONTROLS values for ``controls`` (the rest 0)."""
    return [*controls, *_UNUSED]


def hil_wire(controls: Controls) -> Controls:
    """``controls`` as HIL_ACTUATOR_CONTROLS carries them (float32): what the SITL receives."""
    return (f32(controls[0]), f32(controls[1]), f32(controls[2]))


def encode(
    backend: str,
    controls: Controls,
    outputs: OutputMap | None = None,
    time_us: int = 0,
    lockstep: bool = False,
    target: tuple[int, int] = VEHICLE,
) -> list:
    """The messages that set ``controls`` through ``backend``."""
    left, right, throttle = sanitize(*controls)
    out = outputs or OutputMap()
    if backend == "sitl":
        flags = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0
        return [
            mavlink.MAVLink_hil_actuator_controls_message(
                time_us, hil_controls((left, right, throttle)), 0, flags
            )
        ]
    if backend == "ardupilot":
        return [
            mavlink.MAVLink_command_long_message(
                *target, mavlink.MAV_CMD_DO_SET_SERVO, 0, servo, out.pwm(value), 0, 0, 0, 0, 0
            )
            for servo, value in zip(out.servos, (left, right, throttle), strict=True)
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
    trailing-zero truncation), for the rate limit of a slow serial link."""
    per_message = {"sitl": 12 + 81, "ardupilot": 3 * (12 + 33), "px4": 12 + 33, "rc-override": 12 + 38}
    return per_message[backend]


# ---- decoding (the flight controller's side) ----------------------------------------------------


class ActuatorError(ValueError):
    """An actuator command a flight controller refuses (MAV_RESULT_DENIED): an output that is
    not wired, a non-finite servo or PWM, an actuator set other than 1."""


@dataclass(frozen=True)
class ActuatorSetting:
    """What one message commands: ``values`` maps output index (LEFT, RIGHT, THROTTLE) to the
    fraction received (not yet range-checked; NaN possible from HIL_ACTUATOR_CONTROLS), and
    ``commanded`` the outputs it counts as commanding (DO_SET_ACTUATOR's NaN leaves an output
    unchanged but still commands it)."""

    source: str
    values: dict[int, float]
    commanded: tuple[int, ...]


# What commands a flight controller's outputs, whichever the backend (SET_ACTUATOR_CONTROL_TARGET
# too, which ppf does not send): only the vehicle's own autopilot may send these.
COMMANDS = (mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_DO_SET_ACTUATOR)
MESSAGES = ("HIL_ACTUATOR_CONTROLS", "RC_CHANNELS_OVERRIDE", "SET_ACTUATOR_CONTROL_TARGET")


def is_command(msg) -> bool:
    """Whether ``msg`` commands actuators (any backend's message or COMMAND_LONG)."""
    kind = msg.get_type()
    return kind in MESSAGES or (kind == "COMMAND_LONG" and msg.command in COMMANDS)


def decode(msg, outputs: OutputMap | None = None) -> ActuatorSetting | None:
    """The outputs ``msg`` sets, or None if it is not an actuator command; ActuatorError for
    one a flight controller would deny."""
    out = outputs or OutputMap()
    kind = msg.get_type()
    if kind == "HIL_ACTUATOR_CONTROLS":
        values = {i: float(c) for i, c in enumerate(msg.controls[:3])}
        return ActuatorSetting("HIL_ACTUATOR_CONTROLS", values, (LEFT, RIGHT, THROTTLE))
    if kind == "RC_CHANNELS_OVERRIDE":
        raw = (msg.chan1_raw, msg.chan2_raw, msg.chan3_raw)
        values = {i: out.fraction(pwm) for i, pwm in enumerate(raw) if pwm not in (RC_RELEASE, RC_IGNORE)}
        return ActuatorSetting("RC_CHANNELS_OVERRIDE", values, tuple(values))
    if kind != "COMMAND_LONG":  # COMMAND_INT has no param5..7: actuators are COMMAND_LONG's
        return None
    if msg.command == mavlink.MAV_CMD_DO_SET_SERVO:
        servo, pwm = msg.param1, msg.param2
        if not (math.isfinite(servo) and math.isfinite(pwm)) or int(servo) not in out.servos:
            raise ActuatorError(f"DO_SET_SERVO {servo:g}: not a wired output, or PWM {pwm!r}")
        index = out.servos.index(int(servo))
        return ActuatorSetting(f"DO_SET_SERVO {int(servo)}", {index: out.fraction(pwm)}, (index,))
    if msg.command == mavlink.MAV_CMD_DO_SET_ACTUATOR:
        if msg.param7 != 0:  # only actuator set 1 is wired
            raise ActuatorError(f"DO_SET_ACTUATOR: actuator set {msg.param7!r} is not wired")
        values = {
            i: (v + 1.0) / 2.0 for i, v in enumerate((msg.param1, msg.param2, msg.param3)) if math.isfinite(v)
        }
        return ActuatorSetting("DO_SET_ACTUATOR", values, (LEFT, RIGHT, THROTTLE))
    return None
