"""The autopilot without sockets: the flight computer, as a MAVLink vehicle on two links.

Owns what ``ppf autopilot`` does with each message and when it speaks:

- Vehicle link: telemetry in (:class:`~autopilot.link.decode.VehicleState`); a control step
  per vehicle tick — in lockstep at the bundle's end marker (SYSTEM_TIME), otherwise when
  the vehicle time has advanced by a control period — and the actuator command out
  (HIL_ACTUATOR_CONTROLS echoing the tick's time).
- GCS link: the autopilot is the vehicle (sysid 1, compid 1, MAV_TYPE_PARAFOIL). Heartbeat
  with the mode in PX4's custom_mode encoding, AUTOPILOT_VERSION with MISSION_INT,
  COMMAND_ACK for every COMMAND_LONG addressed to it, the mission server, parameters,
  HOME_POSITION, telemetry streams, NAMED_VALUE_FLOAT controller internals, STATUSTEXT.

Every method takes messages and the wall clock (``now_s``, for link timing only) and returns
messages; the process layer (``autopilot.app``) moves bytes and logs. The flight computer
only ever sees vehicle time.
"""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from ppf.missions.model import MissionError, mission_path
from ppf.telemetry.link import param_name, republish

from .failsafe import Failsafes
from .flight import NEUTRAL, Command, FlightComputer, Measurement, Mode
from .link.backends import OutputMap, actuator_messages
from .link.decode import VehicleState
from .mission_server import MissionServer
from .params import ParamError, Parameters

SYSID, COMPID = 1, 1
# PX4's custom_mode encoding (MAVSDK decodes and sends modes this way on a generic autopilot).
PX4_MAIN_MANUAL, PX4_MAIN_AUTO = 1, 4
PX4_SUB_LOITER, PX4_SUB_MISSION, PX4_SUB_RTL = 3, 4, 5
MODE_ENCODING = {
    Mode.IDLE: PX4_MAIN_MANUAL << 16,
    Mode.AUTO: (PX4_MAIN_AUTO << 16) | (PX4_SUB_MISSION << 24),
    Mode.HOLD: (PX4_MAIN_AUTO << 16) | (PX4_SUB_LOITER << 24),
    Mode.RTL: (PX4_MAIN_AUTO << 16) | (PX4_SUB_RTL << 24),
}
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255  # 0.1.0 release, as PX4 packs flight_sw_version

# GCS stream periods in wall seconds (streams carry the latest vehicle-time data).
STREAMS_S = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "SYSTEM_TIME": 1.0,
    "MISSION_CURRENT": 1.0,
    "HOME_POSITION": 5.0,
    "GLOBAL_POSITION_INT": 0.1,
    "ATTITUDE": 0.1,
    "GPS_RAW_INT": 0.5,
    "VFR_HUD": 0.25,
    "SERVO_OUTPUT_RAW": 0.25,
    "NAMED_VALUE_FLOAT": 0.2,
}
ACTUATOR_COMMANDS = (mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_DO_SET_ACTUATOR)
MIN_STREAM_PERIOD_S = 0.01  # 100 Hz per stream at most: a GCS link is not a firehose
INTERNALS = {  # NAMED_VALUE_FLOAT name (≤ 10 chars): FlightComputer.internals() key
    "lat_e1": "lat_e1",
    "lat_sigma": "lat_sigma",
    "lat_z3": "lat_z3",
    "delta_a": "delta_a",
    "alt_e1": "alt_e1",
    "alt_sigma": "alt_sigma",
    "alt_z3": "alt_z3",
    "thrust_N": "thrust_N",
    "xtrack_m": "cross_track_m",
    "alt_ref_m": "alt_ref_m",
    "wind_n": "wind_n_m_s",
    "wind_e": "wind_e_m_s",
}


@dataclass
class AutopilotOptions:
    backend: str = "sitl"  # how commands reach the vehicle (autopilot.link.backends)
    lockstep: bool = True  # step on the vehicle's bundle end marker (a lockstep SITL)
    wait_for_auto: bool = False  # lockstep: hold the simulation at its first tick until AUTO
    outputs: OutputMap = field(default_factory=OutputMap)
    max_command_rate_hz: float = math.inf  # what the link carries (a 57600-baud radio: ~40 sets/s);
    # not applied in lockstep, where the simulation waits for every tick's command set
    nmea_rate_hz: float | None = None  # position from NMEA at this rate: lockstep ticks wait for it


