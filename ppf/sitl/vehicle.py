"""The simulated flight controller, without I/O: what ``ppf sitl`` is, minus its sockets.

Owns the model run on control ticks (:class:`~sitl.model.Simulator`, wind, sensors), the
MAVLink messages a Pixhawk would send about it, and what it does with what it receives:

- Telemetry per tick, as a *bundle* (lockstep: docs/mavlink.md §3.5): ATTITUDE, GLOBAL_POSITION_INT and
  GPS_RAW_INT when due, SERVO_OUTPUT_RAW, HEARTBEAT, HOME_POSITION, and SYSTEM_TIME last,
  whose ``time_boot_ms`` is the tick's sim time. Rates follow SET_MESSAGE_INTERVAL.
- HIL_ACTUATOR_CONTROLS (the ``sitl`` backend): controls[0..2] = left brake, right brake,
  throttle in 0..1. Out of range → clamped with a warning; NaN → ignored (the last good
  command is kept) with a warning.
- The other actuator paths a real flight controller honours, so every autopilot backend can
  be exercised here: MAV_CMD_DO_SET_SERVO (ArduPilot; servos 1/2/3 = left brake, right brake,
  throttle, PWM 1000–2000 µs), MAV_CMD_DO_SET_ACTUATOR (PX4; p1..p3 in −1..1), and
  RC_CHANNELS_OVERRIDE (channels 1..3 as PWM; 0 and 65535 leave a channel alone). In lockstep
  a tick is answered by HIL_ACTUATOR_CONTROLS echoing its time, or by any of the others once
  all three outputs have been set since the tick's bundle (:attr:`outputs_complete`) — three
  DO_SET_SERVO, or one DO_SET_ACTUATOR or RC_CHANNELS_OVERRIDE.
- COMMAND_LONG: SET_MESSAGE_INTERVAL, REQUEST_MESSAGE; anything else UNSUPPORTED.
- PARAM_*: SIM_WIND_SPD / SIM_WIND_DIR / SIM_WIND_Z (a steady wind added to the scripted one,
  as ArduPilot's SIM_WIND_*: speed m/s, direction the wind blows FROM in degrees, vertical
  m/s positive down), so the wind can change at run time.

The process layer (``sitl.app``) decides when to call :meth:`advance` (lockstep or real time)
and moves the bytes. Everything here runs on sim time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ppf.missions.geo import Home
from ppf.protocol import actuators
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import VEHICLE
from ppf.protocol.parameters import param_name
from ppf.protocol.sensors import (
    attitude_fields,
    global_position_fields,
    gps_raw_fields,
    home_position_message,
    time_boot_ms,
)
from ppf.sitl.model import Params, Simulator

from .sensors import SensorConfig, Sensors

WindFn = Callable[[float, np.ndarray], np.ndarray]

# Default intervals in sim microseconds; 0 = every tick.
DEFAULT_INTERVALS_US = {
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 200_000,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 100_000,
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1_000_000,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2_000_000,
}
MAX_INTERVAL_US = 60_000_000
# Servos 1, 2, 3 are the left brake, the right brake and the throttle, at PWM 1000–2000 µs.
OUTPUTS = actuators.OutputMap()
_ALL_OUTPUTS = (actuators.LEFT, actuators.RIGHT, actuators.THROTTLE)

SIM_PARAMS = {  # name: (default, min, max)
    "SIM_WIND_SPD": (0.0, 0.0, 30.0),
    "SIM_WIND_DIR": (0.0, 0.0, 360.0),
    "SIM_WIND_Z": (0.0, -10.0, 10.0),
}


def command_from_controls(
    controls, thrust_max_N: float, source: str = "HIL_ACTUATOR_CONTROLS"
) -> tuple[tuple[float, float, float], list[str]]:
    """The model's input (δa, δs, T_N) from the three outputs (left brake, right brake, throttle
    in 0..1), and the warnings about them: out of range is clamped. Raises ValueError for a
    non-finite output (the caller keeps its last good command)."""
    left, right, throttle = float(controls[0]), float(controls[1]), float(controls[2])
    isfinite = math.isfinite  # every tick: plain code, no generators
    if not (isfinite(left) and isfinite(right) and isfinite(throttle)):
        raise ValueError(f"{source}: non-finite control ({left}, {right}, {throttle}) ignored")
    warnings = []
    clamped = (min(1.0, max(0.0, left)), min(1.0, max(0.0, right)), min(1.0, max(0.0, throttle)))
    if clamped != (left, right, throttle):
        warnings.append(f"{source}: ({left:.3g}, {right:.3g}, {throttle:.3g}) outside 0..1, clamped")
    left, right, throttle = clamped
    return (right - left, min(left, right), throttle * thrust_max_N), warnings


@dataclass
class VehicleConfig:
    tick_hz: float = 50.0  # control ticks (one lockstep bundle per tick)
    dt_s: float = 0.01  # RK4 step; the tick is a whole number of steps
    gps_fix: bool = True
    satellites: int = 12


class SitlVehicle:
    """Model + wind + sensors + the flight controller's messages, stepped one tick at a time."""

    def __init__(
        self,
        params: Params,
        x0,
        home: Home,
        wind: WindFn | None = None,
        sensors: SensorConfig | None = None,
        config: VehicleConfig | None = None,
        mav: mavlink.MAVLink | None = None,
    ) -> None:
        self.cfg = config or VehicleConfig()
        steps = round(1.0 / (self.cfg.tick_hz * self.cfg.dt_s))
        if steps < 1 or abs(steps * self.cfg.dt_s * self.cfg.tick_hz - 1.0) > 1e-9:
            raise ValueError(
                f"tick rate {self.cfg.tick_hz} Hz must divide the model rate {1 / self.cfg.dt_s:g} Hz"
            )
        self.steps_per_tick = steps
        self.params, self.home = params, home
        self.scripted_wind = wind
        self.sim_params = {name: spec[0] for name, spec in SIM_PARAMS.items()}
        self.sim = Simulator(params, np.asarray(x0, dtype=float), wind=self._wind, dt_s=self.cfg.dt_s)
        self.sensors = Sensors(sensors or SensorConfig(rate_hz=self.cfg.tick_hz))
        self.mav = mav or mavlink.MAVLink(None, *VEHICLE)
        self.intervals_us = dict(DEFAULT_INTERVALS_US)
        self.next_due_us: dict[int, int] = {}
        self.requested: set[int] = set()
        self.command = (0.0, 0.0, 0.0)  # (δa, δs, T_N) applied over the next tick
        self.controls = (0.0, 0.0, 0.0)  # (left, right, throttle) as last received
        self.outputs_set: set[int] = set()  # outputs commanded since the last bundle
        self.tick = 0
        self.warnings: list[str] = []
        self.ground_contact = False
        self.gps_outages: list[tuple[float, float]] = []  # [start, end) in sim s: no fix, no position

    # ---- time --------------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        return self.sim.t_s

    @property
    def time_us(self) -> int:
        return round(self.sim.t_s * 1e6)

    def _wind(self, t_s: float, pos: np.ndarray) -> np.ndarray:
        w = (
            np.zeros(3)
            if self.scripted_wind is None
            else np.asarray(self.scripted_wind(t_s, pos), dtype=float)
        )
        speed = self.sim_params["SIM_WIND_SPD"]
        if speed or self.sim_params["SIM_WIND_Z"]:
            to = math.radians(self.sim_params["SIM_WIND_DIR"]) + math.pi  # blows FROM the direction
            w = w + np.array([speed * math.cos(to), speed * math.sin(to), self.sim_params["SIM_WIND_Z"]])
        return w

    # ---- outgoing ------------------------------------------------------------------------------

    def _due(self, msg_id: int, now: int | None = None) -> bool:
        if msg_id in self.requested:
            self.requested.discard(msg_id)
            return True
        interval = self.intervals_us.get(msg_id, -1)
        if interval < 0:
            return False
        if now is None:
            now = self.time_us
        if now >= self.next_due_us.get(msg_id, 0):
            self.next_due_us[msg_id] = now + interval
            return True
        return False

    def bundle(self) -> list:
        """The messages of the current tick, SYSTEM_TIME last (the lockstep end marker)."""
        self.outputs_set.clear()
        t_s = self.sim.t_s
        t_ms, t_us = time_boot_ms(t_s), round(t_s * 1e6)  # self.time_us, once
        sample = self.sensors.sample(t_s, self.sim.x)
        pos, vel = sample.position_ned_m, sample.velocity_ned_m_s
        due = self._due
        out = []
        if due(mavlink.MAVLINK_MSG_ID_HEARTBEAT, t_us):
            out.append(self.heartbeat())
        if due(mavlink.MAVLINK_MSG_ID_HOME_POSITION, t_us):
            out.append(self.home_position())
        if due(mavlink.MAVLINK_MSG_ID_ATTITUDE, t_us):
            fields = attitude_fields(t_ms, sample.attitude_rad, sample.rates_rad_s)
            out.append(mavlink.MAVLink_attitude_message(**fields))
        fix = self.cfg.gps_fix and not (self.gps_outages and self._in_outage(t_s))
        if due(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, t_us) and fix:
            fields = global_position_fields(t_ms, pos, vel, self.home)
            out.append(mavlink.MAVLink_global_position_int_message(**fields))
        if due(mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, t_us):
            f = gps_raw_fields(t_us, pos, vel, self.home, fix, self.cfg.satellites)
            out.append(mavlink.MAVLink_gps_raw_int_message(**f))
        if due(mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, t_us):
            out.append(self.servo_output_raw())
        out.append(mavlink.MAVLink_system_time_message(0, t_ms))
        return out

    def _in_outage(self, t_s: float) -> bool:
        return any(start <= t_s < end for start, end in self.gps_outages)

    def heartbeat(self):
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_PARAFOIL,
            mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_HIL_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
            0,
            mavlink.MAV_STATE_ACTIVE,
            3,
        )

    def home_position(self):
        return home_position_message(self.home, self.time_us)

    def servo_output_raw(self):
        """The applied outputs as PWM 1000–2000 µs: 1 left brake, 2 right brake, 3 throttle."""
        left, right, thrust = self.sim.actuators
        throttle = thrust / self.params.thrust_max
        pwm = [round(1000 + 1000 * min(1.0, max(0.0, v))) for v in (left, right, throttle)]
        return mavlink.MAVLink_servo_output_raw_message(self.time_us & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0, 0)

    # ---- incoming ------------------------------------------------------------------------------

    @property
    def outputs_complete(self) -> bool:
        """Every output has been commanded since the last bundle: a lockstep tick's answer."""
        return len(self.outputs_set) == 3

    def apply_hil_controls(self, msg) -> None:
        """HIL_ACTUATOR_CONTROLS, every tick: what ``apply(actuators.decode(msg))`` does, without
        building the setting (controls[0..2] set and command all three outputs)."""
        c = msg.controls
        self._set((float(c[0]), float(c[1]), float(c[2])), _ALL_OUTPUTS, "HIL_ACTUATOR_CONTROLS")

    def apply(self, setting: actuators.ActuatorSetting) -> bool:
        """Set the outputs a message commands; NaN → the message is ignored, out of range →
        clamped, each with a warning."""
        controls = list(self.controls)
        for index, value in setting.values.items():
            controls[index] = value
        return self._set(controls, setting.commanded, setting.source)

    def _set(self, controls, commanded: tuple[int, ...], source: str) -> bool:
        try:
            self.command, warnings = command_from_controls(controls, self.params.thrust_max, source)
        except ValueError as exc:
            self.warnings.append(str(exc))
            return False
        left, right, throttle = float(controls[0]), float(controls[1]), float(controls[2])
        self.controls = (min(1.0, max(0.0, left)), min(1.0, max(0.0, right)), min(1.0, max(0.0, throttle)))
        if warnings:
            self.warnings += warnings
        self.outputs_set.update(commanded)
        return True

    def handle(self, msg) -> list:
        """Replies to a message from the autopilot (actuator messages are applied, no reply)."""
        kind = msg.get_type()
        try:
            setting = actuators.decode(msg, OUTPUTS)
        except actuators.ActuatorError:
            return [self._ack(msg, mavlink.MAV_RESULT_DENIED)]
        if setting is not None:
            ok = self.apply(setting)
            if kind != "COMMAND_LONG":
                return []
            return [self._ack(msg, mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED)]
        if kind == "COMMAND_LONG":
            return [self._ack(msg, self._command(msg))]
        if kind == "PARAM_REQUEST_LIST":
            return [self._param_value(name) for name in SIM_PARAMS]
        if kind == "PARAM_REQUEST_READ":
            name = param_name(msg.param_id)
            if name in SIM_PARAMS:
                return [self._param_value(name)]
            if 0 <= msg.param_index < len(SIM_PARAMS):
                return [self._param_value(list(SIM_PARAMS)[msg.param_index])]
        elif kind == "PARAM_SET":
            return self._param_set(msg)
        return []

    def _ack(self, msg, result: int):
        return mavlink.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _command(self, msg) -> int:
        """The MAV_RESULT of a COMMAND_LONG that is not an actuator command."""
        if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = int(msg.param1) if math.isfinite(msg.param1) else -1
            interval = msg.param2
            if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME and math.isfinite(interval):
                return mavlink.MAV_RESULT_ACCEPTED  # sent every tick regardless: the bundle's end marker
            if not math.isfinite(interval) or msg_id not in DEFAULT_INTERVALS_US:
                return mavlink.MAV_RESULT_DENIED
            if interval == -1:
                self.intervals_us[msg_id] = -1
            elif interval == 0:
                self.intervals_us[msg_id] = DEFAULT_INTERVALS_US[msg_id]
            else:
                self.intervals_us[msg_id] = int(min(max(interval, 0), MAX_INTERVAL_US))
            self.next_due_us.pop(msg_id, None)
            return mavlink.MAV_RESULT_ACCEPTED
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(msg.param1) if math.isfinite(msg.param1) else -1
            if msg_id in DEFAULT_INTERVALS_US:
                self.requested.add(msg_id)
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _param_value(self, name: str):
        index = list(SIM_PARAMS).index(name)
        return mavlink.MAVLink_param_value_message(
            name.encode(), self.sim_params[name], mavlink.MAV_PARAM_TYPE_REAL32, len(SIM_PARAMS), index
        )

    def _param_set(self, msg) -> list:
        name = param_name(msg.param_id)
        if name not in SIM_PARAMS:
            return []
        _, low, high = SIM_PARAMS[name]
        value = float(msg.param_value)
        if not (math.isfinite(value) and low <= value <= high):
            self.warnings.append(f"PARAM_SET {name} = {value!r} rejected: outside {low:g}..{high:g}")
        else:
            self.sim_params[name] = value
        return [self._param_value(name)]  # the current value, as the protocol asks on rejection too

    # ---- the model -----------------------------------------------------------------------------

    def warm_up(self) -> None:
        """Run the compiled model once on a scratch copy, so that loading it from numba's cache
        (a few hundred ms) happens before the flight, not in its first tick. The vehicle, its
        wind and its sensors are untouched."""
        from ppf.sitl.model.dynamics import canopy_outputs

        scratch = Simulator(self.params, self.sim.x.copy(), dt_s=self.cfg.dt_s)
        scratch.hold(self.command, self.steps_per_tick)
        canopy_outputs(scratch.x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), self.params)  # the loads' log

    def advance(self) -> None:
        """Integrate one tick with the held command."""
        if self.ground_contact:
            return
        self.sim.hold(self.command, self.steps_per_tick)
        self.tick += 1
        if self.sim.x[2] >= 0.0:  # down ≥ 0: the payload reached the home altitude
            self.ground_contact = True
            self.warnings.append(f"ground contact at t = {self.t_s:.2f} s: the simulation stops")

    def loads(self) -> dict:
        """Joint loads and canopy air data for the log (docs/model.md: F_c on the canopy, c-axes)."""
        from ppf.sitl.model.dynamics import canopy_outputs

        left, right, thrust = self.sim.actuators
        x = self.sim.x
        out = canopy_outputs(
            x, (right - left, min(left, right), thrust), self._wind(self.t_s, x[0:3]), self.params
        )
        fx, fy, fz = (float(v) for v in out["joint_force_c_N"])
        return {
            "joint_force_x_N": fx, "joint_force_y_N": fy, "joint_force_z_N": fz,
            "joint_moment_x_N_m": float(out["m_x_N_m"]), "joint_moment_z_N_m": float(out["m_z_N_m"]),
            "line_tension_N": float(out["line_tension_N"]), "airspeed_m_s": float(out["airspeed_m_s"]),
            "alpha_rad": float(out["alpha_rad"]), "beta_rad": float(out["beta_rad"]),
        }  # fmt: skip

    def truth(self) -> dict:
        """Truth record for the log: both bodies' state, wind, actuators."""
        from ppf.sitl.model.dynamics import STATE_NAMES

        x = self.sim.x
        rec = {name: float(v) for name, v in zip(STATE_NAMES, x, strict=True)}
        w = self._wind(self.t_s, x[0:3])
        rec.update(
            t_s=self.t_s,
            wind_n_m_s=float(w[0]),
            wind_e_m_s=float(w[1]),
            wind_d_m_s=float(w[2]),
            brake_left=float(self.sim.actuators[0]),
            brake_right=float(self.sim.actuators[1]),
            thrust_N=float(self.sim.actuators[2]),
            command_delta_a=self.command[0],
            command_thrust_N=self.command[2],
        )
        return rec
