"""The autopilot as a ground station sees it: the vehicle on the GCS link.

Owns the GCS link's side of the conversation (sysid 1, compid 1, MAV_TYPE_PARAFOIL):

- the heartbeat, with the mode in PX4's custom-mode encoding (:mod:`ppf.protocol.modes`) and
  the armed flag;
- arming, as PX4 and ArduPilot arm: disarmed is motor off and brakes neutral (mode idle);
  arming runs the checks of :meth:`GcsServer.arming_problem` and a failing one is named;
  AUTO, HOLD and RTL from disarmed are refused unless ARMING_REQUIRE is 0 (then they arm);
  disarming is refused in flight unless forced. The first arming starts START_DELAY;
- COMMAND_LONG / COMMAND_INT: mode changes (DO_SET_MODE, MISSION_START, NAV_LOITER_UNLIM = hold,
  NAV_RETURN_TO_LAUNCH), DO_SET_MISSION_CURRENT, ARM_DISARM, SET_MESSAGE_INTERVAL,
  REQUEST_MESSAGE, GET_HOME_POSITION; every command addressed to the vehicle gets a COMMAND_ACK,
  a refusal's MAV_RESULT is the one its :class:`~ppf.protocol.results.Refused` carries, and the
  STATUSTEXT that says why names the command; the legacy SET_MODE message is honoured too;
- the status ground stations judge a vehicle by: SYS_STATUS's sensor bits (GPS, attitude, the
  GCS link as the RC receiver, motor outputs, pre-arm check) and EXTENDED_SYS_STATE's landed
  state, so MAVSDK's health, ``is_armable`` and ``in_air`` tell the truth;
- FILE_TRANSFER_PROTOCOL: answered with a NAK (ppf has no MAVLink FTP), so a ground station that
  tries it first (MAVProxy's parameter download) falls back at once instead of timing out;
- parameters (PARAM_REQUEST_LIST / READ / SET, applied to the flight computer in flight; a
  refused value is answered with PARAM_ERROR and the value still in force);
- the mission protocol (:class:`~ppf.autopilot.mission_server.MissionServer`), and what a new,
  cleared or re-pointed mission does to the flight;
- the periodic streams (position, attitude, GPS, VFR_HUD, outputs, controller internals as
  NAMED_VALUE_FLOAT, mission progress, home, and in hold or RTL the loiter's centre as
  POSITION_TARGET_GLOBAL_INT) and every STATUSTEXT, in 50-byte chunks;
- the GCS-loss failsafe's action (the silence itself is watched by
  :class:`~ppf.autopilot.failsafe.LinkWatch`);
- who may command it: only its own ground stations (system ids GCS_SYSID..GCS_SYSID_HI, as
  ArduPilot's SYSID_MYGCS) change anything — commands, parameter sets, mission writes, mode
  changes, a new signing key. Anyone else's are refused (COMMAND_ACK / MISSION_ACK DENIED, a
  PARAM_VALUE with the value kept) and reported; only its own GCS's messages keep the GCS-loss
  failsafe quiet. Reads (heartbeat and streams, parameter and mission download) stay open to
  any observer; with signing on, the link drops what is not signed before it gets here.

Messages in, messages out; the wall clock (``now_s``) is passed in for stream periods and link
timing only.
"""

from __future__ import annotations

import math
from collections import deque

from ppf.missions.model import MissionError, command_label
from ppf.protocol import inbound, statustext
from ppf.protocol.dialect import mavlink, message_name, republish
from ppf.protocol.ids import COMPID, SYSID
from ppf.protocol.modes import FLYING_MODES, FORCE_DISARM, Mode, custom_mode, decode_set_mode
from ppf.protocol.parameters import param_name, param_value_message
from ppf.protocol.results import Denied, Refused, Unsupported
from ppf.protocol.sensors import GPS_FIX_3D, home_position_message
from ppf.protocol.severity import INFO, WARNING
from ppf.protocol.topics import GCS_LINK