class Autopilot:
    def __init__(
        self,
        params: Parameters | None = None,
        missions: MissionServer | None = None,
        options: AutopilotOptions | None = None,
    ) -> None:
        self.params = params or Parameters()
        self.missions = missions or MissionServer()
        self.options = options or AutopilotOptions()
        self.fc = FlightComputer(self.params.config)
        self.vehicle = VehicleState()
        self.segment_items: tuple[int, ...] = ()
        self.mission_done = False
        self.warned_rate = False
        self.failsafes = Failsafes()
        self.failsafe_active = False  # a failsafe, not the controllers, set the last command
        self.held_for_gcs = False
        self.last_command_ms = -(10**9)
        self.command_failures: dict[int, int] = {}
        self.command: Command = NEUTRAL
        self.last_step_ms = -1
        self.pending_tick_ms: int | None = None  # lockstep tick not yet answered
        self.next_nmea_ms = 0.0  # lockstep with NMEA: the vehicle time the next fix is due
        self.nmea_fresh = False  # a complete NMEA fix arrived since the last one was due
        self.nmea_late = 0  # due fixes that never came (stepped without them)
        self.reply: list = []
        self.next_stream_s: dict[str, float] = {}
        self.stream_period_override: dict[str, float] = {}
        self.status: deque[tuple[int, str]] = deque(maxlen=64)
        self.reached: set[int] = set()
        self.events_seen = 0
        self.statustexts_sent = 0
        self.dropped = 0
        for note in self.params.warnings:
            self.say(mavlink.MAV_SEVERITY_WARNING, note)
        self._mission_notes()

    # ---- status -------------------------------------------------------------------------------

    def say(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT for the GCS (and the log)."""
        self.status.append((severity, text))

    @property
    def mode(self) -> Mode:
        return self.fc.mode

    # ---- vehicle link -------------------------------------------------------------------------

    def on_vehicle(self, msg, now_s: float | None = None) -> list:
        """Take one vehicle message (received at wall time ``now_s``, for the link watchdog);
        returns messages for the vehicle (the actuator command)."""
        if now_s is not None:
            self.failsafes.heard_vehicle(now_s)
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            self.dropped += 1
            return []
        if kind == "COMMAND_ACK":
            self._vehicle_ack(msg)
            return []
        self.vehicle.update(msg)
        if kind == "HOME_POSITION" and self.vehicle.home is not None:
            self.missions.home = self.vehicle.home  # check uploads against the vehicle's own home
        if kind == "SYSTEM_TIME" and self.options.lockstep:
            return self._tick(msg.time_boot_ms)
        period_ms = 1000.0 * self.fc.config.dt_s
        if (
            kind == "ATTITUDE"
            and not self.options.lockstep
            and msg.time_boot_ms - self.last_step_ms >= period_ms - 0.5
        ):
            return self._tick(msg.time_boot_ms)
        return []

    def _vehicle_ack(self, msg) -> None:
        """A refused actuator command is reported (first, then every 100th), never dropped silently."""
        if msg.result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            return
        if msg.command not in ACTUATOR_COMMANDS:  # a stream or home request: worth a note, once
            if msg.command not in self.command_failures:
                self.command_failures[msg.command] = 1
                self.say(
                    mavlink.MAV_SEVERITY_INFO,
                    f"vehicle declined request {msg.command} (MAV_RESULT {msg.result})",
                )
            return
        n = self.command_failures.get(msg.command, 0) + 1
        self.command_failures[msg.command] = n
        if n == 1 or n % 100 == 0:
            self.say(
                mavlink.MAV_SEVERITY_ERROR,
                f"vehicle refused command {msg.command} (MAV_RESULT {msg.result}), {n} times",
            )

    def _tick(self, t_ms: int) -> list:
        if t_ms == self.last_step_ms:  # a re-sent bundle: answer again, do not step twice
            return self.reply
        if t_ms < self.last_step_ms:  # the vehicle rebooted: start the controllers afresh
            self.say(
                mavlink.MAV_SEVERITY_WARNING, f"vehicle time went back ({self.last_step_ms} -> {t_ms} ms)"
            )
            mode = self.fc.mode
            self.fc = FlightComputer(self.fc.config, self.fc.path)
            self.fc.mode = mode if (mode is not Mode.AUTO or self.fc.path is not None) else Mode.IDLE
            self.events_seen, self.vehicle.time_ms, self.last_step_ms = 0, t_ms, -1
        elif self.last_step_ms >= 0 and not self.warned_rate:
            period_ms = 1000.0 * self.fc.config.dt_s
            if abs((t_ms - self.last_step_ms) - period_ms) > 0.5:
                self.warned_rate = True
                gap = t_ms - self.last_step_ms
                self.say(
                    mavlink.MAV_SEVERITY_WARNING, f"vehicle ticks every {gap} ms, control at {period_ms:g} ms"
                )
        if self._held_for_auto() or self._held_for_nmea(t_ms):
            self.pending_tick_ms = t_ms
            return []
        return self._step(t_ms)

    def _held_for_auto(self) -> bool:
        # --wait-for-auto holds only the first tick: later IDLE periods must not freeze the sim.
        o = self.options
        return o.lockstep and o.wait_for_auto and self.fc.mode is Mode.IDLE and self.last_step_ms < 0

    def _nmea_due(self, t_ms: int) -> bool:
        """Lockstep with NMEA: the SITL writes a fix at this tick (its schedule from t = 0)."""
        return (
            self.options.lockstep
            and self.options.nmea_rate_hz is not None
            and t_ms >= self.next_nmea_ms - 0.5
        )

    def _held_for_nmea(self, t_ms: int) -> bool:
        return self._nmea_due(t_ms) and not self.nmea_fresh

    @property
    def waiting_for_nmea(self) -> bool:
        """A lockstep tick is held for its NMEA fix (and for nothing else)."""
        t_ms = self.pending_tick_ms
        return t_ms is not None and not self._held_for_auto() and self._held_for_nmea(t_ms)

    def nmea_epoch(self) -> list:
        """A complete NMEA fix arrived: answer the tick held for it, if any."""
        self.nmea_fresh = True
        return self.resume_lockstep()

    def nmea_timeout(self) -> list:
        """The fix a held tick waits for has not come (lost or corrupted): step without it."""
        if not self.waiting_for_nmea:
            return []
        self.nmea_late += 1
        if self.nmea_late == 1 or self.nmea_late % 10 == 0:
            self.say(
                mavlink.MAV_SEVERITY_WARNING, f"NMEA: {self.nmea_late} due fixes missing, stepped without"
            )
        return self._step(self.pending_tick_ms)

    def _step(self, t_ms: int) -> list:
        self.pending_tick_ms = None
        if self._nmea_due(t_ms):  # this tick takes the due fix (or goes without it)
            period_ms = 1000.0 / self.options.nmea_rate_hz
            while self.next_nmea_ms <= t_ms + 0.5:
                self.next_nmea_ms += period_ms
            self.nmea_fresh = False
        m = self.vehicle.measurement(t_ms)
        cfg, fs = self.fc.config, self.failsafes
        flying = self.fc.control_started and self.fc.mode is not Mode.IDLE
        if m is not None and flying and not fs.gps_ok(cfg, self.vehicle, t_ms):
            self.command, self.failsafe_active = fs.gps_command(cfg), True
        else:
            if self.failsafe_active:  # back from a failsafe: the controllers start afresh
                self.fc.restart_channels(self.command)
                self.failsafe_active = False
            self.command = NEUTRAL if m is None else self.fc.step(m)
        if m is not None and flying:
            self.command = fs.floor(cfg, -m.position_ned_m[2], self.command)
            self.failsafe_active = self.failsafe_active or fs.below_floor
        self._failsafe_events()
        self.last_step_ms = t_ms
        self._collect_events()
        o = self.options
        throttled = o.backend != "sitl" and not o.lockstep  # lockstep: the link's own speed paces the sim
        if throttled and (t_ms - self.last_command_ms) < 1000.0 / o.max_command_rate_hz - 0.5:
            return []  # the link cannot carry a command set every tick: the next one goes out later
        self.last_command_ms = t_ms
        self.reply = actuator_messages(
            o.backend, self.command, self.fc.config.thrust_max_N, o.outputs, t_ms * 1000, o.lockstep
        )
        return self.reply

    def _failsafe_events(self) -> None:
        for severity, text in self.failsafes.events:
            self.say(severity, text)
        self.failsafes.events.clear()

    def _collect_events(self) -> None:
        events = self.fc.events
        for _, text in events[self.events_seen :]:
            self.say(mavlink.MAV_SEVERITY_INFO, text)
        self.events_seen = len(events)
        g = self.fc.last_guidance
        if g is None or not self.segment_items:
            return
        item = self.segment_items[min(g.segment, len(self.segment_items) - 1)]
        if item > self.missions.current and self.fc.mode is Mode.AUTO:
            self.reached.update(range(self.missions.current, item))
            self.missions.progress(item)
            self.next_stream_s["MISSION_CURRENT"] = 0.0  # a GCS hears of the change at once
        if g.finished and not self.mission_done:  # the last item is reached; the flight computer holds
            self.mission_done = True
            self.reached.add(self.segment_items[-1])

    # ---- modes ---------------------------------------------------------------------------------

    def start_mission(self, first: int = 0) -> str | None:
        """Build the path from the vehicle's position and fly it; an error line, or None."""
        if not self.missions.items:
            return "no mission loaded"
        m, error = self._position()
        if m is None:
            return error
        items = self.missions.items[first:]
        try:
            path, owners = mission_path(items, self.vehicle.home, start_ne=m.position_ned_m[:2])
        except MissionError as exc:
            return str(exc)
        self.segment_items = tuple(first + i for i in owners)
        self.mission_done = False
        self.missions.progress(first)
        self.fc.set_mission(path)
        self.fc.set_mode(Mode.AUTO, m)
        self.say(mavlink.MAV_SEVERITY_INFO, f"mission started at item {first}")
        return None

    def _position(self) -> tuple[Measurement | None, str | None]:
        """The vehicle's latest measurement, or None and why (no home yet, no position yet)."""
        if self.vehicle.home is None:
            return None, "no home position from the vehicle yet"
        m = self.vehicle.measurement()
        return m, None if m is not None else "no position from the vehicle yet"

    def set_mode(self, mode: Mode) -> str | None:
        if mode is Mode.AUTO:  # resume at the current item; a finished mission starts over
            if self.fc.mode is Mode.AUTO and not self.mission_done:
                return None  # already flying it (a GCS retry): do not restart the item
            return self.start_mission(0 if self.mission_done else self.missions.current)
        m = None
        if mode in (Mode.HOLD, Mode.RTL):
            if self.fc.mode is mode:
                return None  # a GCS retry: the loiter already placed stays where it is
            m, error = self._position()
            if m is None:
                return error
        self.fc.set_mode(mode, m)
        self.say(mavlink.MAV_SEVERITY_INFO, f"mode {mode.value}")
        return None

    def resume_lockstep(self) -> list:
        """Answer a held lockstep tick once nothing holds it (flying; the due NMEA fix here)."""
        t_ms = self.pending_tick_ms
        if t_ms is not None and not self._held_for_auto() and not self._held_for_nmea(t_ms):
            return self._step(t_ms)
        return []

    # ---- GCS link ------------------------------------------------------------------------------

    def on_gcs(self, msg, now_s: float) -> list:
        """Take one GCS message; returns messages for the GCS."""
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            self.dropped += 1
            return []
        if self.failsafes.heard_gcs(now_s) and self.held_for_gcs:  # back: the mode it left
            self.held_for_gcs = False
            self.set_mode(Mode.AUTO)
        self._failsafe_events()
        target = getattr(msg, "target_system", SYSID)
        if target not in (0, SYSID):
            return []
        if kind.startswith("MISSION_"):
            out = self.missions.handle(msg, now_s)
            self._mission_events()
            return out
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if getattr(msg, "target_component", COMPID) not in (0, COMPID):
                return []
            return self._command(msg)
        if kind.startswith("PARAM_"):
            return self._param(msg)
        return []

    def _mission_notes(self) -> None:
        for severity, note in self.missions.notes:
            self.say(severity, note)
        self.missions.notes.clear()

    def _mission_events(self) -> None:
        self._mission_notes()
        events, self.missions.events = self.missions.events, []
        for event in events:
            if event in ("uploaded", "cleared") and self.fc.mode is Mode.AUTO:
                if event == "cleared":  # as PX4 and ArduPilot do: loiter here, never glide idle
                    self.fc.set_mission(None)
                    error = self.set_mode(Mode.HOLD)
                    self.say(
                        mavlink.MAV_SEVERITY_WARNING,
                        "mission cleared in flight: "
                        + ("holding here" if error is None else f"cannot hold ({error}): idle"),
                    )
                else:
                    error = self.start_mission(0)
                    if error:
                        self.say(mavlink.MAV_SEVERITY_WARNING, f"new mission not started: {error}; holding")
                        self.set_mode(Mode.HOLD)
            elif event == "current" and self.fc.mode is Mode.AUTO:
                error = self.start_mission(self.missions.current)
                if error:
                    self.say(mavlink.MAV_SEVERITY_WARNING, f"set current: {error}")

    def _command(self, msg) -> list:
        c = msg.command
        result = mavlink.MAV_RESULT_ACCEPTED
        extra: list = []
        error: str | None = None
        if c == mavlink.MAV_CMD_REQUEST_MESSAGE or c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            msg_id = (
                int(msg.param1) if c == mavlink.MAV_CMD_REQUEST_MESSAGE and math.isfinite(msg.param1) else 148
            )
            reply = self._requested_message(msg_id)
            if reply is None:
                result = mavlink.MAV_RESULT_DENIED
            else:
                extra.append(reply)
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = _decode_mode(msg.param1, msg.param2, msg.param3)
            error = "unsupported mode" if mode is None else self.set_mode(mode)
        elif c == mavlink.MAV_CMD_MISSION_START:
            first = int(msg.param1) if math.isfinite(msg.param1) and msg.param1 >= 0 else 0
            error = self.start_mission(first if first < len(self.missions.items) else 0)
        elif c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(msg.param1) if math.isfinite(msg.param1) else -1
            if not self.missions.set_current(seq):
                error = f"item {seq} is not in the mission"
            self._mission_events()
        elif c == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            error = self.set_mode(Mode.HOLD)
        elif c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            error = self.set_mode(Mode.RTL)
        elif c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 0 and msg.param2 == 21196:  # forced disarm: neutral outputs
                error = self.set_mode(Mode.IDLE)
            elif msg.param1 == 0:
                error = "disarming in flight needs force (param2 = 21196)"
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(msg.param1, msg.param2)
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        if error is not None:
            result = (
                mavlink.MAV_RESULT_DENIED
                if "unsupported" in error
                else mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            )
            self.say(mavlink.MAV_SEVERITY_WARNING, f"command {c} refused: {error}")
        ack = mavlink.MAVLink_command_ack_message(
            c, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        return [ack, *extra]

    def _set_interval(self, msg_id: float, interval_us: float) -> int:
        cls = mavlink.mavlink_map.get(int(msg_id)) if math.isfinite(msg_id) else None
        name = cls.msgname if cls is not None else None
        if name not in STREAMS_S or not math.isfinite(interval_us):
            return mavlink.MAV_RESULT_DENIED
        if interval_us == -1:  # off
            self.next_stream_s[name] = math.inf
        elif interval_us == 0:  # back to the default rate
            self.stream_period_override.pop(name, None)
            self.next_stream_s.pop(name, None)
        elif interval_us > 0:
            self.stream_period_override[name] = max(interval_us / 1e6, MIN_STREAM_PERIOD_S)
            self.next_stream_s.pop(name, None)
        else:
            return mavlink.MAV_RESULT_DENIED
        return mavlink.MAV_RESULT_ACCEPTED

    def _requested_message(self, msg_id: int):
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mavlink.MAVLink_autopilot_version_message(
                CAPABILITIES, VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self.home_position()
        if msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self.missions.mission_current()
        if msg_id == mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION:
            return mavlink.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)
        return None

    def _param(self, msg) -> list:
        kind = msg.get_type()
        p = self.params
        if kind == "PARAM_REQUEST_LIST":
            return [self._param_value(n) for n in p.names]
        if kind == "PARAM_REQUEST_READ":
            name = param_name(msg.param_id)
            if msg.param_index >= 0:
                if msg.param_index < len(p.names):
                    return [self._param_value(p.names[msg.param_index])]
                return []
            return [self._param_value(name)] if name in p.names else []
        if kind == "PARAM_SET":
            name = param_name(msg.param_id)
            if name not in p.names:
                self.say(mavlink.MAV_SEVERITY_WARNING, f"PARAM_SET {name}: no such parameter")
                return []
            try:
                config = p.set(name, msg.param_value)
                self.fc.reconfigure(config)
            except (ParamError, ValueError) as exc:
                self.say(mavlink.MAV_SEVERITY_WARNING, f"parameter refused: {exc}")
            for note in p.warnings:
                self.say(mavlink.MAV_SEVERITY_WARNING, note)
            p.warnings.clear()
            return [self._param_value(name)]  # the value now in force, accepted or not
        return []

    def _param_value(self, name: str):
        p = self.params
        return mavlink.MAVLink_param_value_message(
            name.encode(), p.value(name), mavlink.MAV_PARAM_TYPE_REAL32, len(p.names), p.index(name)
        )

    # ---- GCS streams ---------------------------------------------------------------------------

    def heartbeat(self):
        mode = self.fc.mode
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if mode is not Mode.IDLE:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        state = mavlink.MAV_STATE_ACTIVE if mode is not Mode.IDLE else mavlink.MAV_STATE_STANDBY
        if self.failsafes.vehicle_lost:  # flying blind: say so in every heartbeat
            state = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, base, MODE_ENCODING[mode], state, 3
        )

    def home_position(self):
        h = self.vehicle.home
        if h is None:
            return None
        return mavlink.MAVLink_home_position_message(
            round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1000), 0.0, 0.0, 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, max(0, self.vehicle.time_ms) * 1000,
        )  # fmt: skip

    def streams(self, now_s: float, wall_unix_us: int) -> list:
        """The periodic GCS messages due at wall time ``now_s``."""
        cfg = self.fc.config
        target = self.failsafes.check_links(cfg, now_s, self.fc.mode)
        if target is not None:
            error = self.set_mode(target)
            if error is not None:
                self.say(mavlink.MAV_SEVERITY_WARNING, f"GCS failsafe: cannot {target.value}: {error}")
            self.held_for_gcs = error is None and target is Mode.HOLD  # a hold resumes; an RTL does not
        self._failsafe_events()
        out = []
        while self.status:
            severity, text = self.status.popleft()
            self.statustexts_sent += 1
            out += _statustext(severity, text, self.statustexts_sent % 65535 + 1)
        for done in sorted(self.reached):
            out.append(mavlink.MAVLink_mission_item_reached_message(done))
        self.reached.clear()
        for name, period in STREAMS_S.items():
            period = self.stream_period_override.get(name, period)
            if now_s < self.next_stream_s.get(name, 0.0):
                continue
            self.next_stream_s[name] = now_s + period
            out += self._stream(name, wall_unix_us)
        return out

    def _stream(self, name: str, wall_unix_us: int) -> list:
        v = self.vehicle
        t_ms = max(0, v.time_ms)
        if name == "HEARTBEAT":
            return [self.heartbeat()]
        if name == "SYS_STATUS":
            sensors = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
            healthy = sensors if v.gps_fix_type >= 3 else mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
            # No geofence, so none is breached: MAVProxy reads a clear health bit as a breach.
            healthy |= mavlink.MAV_SYS_STATUS_GEOFENCE
            return [
                mavlink.MAVLink_sys_status_message(sensors, sensors, healthy, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0)
            ]
        if name == "SYSTEM_TIME":
            return [mavlink.MAVLink_system_time_message(wall_unix_us, t_ms)]
        if name == "MISSION_CURRENT":
            return [self.missions.mission_current()]
        if name == "HOME_POSITION":
            home = self.home_position()
            return [] if home is None else [home]
        if self.failsafes.vehicle_lost:  # no telemetry rather than old telemetry passed off as new
            return []
        if name in ("GLOBAL_POSITION_INT", "ATTITUDE", "GPS_RAW_INT"):
            last = v.last.get(name)  # what the flight controller said, under our own ids
            return [] if last is None else [republish(last)]
        m = v.measurement()
        if m is None:
            return []
        _, _, d = m.position_ned_m
        vn, ve, vd = m.velocity_ned_m_s
        yaw = m.attitude_rad[2]
        if not m.finite():
            return []
        if name == "VFR_HUD":
            throttle = round(100 * self.command.thrust_N / self.fc.config.thrust_max_N)
            heading = round(math.degrees(yaw)) % 360
            return [mavlink.MAVLink_vfr_hud_message(0.0, math.hypot(vn, ve), heading, throttle, -d, -vd)]
        if name == "SERVO_OUTPUT_RAW":
            c = self.command
            throttle = c.thrust_N / self.fc.config.thrust_max_N
            pwm = [
                round(1000 + 1000 * min(1.0, max(0.0, x))) for x in (c.delta_left, c.delta_right, throttle)
            ]
            return [
                mavlink.MAVLink_servo_output_raw_message((t_ms * 1000) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0, 0)
            ]
        if name == "NAMED_VALUE_FLOAT":
            internals = self.fc.internals()
            return [
                mavlink.MAVLink_named_value_float_message(t_ms, key.encode(), float(internals[src]))
                for key, src in INTERNALS.items()
                if math.isfinite(internals.get(src, math.nan))
            ]
        return []


