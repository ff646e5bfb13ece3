"""What the ground station knows about the vehicle, as plain Python: MAVLink messages in, state out.

Owns the GCS's picture of one vehicle, independent of any screen or socket:

- Link: heartbeat age, packet loss from MAVLink sequence numbers (per sender), bytes and
  messages received.
- Status: mode name (ppf's idle/auto/hold/rtl from its PX4-style custom mode; pymavlink's
  names for ArduPilot and PX4), armed, system status, GPS fix and satellites.
- Telemetry: position (lat/lon, relative and AMSL altitude), roll, pitch, heading, ground
  speed, climb, landed state (EXTENDED_SYS_STATE), time armed,
  brakes and throttle (SERVO_OUTPUT_RAW), wind and controller internals (NAMED_VALUE_FLOAT),
  with short histories for sparklines, and the track as local north/east metres about home.
- The loiter's centre in hold and RTL (POSITION_TARGET_GLOBAL_INT), forgotten at a mode change.
- Mission progress (MISSION_CURRENT, MISSION_ITEM_REACHED), parameters (PARAM_VALUE: values
  as the vehicle means them; PX4 packs integer parameters bytewise into the float, ArduPilot
  and ppf cast them), and the message list: STATUSTEXT (chunks joined) and the GCS's own
  events, with severities. A vehicle found disarmed or idle in the air (an autopilot that
  restarted, a forced disarm) is said as CRITICAL, once each time it happens.

Time is passed in (``now_s``: the wall clock for a live link, log time for a replay), so a
replay renders the same screens every time.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from pymavlink import mavutil

from ppf.missions.geo import Home
from ppf.protocol import inbound, statustext
from ppf.protocol.dialect import enum_name, mavlink
from ppf.protocol.ids import GCS
from ppf.protocol.modes import mode_of
from ppf.protocol.parameters import param_from_wire, param_name, value_bytes
from ppf.protocol.severity import severity_name

STATE_NAMES = {
    code: entry.name.removeprefix("MAV_STATE_").lower()
    for code, entry in mavlink.enums["MAV_STATE"].items()
    if entry.name != "MAV_STATE_ENUM_END"
}
HISTORY = 120  # samples kept per sparkline (at 5 Hz: the last 24 s)
TRAIL = 3000  # track points kept (at 10 Hz: the last 5 minutes)
INTERNAL_SERIES = ("lat_e1", "lat_sigma", "lat_z3", "alt_e1", "alt_sigma", "alt_z3", "xtrack_m")


@dataclass
class Message:
    t_s: float
    severity: int
    text: str
    source: str  # "vehicle" or "gcs"

    @property
    def severity_name(self) -> str:
        return severity_name(self.severity)


@dataclass
class Param:
    value: float
    index: int
    type: int


MAX_SENDERS = 32  # senders whose sequence numbers are followed for the loss figure


@dataclass
class LinkStats:
    received: int = 0
    lost: int = 0
    bad: int = 0  # frames that failed their checksum or would not parse (from the link)
    last_seq: dict[tuple[int, int], int] = field(default_factory=dict)

    def count(self, sender: tuple[int, int], seq: int) -> None:
        self.received += 1
        last = self.last_seq.get(sender)
        if last is not None:
            gap = (seq - last - 1) % 256
            if gap < 128:  # a larger jump is a restart or reordering, not 128+ lost frames
                self.lost += gap
        elif len(self.last_seq) >= MAX_SENDERS:
            return  # a stream of made-up sender ids must not grow this without end
        self.last_seq[sender] = seq

    @property
    def loss_percent(self) -> float:
        total = self.received + self.lost
        return 100.0 * self.lost / total if total else 0.0


class VehicleModel:
    """The vehicle as the GCS sees it; :meth:`handle` every received message."""

    def __init__(self, gcs_ids: tuple[int, int] = GCS) -> None:
        self.gcs_ids = gcs_ids
        self.target: tuple[int, int] | None = None  # (sysid, compid) of the vehicle, from its heartbeat
        self.link = LinkStats()
        self.drops = inbound.Drops()  # refused frames and impossible telemetry, per kind
        self.last_heartbeat_s: float | None = None
        self.vehicle_type = ""
        self.autopilot = mavlink.MAV_AUTOPILOT_INVALID  # from the heartbeat: whose mode numbers apply
        self.capabilities = 0  # AUTOPILOT_VERSION's, when it has come
        self.mav_type = 0
        self.ppf = False  # a ppf autopilot (MAV_TYPE_PARAFOIL): its mode names and parameters
        self.mode = "—"
        self.armed = False
        self.system_status = "—"
        self.gps_fix = 0
        self.satellites = 0
        self.lat_deg = math.nan
        self.position_time_s: float | None = None  # when the last position came
        self.lon_deg = math.nan
        self.alt_amsl_m = math.nan
        self.alt_rel_m = math.nan
        self.heading_deg = math.nan
        self.roll_deg = math.nan
        self.pitch_deg = math.nan
        self.landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED  # from EXTENDED_SYS_STATE, if sent
        self.armed_since_s: float | None = None  # when the heartbeat first said armed, this arming
        self.armed_s = 0.0  # time armed before the current arming (flight time over re-arms)
        self.unpowered_in_air = False  # disarmed or idle in the air, said once when it starts
        self.ground_speed_m_s = math.nan
        self.climb_m_s = math.nan
        self.brakes = (math.nan, math.nan)  # left, right in 0..1
        self.throttle = math.nan  # 0..1
        self.internals: dict[str, float] = {}
        self.history: dict[str, deque[float]] = {name: deque(maxlen=HISTORY) for name in INTERNAL_SERIES}
        self.home: Home | None = None
        self.trail: deque[tuple[float, float]] = deque(maxlen=TRAIL)
        self.first_ne: tuple[float, float] | None = (
            None  # where the vehicle was first seen (the trail forgets)
        )
        self.loiter_centre: tuple[float, float] | None = None  # (lat, lon) the hold/RTL circles
        self.mission_current = -1
        self.mission_count = 0
        self.reached: set[int] = set()
        self.params: dict[str, Param] = {}
        self.param_count = 0
        self.messages: deque[Message] = deque(maxlen=500)
        self.messages_total = 0  # ever added (the deque keeps the last 500)
        self._statustext = statustext.Joiner()

    # ---- input ------------------------------------------------------------------------------

    def handle(self, msg, now_s: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.link.bad += 1
            return
        header = _header(msg)
        if header is None:
            return
        sender, seq = header
        if sender == self.gcs_ids:
            return
        self.link.count(sender, seq)  # a message we cannot name still has its place in the sequence
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            return
        problem = inbound.check(msg)
        if problem is not None:  # telemetry that cannot be true: dropped, said once a second
            self._dropped(now_s, kind, f"{kind} ({problem})")
            return
        if self.target is None or sender == self.target or kind == "HEARTBEAT":
            handler(msg, now_s)

    def refused(self, now_s: float, kind: str, length: int) -> None:
        """A frame the link refused (bad CRC, unsigned, a replay, MAVLink 1 on a signed link)."""
        self._dropped(now_s, kind, f"a {length}-byte frame: {kind}")

    def _dropped(self, now_s: float, kind: str, reason: str) -> None:
        line = self.drops.drop("vehicle", kind, reason, now_s)
        if line is not None:
            self.event(now_s, line, mavlink.MAV_SEVERITY_WARNING)

    def event(self, now_s: float, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """The GCS's own event (an upload finished, a command refused), for the message list."""
        self.add_message(Message(now_s, severity, text, "gcs"))

    def add_message(self, message: Message) -> None:
        """Append to the message list (the views show what is new by the running total)."""
        self.messages.append(message)
        self.messages_total += 1

    def _on_heartbeat(self, msg, now_s: float) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            return  # another ground station, a gimbal, a companion computer: not the vehicle
        if self.target is None:
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
        elif (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return
        self.last_heartbeat_s = now_s
        was_armed, was_mode = self.armed, self.mode
        self.autopilot, self.mav_type = msg.autopilot, msg.type
        self.ppf = msg.type == mavlink.MAV_TYPE_PARAFOIL
        self.vehicle_type = enum_name("MAV_TYPE", msg.type).lower()
        if self.ppf:
            mode = mode_of(msg.custom_mode)
            mode_name = mode.value if mode is not None else f"custom 0x{msg.custom_mode:08x}"
        else:
            mode_name = mavutil.mode_string_v10(msg)
        if mode_name != self.mode:
            self.loiter_centre = None  # the last mode's: a new hold's centre comes with its target
        self.mode = mode_name
        self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = STATE_NAMES.get(msg.system_status, str(msg.system_status))
        if self.armed and self.armed_since_s is None:
            self.armed_since_s = now_s
        elif not self.armed and self.armed_since_s is not None:
            self.armed_s += max(0.0, now_s - self.armed_since_s)
            self.armed_since_s = None
        self._watch_unpowered(now_s, was_armed, was_mode)

    def in_air(self) -> bool:
        """In the air as the vehicle says (EXTENDED_SYS_STATE), or, from a vehicle that does not
        say, more than 5 m above home and faster than 2 m/s (ppf's own on-ground rule)."""
        if self.landed_state != mavlink.MAV_LANDED_STATE_UNDEFINED:
            return self.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
        return self.alt_rel_m > 5.0 and self.ground_speed_m_s > 2.0  # NaN: False

    def _watch_unpowered(self, now_s: float, was_armed: bool, was_mode: str) -> None:
        """Say once, as CRITICAL, when the vehicle is disarmed or idle in the air: its motor is
        off and its brakes neutral, so it glides down. An autopilot that restarted in flight
        comes back so (and ppf's 1 Hz heartbeat says it within a second of the restart). Only
        a change is said: a vehicle first heard gliding disarmed (a SITL's drop before arming)
        is what the operator expects."""
        unpowered = (not self.armed or self.mode == "idle") and self.in_air()
        was_flying = was_armed and was_mode != "idle"
        if unpowered and not self.unpowered_in_air and was_flying:
            self.internals.clear()  # the controllers that made them are gone (or stopped)
            before = f" (was {was_mode}, armed)"
            state = "disarmed" if not self.armed else self.mode
            self.event(
                now_s,
                f"vehicle {state} in the air{before}: motor off, gliding down — autopilot restarted?",
                mavlink.MAV_SEVERITY_CRITICAL,
            )
        self.unpowered_in_air = unpowered

    def flight_time_s(self, now_s: float) -> float:
        """Time armed so far (over every arming of this session), as QGC's flight time."""
        running = 0.0 if self.armed_since_s is None else max(0.0, now_s - self.armed_since_s)
        return self.armed_s + running

    def _on_gps_raw_int(self, msg, now_s: float) -> None:
        self.gps_fix, self.satellites = msg.fix_type, msg.satellites_visible

    def _on_global_position_int(self, msg, now_s: float) -> None:
        if (msg.lat == 0 and msg.lon == 0) or abs(msg.lat) > 900_000_000 or abs(msg.lon) > 1_800_000_000:
            return  # no fix yet (ArduPilot sends 0, 0) or not a position
        self.position_time_s = now_s
        self.lat_deg, self.lon_deg = msg.lat / 1e7, msg.lon / 1e7
        self.alt_amsl_m, self.alt_rel_m = msg.alt / 1000.0, msg.relative_alt / 1000.0
        self.climb_m_s = -msg.vz / 100.0
        self.ground_speed_m_s = math.hypot(msg.vx, msg.vy) / 100.0
        if msg.hdg != 65535:
            self.heading_deg = msg.hdg / 100.0
        if self.home is None and -89.0 <= self.lat_deg <= 89.0 and -180.0 <= self.lon_deg <= 180.0:
            self.home = Home(self.lat_deg, self.lon_deg, self.alt_amsl_m - self.alt_rel_m)
        if self.home is not None:
            n, e, _ = self.home.to_local(self.lat_deg, self.lon_deg, self.alt_amsl_m)
            self.trail.append((n, e))
            if self.first_ne is None:
                self.first_ne = (n, e)

    def _on_position_target_global_int(self, msg, now_s: float) -> None:
        """The vehicle's position target: in hold or RTL, the centre of the circle it flies."""
        lat, lon = msg.lat_int / 1e7, msg.lon_int / 1e7
        if -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and (lat, lon) != (0.0, 0.0):
            self.loiter_centre = (lat, lon)

    def _on_home_position(self, msg, now_s: float) -> None:
        try:
            home = Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        except ValueError:
            return
        if home != self.home:
            self.home = home
            self.trail.clear()  # the local frame moved: the old trail is in the wrong place
            self.first_ne = None

    def _on_attitude(self, msg, now_s: float) -> None:
        if math.isfinite(msg.yaw):
            self.heading_deg = math.degrees(msg.yaw) % 360.0
        self.roll_deg, self.pitch_deg = math.degrees(msg.roll), math.degrees(msg.pitch)

    def _on_extended_sys_state(self, msg, now_s: float) -> None:
        self.landed_state = msg.landed_state

    def _on_vfr_hud(self, msg, now_s: float) -> None:
        self.ground_speed_m_s, self.climb_m_s = msg.groundspeed, msg.climb

    def _on_servo_output_raw(self, msg, now_s: float) -> None:
        def fraction(pwm: int) -> float:
            return min(1.0, max(0.0, (pwm - 1000) / 1000.0)) if pwm else math.nan

        self.brakes = (fraction(msg.servo1_raw), fraction(msg.servo2_raw))
        self.throttle = fraction(msg.servo3_raw)

    def _on_named_value_float(self, msg, now_s: float) -> None:
        name = msg.name if isinstance(msg.name, str) else msg.name.decode(errors="replace")
        name = name.rstrip("\x00")
        value = float(msg.value)
        self.internals[name] = value
        if name in self.history and math.isfinite(value):  # a sparkline of NaN is not a sparkline
            self.history[name].append(value)

    def _on_mission_current(self, msg, now_s: float) -> None:
        self.mission_current = msg.seq
        total = getattr(msg, "total", 0)  # 0: not said (MAVLink 1, or not supported)
        if total == 65535:  # no mission on the vehicle
            self.mission_count = 0
        elif total:
            self.mission_count = total

    def _on_mission_item_reached(self, msg, now_s: float) -> None:
        self.reached.add(msg.seq)

    def _on_mission_count(self, msg, now_s: float) -> None:
        self.mission_count = msg.count

    @property
    def params_bytewise(self) -> bool:
        """Integer parameters packed bytewise: PX4, or what AUTOPILOT_VERSION says."""
        if self.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return False
        return bool(
            self.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            or self.autopilot == mavlink.MAV_AUTOPILOT_PX4
        )

    def _on_autopilot_version(self, msg, now_s: float) -> None:
        self.capabilities = msg.capabilities

    def _on_param_value(self, msg, now_s: float) -> None:
        value = param_from_wire(msg.param_value, msg.param_type, self.params_bytewise, value_bytes(msg))
        self.params[param_name(msg.param_id)] = Param(value, msg.param_index, msg.param_type)
        self.param_count = msg.param_count

    def _on_statustext(self, msg, now_s: float) -> None:
        """MAVLink 2 chunks are joined (:class:`ppf.protocol.statustext.Joiner`)."""
        for severity, text in self._statustext.feed(msg):
            self.add_message(Message(now_s, severity, text, "vehicle"))

    def _on_command_ack(self, msg, now_s: float) -> None:
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            return  # the session asked, and says which message (GcsSession.handle)
        if msg.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            name = enum_name("MAV_CMD", msg.command)
            result = enum_name("MAV_RESULT", msg.result, prefix="")
            self.event(now_s, f"{name} refused: {result}", mavlink.MAV_SEVERITY_WARNING)

    # ---- views ------------------------------------------------------------------------------

    def heartbeat_age_s(self, now_s: float) -> float:
        return math.inf if self.last_heartbeat_s is None else max(0.0, now_s - self.last_heartbeat_s)

    def connected(self, now_s: float) -> bool:
        return self.heartbeat_age_s(now_s) < 3.0  # three missed 1 Hz heartbeats

    def position_age_s(self, now_s: float) -> float:
        return math.inf if self.position_time_s is None else max(0.0, now_s - self.position_time_s)

    @property
    def wind_ne_m_s(self) -> tuple[float, float] | None:
        if "wind_n" in self.internals and "wind_e" in self.internals:
            return self.internals["wind_n"], self.internals["wind_e"]
        return None

    @property
    def position_ne_m(self) -> tuple[float, float] | None:
        return self.trail[-1] if self.trail else None


def _header(msg) -> tuple[tuple[int, int], int] | None:
    """((sysid, compid), seq) of a decoded message, read from its frame when pymavlink could not
    name the message (its header fields are then unset)."""
    if not msg.get_type().startswith("UNKNOWN"):
        return (msg.get_srcSystem(), msg.get_srcComponent()), msg.get_seq()
    buf = bytes(msg.get_msgbuf() or b"")
    if len(buf) >= 10 and buf[0] == 0xFD:  # MAVLink 2: STX len incompat compat seq sys comp id×3
        return (buf[5], buf[6]), buf[4]
    if len(buf) >= 6 and buf[0] == 0xFE:  # MAVLink 1: STX len seq sys comp id
        return (buf[3], buf[4]), buf[2]
    return None