from .failsafe import LinkWatch
from .flight import NEUTRAL, Command, FlightComputer, Measurement
from .mission_server import MissionServer
from .params import ParamError, Parameters
from .vehicle_state import VehicleState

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
    "EXTENDED_SYS_STATE": 1.0,
    "POSITION_TARGET_GLOBAL_INT": 1.0,  # in hold and RTL only: the loiter's centre
}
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
# On the ground: lower than this above home and slower than this (3-D). A parafoil in flight
# cannot stand still: it flies at its airspeed (trim 8.1 m/s, docs/model.md) and sinks 1.5 m/s
# without thrust, so below 2 m/s near home's height it has landed.
LANDED_HEIGHT_M = 5.0
LANDED_SPEED_M_S = 2.0
# SYS_STATUS: what ppf has. The flight controller's attitude stands for its gyro, accelerometer
# and compass (its AHRS); the GCS link is the only pilot input, so it is the RC receiver.
ATTITUDE_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_AHRS
)
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | ATTITUDE_SENSORS
    | mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
FTP_NAK, FTP_FILE_NOT_FOUND = 129, 10  # MAVLink FTP: the NAK opcode and its "no such file" error
# What only the vehicle's own ground station may send: everything that changes something.
MISSION_WRITES = (
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
)  # fmt: skip
READ_COMMANDS = (
    mavlink.MAV_CMD_REQUEST_MESSAGE,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    mavlink.MAV_CMD_GET_HOME_POSITION,
)


class _NotAvailable(Denied):
    """A message or stream the vehicle does not have yet: DENIED, without a STATUSTEXT (ground
    stations ask for many, as a matter of course)."""


class _NotSent(Unsupported, _NotAvailable):
    """A message ppf never sends: UNSUPPORTED, without a STATUSTEXT."""

    result = mavlink.MAV_RESULT_UNSUPPORTED