def stream_requests(control_period_s: float) -> list:
    """Ask a flight controller for what the controllers need, at their rate: SET_MESSAGE_INTERVAL
    (MAVLink 2, ArduPilot ≥ 4.0, PX4) and REQUEST_DATA_STREAM for older ArduPilot."""
    period_us = round(control_period_s * 1e6)
    rate_hz = max(1, round(1.0 / control_period_s))
    wanted = (
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, period_us),
        (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, period_us),
        (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 200_000),
        (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 1_000_000),
    )
    out = [
        mavlink.MAVLink_command_long_message(
            1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us, 0, 0, 0, 0, 0
        )
        for msg_id, us in wanted
    ]
    legacy = (
        (mavlink.MAV_DATA_STREAM_EXTRA1, rate_hz),  # ATTITUDE
        (mavlink.MAV_DATA_STREAM_POSITION, rate_hz),  # GLOBAL_POSITION_INT
        (mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, 2),  # GPS_RAW_INT, SYS_STATUS
    )
    out += [mavlink.MAVLink_request_data_stream_message(1, 1, stream, rate, 1) for stream, rate in legacy]
    return out


def home_request():
    """MAV_CMD_REQUEST_MESSAGE(HOME_POSITION) for the flight controller (sysid 1, compid 1)."""
    return mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0
    )


