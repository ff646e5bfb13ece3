"""The autopilot as a ground station sees it: the vehicle on the GCS link.

Owns the GCS link's side of the conversation (sysid 1, compid 1, MAV_TYPE_PARAFOIL):

- the heartbeat, with the mode in PX4's custom-mode encoding (:mod:`ppf.protocol.modes`);
- COMMAND_LONG / COMMAND_INT: mode changes (DO_SET_MODE, MISSION_START, NAV_LOITER_UNLIM = hold,
  NAV_RETURN_TO_LAUNCH), DO_SET_MISSION_CURRENT, forced disarm, SET_MESSAGE_INTERVAL,
  REQUEST_MESSAGE; every command addressed to the vehicle gets a COMMAND_ACK, and a refusal's
  MAV_RESULT is the one its :class:`~ppf.protocol.results.Refused` carries;
- parameters (PARAM_REQUEST_LIST / READ / SET, applied to the flight computer in flight);
- the mission protocol (:class:`~ppf.autopilot.mission_server.MissionServer`), and what a new,
  cleared or re-pointed mission does to the flight;
- the periodic streams (position, attitude, GPS, VFR_HUD, outputs, controller internals as
  NAMED_VALUE_FLOAT, mission progress, home) and every STATUSTEXT, in 50-byte chunks;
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

from ppf.missions.model import MissionError
from ppf.protocol import inbound, statustext
from ppf.protocol.dialect import mavlink, republish
from ppf.protocol.ids import COMPID, SYSID
from ppf.protocol.modes import Mode, custom_mode, decode_set_mode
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
FORCE_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight
# What only the vehicle's own ground station may send: everything that changes something.
MISSION_WRITES = (
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
)  # fmt: skip
READ_COMMANDS = (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)


class _NotAvailable(Denied):
    """A message or stream the vehicle does not have: DENIED, without a STATUSTEXT (ground
    stations ask for many, as a matter of course)."""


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
        return []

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
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return [mavlink.MAVLink_command_ack_message(msg.command, mavlink.MAV_RESULT_DENIED, 0, 0, *src)]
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
                else:
                    error = self._try(self.start_mission, 0)
                    if error:
                        self.say(WARNING, f"new mission not started: {error}; holding")
                        self._try(self.set_mode, Mode.HOLD)
            elif event == "current" and self.fc.mode is Mode.AUTO:
                error = self._try(self.start_mission, self.missions.current)
                if error:
                    self.say(WARNING, f"set current: {error}")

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
        self.fc.start_mission(self.missions.items, self.state.home, first, m)
        self.missions.progress(first)

    def set_mode(self, mode: Mode) -> None:
        """Switch to ``mode``; Refused (with its MAV_RESULT) if it cannot begin."""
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

    def _command(self, msg) -> list:
        c = msg.command
        extra: list = []
        try:
            extra = self._run_command(msg)
            result = mavlink.MAV_RESULT_ACCEPTED
        except MissionError as exc:  # a mission that cannot be flown from here (yet)
            result = Refused.result
            self.say(WARNING, f"command {c} refused: {exc}")
        except Refused as exc:
            result = exc.result
            if not isinstance(exc, (Unsupported, _NotAvailable)):
                self.say(WARNING, f"command {c} refused: {exc}")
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
            reply = self._requested_message(wanted)
            if reply is None:
                raise _NotAvailable(f"message {msg.param1:g}")
            return [reply]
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
            if msg.param1 == 0 and msg.param2 == FORCE_DISARM:  # forced disarm: neutral outputs
                self.set_mode(Mode.IDLE)
            elif msg.param1 == 0:
                raise Refused(f"disarming in flight needs force (param2 = {FORCE_DISARM})")
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_interval(msg.param1, msg.param2)
        else:
            raise Unsupported(f"command {c}")
        return []

    def _set_interval(self, msg_id: float, interval_us: float) -> None:
        cls = mavlink.mavlink_map.get(int(msg_id)) if math.isfinite(msg_id) else None
        name = cls.msgname if cls is not None else None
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

    def _requested_message(self, msg_id: int):
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mavlink.MAVLink_autopilot_version_message(
                CAPABILITIES, VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self.home_position()
        if msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self.missions.mission_current()
        return None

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
            if name not in p.names:
                self.say(WARNING, f"PARAM_SET {name}: no such parameter")
                return []
            try:
                config = p.set(name, msg.param_value)
                self.fc.reconfigure(config)
            except (ParamError, ValueError) as exc:
                self.say(WARNING, f"parameter refused: {exc}")
            for note in p.warnings:
                self.say(WARNING, note)
            p.warnings.clear()
            return [self._param_value(name)]  # the value now in force, accepted or not
        return []

    def _param_value(self, name: str):
        p = self.params
        return param_value_message(name, p.value(name), p.index(name), len(p.names))

    # ---- streams -----------------------------------------------------------------------------------

    def heartbeat(self):
        mode = self.fc.mode
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if mode is not Mode.IDLE:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        state = mavlink.MAV_STATE_ACTIVE if mode is not Mode.IDLE else mavlink.MAV_STATE_STANDBY
        if self.watch.vehicle_lost:  # flying blind: say so in every heartbeat
            state = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, base, custom_mode(mode), state, 3
        )

    def home_position(self):
        h = self.state.home
        return None if h is None else home_position_message(h, max(0, self.state.time_ms) * 1000)

    def _link_events(self) -> None:
        for severity, text in self.watch.events:
            self.say(severity, text)
        self.watch.events.clear()

    def streams(self, now_s: float, wall_unix_us: int) -> list:
        """The periodic GCS messages due at wall time ``now_s``."""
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
            sensors = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
            healthy = sensors if v.gps_fix_type >= GPS_FIX_3D else mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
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
        if self.watch.vehicle_lost:  # no telemetry rather than old telemetry passed off as new
            return []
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