class GcsServer:
    """The vehicle on the GCS link. :meth:`on_message` per received message, :meth:`streams`
    in every loop; both return the messages to send."""

    def __init__(
        self,
        fc: FlightComputer,
        state: VehicleState,
        params: Parameters,
        missions: MissionServer,
        watch: LinkWatch,
        drops: inbound.Drops | None = None,
    ) -> None:
        self.fc, self.state, self.params, self.missions, self.watch = fc, state, params, missions, watch
        self.drops = drops or inbound.Drops()  # shared with the vehicle link and the process
        self.echo = None  # a callable(severity, text) that also gets every STATUSTEXT (stderr)
        self.new_keys: list[tuple[bytes, int]] = []  # SETUP_SIGNING accepted: (key, timestamp)
        self.status: deque[tuple[int, str]] = deque(maxlen=64)  # STATUSTEXTs to send
        self.statustexts_sent = 0
        self.reached: set[int] = set()  # items to report with MISSION_ITEM_REACHED
        self.next_stream_s: dict[str, float] = {}
        self.stream_period_override: dict[str, float] = {}
        self.held_for_gcs = False  # the GCS-loss failsafe holds: a GCS that is back resumes
        self.command: Command = NEUTRAL  # the last command sent to the vehicle
        self.armed = False  # a restarted autopilot starts disarmed, as PX4 and ArduPilot do
        self.armed_once = False  # START_DELAY counts from the first arming
        self.heartbeat_said: tuple[Mode, bool] | None = None  # (mode, armed) of the last heartbeat
        self.unsupported_said: set[int] = set()  # commands said to be unsupported (once each)
        self.wall_unix_us = 0  # the wall clock at the last streams() (for SYSTEM_TIME on request)
        for note in params.warnings:
            self.say(WARNING, note)
        self._mission_notes()

    def say(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT for the GCS (and the log)."""
        self.status.append((severity, text))
        if self.echo is not None:
            self.echo(severity, text)

    def drop(self, kind: str, reason: str, now_s: float) -> None:
        """Count a GCS-link message dropped or refused; say so at most once a second per kind."""
        line = self.drops.drop(GCS_LINK, kind, reason, now_s)
        if line is not None:
            self.say(WARNING, line)

    def stream_now(self, name: str) -> None:
        """Send stream ``name`` at the next :meth:`streams` (a GCS hears of a change at once)."""
        self.next_stream_s[name] = 0.0

    # ---- input -------------------------------------------------------------------------------------

    def on_message(self, msg, now_s: float) -> list:
        """Take one GCS message; returns messages for the GCS."""
        reason = inbound.check(msg)
        if reason is not None:
            unknown = msg.get_type().startswith("UNKNOWN")
            self.drop("unknown message" if unknown else "out of range", reason, now_s)
            return []
        kind = msg.get_type()
        own = self.fc.config.is_own_gcs(msg.get_srcSystem())
        # The GCS-loss failsafe counts the own ground station's heartbeats only (as ArduPilot's
        # and PX4's): a stream of anything else is no sign that an operator is there.
        heard = own and kind == "HEARTBEAT" and self.watch.heard_gcs(now_s)
        if heard and self.held_for_gcs:  # back: the mode it left
            self.held_for_gcs = False
            self._try(self.set_mode, Mode.AUTO)
        self._link_events()
        target = getattr(msg, "target_system", SYSID)
        if target not in (0, SYSID):
            return []
        if not own and self._writes(msg):
            return self._refuse_stranger(msg, now_s)
        if kind == "SETUP_SIGNING":
            return self._setup_signing(msg, now_s)
        if kind.startswith("MISSION_"):
            if self.state.home is not None:
                self.missions.home = self.state.home  # check uploads against the vehicle's own home
            out = self.missions.handle(msg, now_s)
            self._mission_events()
            return out
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if getattr(msg, "target_component", COMPID) not in (0, COMPID):
                return []
            return self._command(msg)
        if kind.startswith("PARAM_"):
            return self._param(msg)
        if kind == "SET_MODE":
            return self._set_mode_message(msg)
        if kind == "FILE_TRANSFER_PROTOCOL":
            return self._ftp_nak(msg)
        return []

    def _set_mode_message(self, msg) -> list:
        """The legacy SET_MODE: honoured as DO_SET_MODE, and acknowledged as ArduPilot does
        (a COMMAND_ACK whose command is SET_MODE's message id)."""
        mode = decode_set_mode(msg.base_mode, msg.custom_mode, 0)

        def set_mode() -> list:
            if mode is None:
                raise Denied(f"custom mode {msg.custom_mode} is not one of ppf's")
            self.set_mode(mode)
            return []

        result, _ = self._carry_out("SET_MODE", mavlink.MAVLINK_MSG_ID_SET_MODE, set_mode)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        return [mavlink.MAVLink_command_ack_message(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, *src)]

    def _ftp_nak(self, msg) -> list:
        """MAVLink FTP: ppf has no file system to serve, so every request is answered "no such
        file" at once (a ground station then uses the plain protocols)."""
        if msg.target_system not in (0, SYSID) or msg.target_component not in (0, COMPID):
            return []
        request = bytes(msg.payload)
        seq = int.from_bytes(request[0:2], "little")
        reply = bytearray(251)
        reply[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
        reply[2] = request[2]  # the session
        reply[3], reply[4], reply[5] = FTP_NAK, 1, request[3]  # opcode, data size, the request's opcode
        reply[12] = FTP_FILE_NOT_FOUND
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        return [mavlink.MAVLink_file_transfer_protocol_message(0, *src, list(reply))]

    def _writes(self, msg) -> bool:
        """Whether ``msg`` would change anything (only the vehicle's own GCS may send it)."""
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return msg.command not in READ_COMMANDS
        return kind in MISSION_WRITES or kind in ("PARAM_SET", "SETUP_SIGNING", "SET_MODE")

    def _refuse_stranger(self, msg, now_s: float) -> list:
        """A write from a system that is not the vehicle's GCS: DENIED, and reported."""
        kind, src = msg.get_type(), (msg.get_srcSystem(), msg.get_srcComponent())
        ids = self.fc.config.gcs_sysids
        allowed = f"{ids[0]}..{ids[-1]}"
        self.drop("stranger's write", f"{kind} from sysid {src[0]} (GCS_SYSID {allowed})", now_s)
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            command = msg.command if kind != "SET_MODE" else mavlink.MAVLINK_MSG_ID_SET_MODE
            return [mavlink.MAVLink_command_ack_message(command, mavlink.MAV_RESULT_DENIED, 0, 0, *src)]
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return []  # no transfer of theirs to answer (their MISSION_COUNT was refused)
        if kind in MISSION_WRITES:
            mission_type = getattr(msg, "mission_type", 0)
            return [mavlink.MAVLink_mission_ack_message(*src, mavlink.MAV_MISSION_DENIED, mission_type)]
        if kind == "PARAM_SET":
            name = param_name(msg.param_id)
            return [self._param_value(name)] if name in self.params.names else []
        return []

    def _setup_signing(self, msg, now_s: float) -> list:
        """A new signing key: taken only over a link already signed, in a signed message (a key
        sent in the clear is no secret), never the all-zero "signing off"."""
        key = bytes(msg.secret_key)
        if not getattr(msg, "_signed", False):
            self.drop("unsigned SETUP_SIGNING", "SETUP_SIGNING: refused, the link is not signed", now_s)
            return []
        if not any(key):
            self.say(WARNING, "SETUP_SIGNING: refused to turn signing off (restart without a key)")
            return []
        self.new_keys.append((key, int(msg.initial_timestamp)))
        self.say(INFO, "signing key changed by the ground station")
        return []

    def _try(self, action, *args) -> str | None:
        """Run a mode change; the reason it was refused, or None."""
        try:
            action(*args)
        except (Refused, MissionError) as exc:
            return str(exc)
        return None

    # ---- missions ----------------------------------------------------------------------------------

    def poll_missions(self, now_s: float) -> list:
        """The mission server's timers (requests asked again, an upload cancelled, the final
        ACK's repeats); what it says on the way goes out as STATUSTEXT at once."""
        out = self.missions.poll(now_s)
        self._mission_notes()
        return out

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
                    error = self._try(self.set_mode, Mode.HOLD)
                    self.say(
                        WARNING,
                        "mission cleared in flight: "
                        + ("holding here" if error is None else f"cannot hold ({error}): idle"),
                    )
                else:  # PX4's rule: the item being flown goes on if the new mission has it
                    first = self.continue_at(self.fc.mission_item, self.fc.mission_done)
                    error = self._try(self.start_mission, first)
                    if error:
                        self.say(WARNING, f"new mission not started: {error}; holding")
                        self._try(self.set_mode, Mode.HOLD)
                    else:
                        self.say(INFO, f"new mission in flight: continuing at item {first}")
            elif event == "current" and self.fc.mode is Mode.AUTO:
                error = self._try(self.start_mission, self.missions.current)
                if error:
                    self.say(WARNING, f"set current: {error}")

    def continue_at(self, item: int, done: bool) -> int:
        """The item a mission replaced in auto is flown from: the one being flown (``item``),
        if the new mission has it and the old one had not ended; else the first."""
        return item if not done and 0 <= item < len(self.missions.items) else 0

    # ---- modes -------------------------------------------------------------------------------------

    def _position(self) -> Measurement:
        """The vehicle's latest measurement; Refused (not yet) without a home or a position."""
        if self.state.home is None:
            raise Refused("no home position from the vehicle yet")
        m = self.state.measurement()
        if m is None:
            raise Refused("no position from the vehicle yet")
        return m

    def start_mission(self, first: int = 0) -> None:
        """Build the path from the vehicle's position and fly it from item ``first``."""
        if not self.missions.items:
            raise Refused("no mission loaded")
        m = self._position()
        self._armed_for(Mode.AUTO)
        self.fc.start_mission(self.missions.items, self.state.home, first, m)
        self.missions.progress(first)

    # ---- arming ------------------------------------------------------------------------------------

    def arming_problem(self) -> str | None:
        """Why the vehicle cannot be armed now (the first failing check), or None: a flight
        controller that talks, a home, a 3D GPS fix with a fresh position, an attitude."""
        v, cfg = self.state, self.fc.config
        if v.time_ms < 0:
            return "no telemetry from the flight controller"
        if self.watch.vehicle_lost:
            return "vehicle link lost"
        if v.home is None:
            return "no home position"
        if v.gps_fix_type < GPS_FIX_3D:
            return f"GPS: no 3D fix (fix type {v.gps_fix_type})"
        m = v.measurement()
        if m is None:
            return "no position" if v.position_ned_m is None else "no attitude from the flight controller"
        if not m.finite():
            return "position or attitude not a number"
        if m.position_age_s > cfg.fs_gps_timeout_s:
            return f"GPS: position {m.position_age_s:.1f} s old (FS_GPS_TIMEOUT {cfg.fs_gps_timeout_s:g} s)"
        return None

    def arm(self) -> None:
        """Arm after the checks; Refused naming the failing one. The first arming starts the
        START_DELAY; the mode stays what it was (idle until a mode is chosen)."""
        if self.armed:
            return
        problem = self.arming_problem()
        if problem is not None:
            raise Refused(f"arming refused: {problem}")
        self.armed = True
        delay = self.fc.config.startup_delay_s
        if self.armed_once or not delay:
            self.say(INFO, "armed")
        else:
            self.say(INFO, f"armed: control starts {delay:g} s from now (START_DELAY)")
        if not self.armed_once:
            self.armed_once = True
            self.fc.restart_start_delay()

    def disarm(self, force: bool = False) -> None:
        """Disarm: motor off, brakes neutral (idle). In flight only ``force``d, as PX4 and
        ArduPilot: a vehicle in the air stays armed unless the pilot insists."""
        if not self.armed:
            return
        if not force and self.landed_state() == mavlink.MAV_LANDED_STATE_IN_AIR:
            raise Denied(f"in flight: disarming needs force (param2 = {FORCE_DISARM})")
        self.fc.set_mode(Mode.IDLE)
        self.armed = False
        self.say(INFO if not force else WARNING, "disarmed" + (" (forced)" if force else ""))

    def landed_state(self) -> int:
        """MAV_LANDED_STATE from the height above home and the speed (UNDEFINED without them)."""
        m = self.state.measurement()
        if m is None or not m.finite():
            return mavlink.MAV_LANDED_STATE_UNDEFINED
        speed = math.sqrt(sum(v * v for v in m.velocity_ned_m_s))
        if -m.position_ned_m[2] < LANDED_HEIGHT_M and speed < LANDED_SPEED_M_S:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def _armed_for(self, mode: Mode) -> None:
        """A flying mode from disarmed: refused while ARMING_REQUIRE is 1, else arm first."""
        if self.armed or mode not in FLYING_MODES:
            return
        if self.fc.config.arming_require:
            raise Denied(f"{mode.value}: disarmed, arm first (or ARMING_REQUIRE 0)")
        self.arm()

    def set_mode(self, mode: Mode) -> None:
        """Switch to ``mode``; Refused (with its MAV_RESULT) if it cannot begin."""
        self._armed_for(mode)
        if mode is Mode.AUTO:  # resume at the current item; a finished mission starts over
            if self.fc.mode is Mode.AUTO and not self.fc.mission_done:
                return  # already flying it (a GCS retry): do not restart the item
            self.start_mission(0 if self.fc.mission_done else self.missions.current)
            return
        m = None
        if mode in (Mode.HOLD, Mode.RTL):
            if self.fc.mode is mode:
                return  # a GCS retry: the loiter already placed stays where it is
            m = self._position()
        self.fc.set_mode(mode, m)
        self.say(INFO, f"mode {mode.value}")

    # ---- commands ----------------------------------------------------------------------------------

    def _carry_out(self, label: str, key: int, action) -> tuple[int, list]:
        """Run a request's ``action``: (its MAV_RESULT, the messages it answers with). A refusal
        is said as "LABEL refused: why"; an unsupported one once per ``key``; one for what the
        vehicle has not got yet (asked for as a matter of course) only in the ACK."""
        try:
            return mavlink.MAV_RESULT_ACCEPTED, action()
        except MissionError as exc:  # a mission that cannot be flown from here (yet)
            self.say(WARNING, f"{label} refused: {exc}")
            return Refused.result, []
        except Refused as exc:
            if isinstance(exc, _NotAvailable):
                pass
            elif isinstance(exc, Unsupported):
                if key not in self.unsupported_said:  # once each: ground stations try many on connect
                    self.unsupported_said.add(key)
                    self.say(INFO, f"{label} is not supported")
            else:
                self.say(WARNING, f"{label} refused: {exc}")
            return exc.result, []

    def _command(self, msg) -> list:
        c = msg.command
        result, extra = self._carry_out(command_label(c), c, lambda: self._run_command(msg))
        ack = mavlink.MAVLink_command_ack_message(
            c, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        return [ack, *extra]

    def _run_command(self, msg) -> list:
        """Carry out one command; the messages it answers with besides the ACK."""
        c = msg.command
        if c in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            if c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
                wanted = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            else:
                wanted = int(msg.param1) if math.isfinite(msg.param1) else -1
            return self._requested_message(wanted)
        if c == mavlink.MAV_CMD_GET_HOME_POSITION:  # deprecated, still sent by MAVProxy
            return self._requested_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = decode_set_mode(msg.param1, msg.param2, msg.param3)
            if mode is None:
                raise Denied("unsupported mode")
            self.set_mode(mode)
        elif c == mavlink.MAV_CMD_MISSION_START:
            first = int(msg.param1) if math.isfinite(msg.param1) and msg.param1 >= 0 else 0
            self.start_mission(first if first < len(self.missions.items) else 0)
        elif c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(msg.param1) if math.isfinite(msg.param1) else -1
            ok = self.missions.set_current(seq)
            self._mission_events()
            if not ok:
                raise Refused(f"item {seq} is not in the mission")
        elif c == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            self.set_mode(Mode.HOLD)
        elif c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(Mode.RTL)
        elif c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1:
                self.arm()
            elif msg.param1 == 0:
                self.disarm(force=msg.param2 == FORCE_DISARM)
            else:
                raise Denied(f"param1 {msg.param1:g}: 1 arms, 0 disarms")
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_interval(msg.param1, msg.param2)
        else:
            raise Unsupported(command_label(c))
        return []

    def _set_interval(self, msg_id: float, interval_us: float) -> None:
        name = message_name(msg_id)
        if name not in STREAMS_S or not math.isfinite(interval_us):
            raise _NotAvailable(f"no stream of message {msg_id:g}")
        if interval_us == -1:  # off
            self.next_stream_s[name] = math.inf
        elif interval_us == 0:  # back to the default rate
            self.stream_period_override.pop(name, None)
            self.next_stream_s.pop(name, None)
        elif interval_us > 0:
            self.stream_period_override[name] = max(interval_us / 1e6, MIN_STREAM_PERIOD_S)
            self.next_stream_s.pop(name, None)
        else:
            raise _NotAvailable(f"interval {interval_us:g} µs")

    def _requested_message(self, msg_id: int) -> list:
        """The message REQUEST_MESSAGE asks for: UNSUPPORTED for one ppf never sends, DENIED
        (quietly) for one it has nothing for yet (HOME_POSITION before a home)."""
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [
                mavlink.MAVLink_autopilot_version_message(
                    CAPABILITIES, VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
                )
            ]
        name = message_name(msg_id)
        if name not in STREAMS_S:
            raise _NotSent(f"message {msg_id}" + (f" ({name})" if name else "") + " is not sent by ppf")
        reply = self._stream(name, self.wall_unix_us)
        if not reply:
            raise _NotAvailable(f"no {name} yet")
        return reply[:1] if name != "NAMED_VALUE_FLOAT" else reply

    # ---- parameters --------------------------------------------------------------------------------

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
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if name not in p.names:
                self.say(WARNING, f"PARAM_SET {name}: no such parameter")
                return [self._param_error(src, name, -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)]
            out = []
            try:
                config = p.set(name, msg.param_value)
                self.fc.reconfigure(config)
            except (ParamError, ValueError) as exc:
                self.say(WARNING, f"parameter refused: {exc}")
                error = mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
                out.append(self._param_error(src, name, p.index(name), error))
            for note in p.warnings:
                self.say(WARNING, note)
            p.warnings.clear()
            return [*out, self._param_value(name)]  # the value now in force, accepted or not
        return []

    @staticmethod
    def _param_error(src: tuple[int, int], name: str, index: int, error: int):
        """PARAM_ERROR: a PARAM_SET refused, said at once (MAVSDK reports it instead of waiting
        for a value that will not come)."""
        return mavlink.MAVLink_param_error_message(*src, name.encode(), index, error)

    def _param_value(self, name: str):
        p = self.params
        return param_value_message(name, p.value(name), p.index(name), len(p.names))

    # ---- streams -----------------------------------------------------------------------------------

    def heartbeat(self):
        mode = self.fc.mode
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if mode is not Mode.IDLE:
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        if self.watch.vehicle_lost:  # flying blind: say so in every heartbeat
            state = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, base, custom_mode(mode), state, 3
        )

    def sys_status(self):
        """SYS_STATUS: every sensor ppf has is present; motor outputs are enabled while armed;
        health from the telemetry (GPS: a 3D fix, fresh; attitude: one that is a number; RC: the
        own GCS heard within FS_GCS_TIMEOUT; motors: the flight controller heard; pre-arm: the
        arming checks pass)."""
        v, cfg = self.state, self.fc.config
        enabled = SENSORS if self.armed else SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        # No geofence, so none is breached: MAVProxy reads a clear health bit as a breach.
        healthy = mavlink.MAV_SYS_STATUS_GEOFENCE
        m = v.measurement()
        if m is not None and v.gps_fix_type >= GPS_FIX_3D and m.position_age_s <= cfg.fs_gps_timeout_s:
            healthy |= mavlink.MAV_SYS_STATUS_SENSOR_GPS
        if v.attitude_rad is not None and all(map(math.isfinite, v.attitude_rad)):
            healthy |= ATTITUDE_SENSORS
        if self.watch.last_gcs_s is not None and not self.watch.gcs_lost:
            healthy |= mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        if v.time_ms >= 0 and not self.watch.vehicle_lost:
            healthy |= mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if self.armed or self.arming_problem() is None:
            healthy |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
        return mavlink.MAVLink_sys_status_message(SENSORS, enabled, healthy, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0)

    def loiter_target(self, t_ms: int) -> list:
        """POSITION_TARGET_GLOBAL_INT, position only: the centre of the circle HOLD or RTL flies
        (as ArduPilot and PX4 report their loiter's), its height above home; nothing in the
        other modes. The radius is HOLD_RADIUS's when the circle was placed."""
        loiter, home = self.fc.own_loiter(), self.state.home
        if loiter is None or home is None:
            return []
        lat, lon, _ = home.to_global(*loiter.center_ne, 0.0)
        only_position = (
            mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
        )
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        return [
            mavlink.MAVLink_position_target_global_int_message(
                t_ms, frame, only_position, round(lat * 1e7), round(lon * 1e7), loiter.start_alt_m,
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            )
        ]  # fmt: skip

    def home_position(self):
        h = self.state.home
        return None if h is None else home_position_message(h, max(0, self.state.time_ms) * 1000)

    def _link_events(self) -> None:
        for severity, text in self.watch.events:
            self.say(severity, text)
        self.watch.events.clear()

    def streams(self, now_s: float, wall_unix_us: int) -> list:
        """The periodic GCS messages due at wall time ``now_s``."""
        self.wall_unix_us = wall_unix_us
        target = self.watch.check(self.fc.config, now_s, self.fc.mode)
        if target is not None:
            error = self._try(self.set_mode, target)
            if error is not None:
                self.say(WARNING, f"GCS failsafe: cannot {target.value}: {error}")
            self.held_for_gcs = error is None and target is Mode.HOLD  # a hold resumes; an RTL does not
        self._link_events()
        out = []
        while self.status:
            severity, text = self.status.popleft()
            self.statustexts_sent += 1
            out += statustext.chunks(severity, text, self.statustexts_sent % 65535 + 1)
        for done in sorted(self.reached):
            out.append(mavlink.MAVLink_mission_item_reached_message(done))
        self.reached.clear()
        said = (self.fc.mode, self.armed)
        if said != self.heartbeat_said:  # a mode change or an arming is heard at once, not within 1 s
            self.heartbeat_said = said
            self.stream_now("HEARTBEAT")
        for name, period in STREAMS_S.items():
            period = self.stream_period_override.get(name, period)
            if now_s < self.next_stream_s.get(name, 0.0):
                continue
            self.next_stream_s[name] = now_s + period
            out += self._stream(name, wall_unix_us)
        return out

    def _stream(self, name: str, wall_unix_us: int) -> list:
        v = self.state
        t_ms = max(0, v.time_ms)
        if name == "HEARTBEAT":
            return [self.heartbeat()]
        if name == "SYS_STATUS":
            return [self.sys_status()]
        if name == "EXTENDED_SYS_STATE":
            vtol = mavlink.MAV_VTOL_STATE_UNDEFINED
            return [mavlink.MAVLink_extended_sys_state_message(vtol, self.landed_state())]
        if name == "SYSTEM_TIME":
            return [mavlink.MAVLink_system_time_message(wall_unix_us, t_ms)]
        if name == "MISSION_CURRENT":
            return [self.missions.mission_current()]
        if name == "HOME_POSITION":
            home = self.home_position()
            return [] if home is None else [home]
        if self.watch.vehicle_lost:  # no telemetry rather than old telemetry passed off as new
            return []
        if name == "POSITION_TARGET_GLOBAL_INT":
            return self.loiter_target(t_ms)
        if name in ("GLOBAL_POSITION_INT", "ATTITUDE", "GPS_RAW_INT"):
            last = v.last.get(name)  # what the flight controller said, under our own ids
            return [] if last is None else [republish(last)]
        m = v.measurement()
        if m is None or not m.finite():
            return []
        _, _, d = m.position_ned_m
        vn, ve, vd = m.velocity_ned_m_s
        yaw = m.attitude_rad[2]
        c = self.command
        left, right, thrust_N = c.delta_left, c.delta_right, c.thrust_N
        thrust_max = self.fc.config.thrust_max_N
        if name == "VFR_HUD":
            throttle = round(100 * thrust_N / thrust_max)
            heading = round(math.degrees(yaw)) % 360
            return [mavlink.MAVLink_vfr_hud_message(0.0, math.hypot(vn, ve), heading, throttle, -d, -vd)]
        if name == "SERVO_OUTPUT_RAW":
            pwm = [round(1000 + 1000 * min(1.0, max(0.0, x))) for x in (left, right, thrust_N / thrust_max)]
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