def _statustext(severity: int, text: str, text_id: int) -> list:
    """STATUSTEXT in 50-byte chunks; MAVLink 2's id and chunk_seq let a GCS join them. Every
    chunk but the last is exactly 50 bytes (a shorter one ends the text, as the spec says), so
    a UTF-8 character may straddle two chunks: a GCS joins the bytes before decoding them."""
    data = text.encode("utf-8", "replace")
    if len(data) <= 50:
        return [mavlink.MAVLink_statustext_message(severity, data)]
    chunks = [data[k : k + 50] for k in range(0, len(data), 50)]
    if len(chunks[-1]) == 50:  # a full last chunk has no NUL: an empty chunk ends the text
        chunks.append(b"")
    return [mavlink.MAVLink_statustext_message(severity, c, text_id, k) for k, c in enumerate(chunks)]


def set_mode_params(mode: Mode) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE's param1..3 for ``mode`` in PX4's custom modes, as MAVSDK sends them
    (the inverse of :func:`_decode_mode`)."""
    code = MODE_ENCODING[mode]
    return (
        float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
        float((code >> 16) & 0xFF),
        float((code >> 24) & 0xFF),
    )


def _decode_mode(base: float, main: float, sub: float) -> Mode | None:
    """MAV_CMD_DO_SET_MODE with PX4's custom modes → our mode (None if not one of ours)."""
    if not all(math.isfinite(v) for v in (base, main, sub)):
        return None
    if not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    main, sub = int(main), int(sub)
    if main == PX4_MAIN_AUTO and sub == PX4_SUB_MISSION:
        return Mode.AUTO
    if main == PX4_MAIN_AUTO and sub == PX4_SUB_LOITER:
        return Mode.HOLD
    if main == PX4_MAIN_AUTO and sub == PX4_SUB_RTL:
        return Mode.RTL
    if main == PX4_MAIN_MANUAL:
        return Mode.IDLE
    return None
