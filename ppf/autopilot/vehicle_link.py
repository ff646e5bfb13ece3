"""The autopilot's side of the vehicle link: telemetry in, one control step per tick, commands out.

Owns what the autopilot does with what a flight controller (or ``ppf sitl``) sends, and when it
answers:

- One flight controller: the link locks onto the first autopilot that sends a HEARTBEAT (or
  the one with ``vehicle_sysid``) — its system and component id and the address it spoke
  from — and drops everyone else's frames, counted. A vehicle that went silent
  (``fs_vehicle_timeout_s``) may come back from another address (a restarted SITL), with the
  same ids and a HEARTBEAT.
- Telemetry goes into the :class:`~ppf.autopilot.vehicle_state.VehicleState` (after the inbound
  range check); a refused actuator command comes back as a COMMAND_ACK and is reported.
- A control step per vehicle tick: in lockstep at the bundle's end marker (SYSTEM_TIME),
  otherwise when the vehicle time has advanced by a control period (on ATTITUDE). A re-sent
  bundle is answered again, never stepped twice. A vehicle clock that goes back is a reboot
  only once it stays back (:data:`REBOOT_SAMPLES` samples on the new clock): then the
  controllers restart; until then the samples are dropped, so one stray frame never rebuilds
  the flight computer.
- Holds: ``--wait-for-auto`` holds the simulation at its first tick until a mission starts,
  answering that tick with a "holding" HEARTBEAT (:mod:`ppf.protocol.lockstep`) so the SITL
  knows it is held on purpose; with NMEA GPS in lockstep, a tick at which a fix is due waits
  for that fix (or its timeout).
- The actuator command goes out through the chosen backend (:mod:`ppf.protocol.actuators`),
  at most as often as the link carries (a slow radio), except in lockstep, where the line's
  own speed paces the simulation.

Messages in, messages out, the wall clock passed in only for link timing; the flight computer
sees vehicle time only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from ppf.protocol import actuators, inbound
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import VEHICLE
from ppf.protocol.lockstep import holding_heartbeat
from ppf.protocol.modes import Mode
from ppf.protocol.severity import ERROR, INFO, WARNING
from ppf.protocol.topics import VEHICLE_LINK

from .failsafe import LinkWatch
from .flight import NEUTRAL, Command, FlightComputer
from .vehicle_state import VehicleState

Say = Callable[[int, str], None]
# Samples on a clock that went back before it is a reboot: a lockstep SITL re-sends its first
# bundle every second, a Pixhawk sends ATTITUDE at the control rate, so this is 2 s or 60 ms.
REBOOT_SAMPLES = 3
# A vehicle time this far ahead of the last step is believed only once REBOOT_SAMPLES samples
# agree (a link outage of a free-running vehicle); one stray far-future stamp would otherwise
# make every genuine sample after it look like a reboot, and age the position into a failsafe.
JUMP_MS = 10_000
TIMED = ("SYSTEM_TIME", "ATTITUDE", "GLOBAL_POSITION_INT")  # the messages whose time_boot_ms steps


@dataclass
class AutopilotOptions:
    backend: str = "sitl"  # how commands reach the vehicle (ppf.protocol.actuators)
    lockstep: bool = True  # step on the vehicle's bundle end marker (a lockstep SITL)
    wait_for_auto: bool = False  # lockstep: hold the simulation at its first tick until AUTO
    outputs: actuators.OutputMap = field(default_factory=actuators.OutputMap)
    max_command_rate_hz: float = math.inf  # what the link carries (a 57600-baud radio: ~40 sets/s);
    # not applied in lockstep, where the simulation waits for every tick's command set
    nmea_rate_hz: float | None = None  # position from NMEA at this rate: lockstep ticks wait for it
    vehicle_sysid: int | None = None  # lock onto this flight controller; None: the first that heartbeats


class VehicleLink:
    """One vehicle. :meth:`on_message` per received message; :meth:`resume` after anything that
    may release a held tick; the NMEA reader calls :meth:`nmea_epoch` / :meth:`nmea_timeout`."""

    def __init__(
        self,
        fc: FlightComputer,
        state: VehicleState,
        watch: LinkWatch,
        say: Say,
        options: AutopilotOptions | None = None,
        after_step: Callable[[], None] = lambda: None,
        drops: inbound.Drops | None = None,
    ) -> None:
        self.fc, self.state, self.watch, self.say = fc, state, watch, say
        self.drops = drops or inbound.Drops()
        self.peer: tuple[int, int] | None = None  # the flight controller's (sysid, compid)
        self.peer_source: object = None  # the address it speaks from (None on a serial line)
        self.behind: list[int] = []  # samples on a clock behind the last step (a reboot?)
        self.ahead: list[int] = []  # samples more than JUMP_MS ahead of it (an outage, or a stray)
        self.options = options or AutopilotOptions()
        self.after_step = after_step  # the autopilot's bookkeeping after each control step
        self.command: Command = NEUTRAL  # the last command sent
        self.reply: list = []  # the last tick's answer (sent again for a re-sent bundle)
        self.last_step_ms = -1
        self.last_command_ms = -(10**9)
        self.pending_tick_ms: int | None = None  # lockstep tick not yet answered
        self.next_nmea_ms = 0.0  # lockstep with NMEA: the vehicle time the next fix is due
        self.nmea_fresh = False  # a complete NMEA fix arrived since the last one was due
        self.nmea_late = 0  # due fixes that never came (stepped without them)
        self.warned_rate = False
        self.command_failures: dict[int, int] = {}

    # ---- input -----------------------------------------------------------------------------------

    def drop(self, kind: str, reason: str, now_s: float | None) -> None:
        """Count a dropped vehicle-link message; say so at most once a second per kind."""
        t_s = now_s if now_s is not None else self.state.time_ms / 1000.0
        line = self.drops.drop(VEHICLE_LINK, kind, reason, t_s)
        if line is not None:
            self.say(WARNING, line)

    def _from_peer(self, msg, now_s: float | None) -> bool:
        """Whether ``msg`` is the flight controller's; locks onto it at its first HEARTBEAT."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        source = getattr(msg, "link_source", None)
        if self.peer is None:
            wanted = self.options.vehicle_sysid
            if msg.get_type() == "HEARTBEAT" and _flight_controller(msg) and wanted in (None, src[0]):
                self.peer, self.peer_source = src, source
                where = "" if source is None else f" at {source[0]}:{source[1]}"
                self.say(INFO, f"vehicle link: flight controller {src[0]}/{src[1]}{where}")
                return True
            self.drop("before the flight controller", f"{msg.get_type()} before its HEARTBEAT", now_s)
            return False
        if src != self.peer:
            who = f"{src[0]}/{src[1]}"
            self.drop("stranger's", f"{msg.get_type()} from {who}, not the flight controller", now_s)
            return False
        if source != self.peer_source:
            if self.watch.vehicle_lost and msg.get_type() == "HEARTBEAT":  # back, from elsewhere
                self.peer_source = source
                self.say(INFO, f"vehicle link: flight controller back at {source}")
                return True
            self.drop("stranger's", f"{msg.get_type()} from {source}, not the flight controller's", now_s)
            return False
        return True

    def on_message(self, msg, now_s: float | None = None) -> list:
        """Take one vehicle message (received at wall time ``now_s``, for the link watchdog);
        returns messages for the vehicle (the actuator command)."""
        kind = msg.get_type()
        if kind.startswith("UNKNOWN"):  # another dialect's (ArduPilot's MEMINFO, say): not ours
            self.drop("unknown message", f"a message common.xml does not define ({kind})", now_s)
            return []
        if not self._from_peer(msg, now_s):
            return []
        if now_s is not None:  # a whole frame from the flight controller: the vehicle is there
            self.watch.heard_vehicle(now_s)
        reason = inbound.check(msg)
        if reason is not None:  # values that cannot be true: the last good ones stay
            self.drop("out of range", reason, now_s)
            return []
        if kind == "COMMAND_ACK":
            self._ack(msg)
            return []
        if kind in TIMED and not self._believable(msg.time_boot_ms, now_s):
            return []
        self.state.update(msg)
        if kind == "SYSTEM_TIME" and self.options.lockstep:
            return self._tick(msg.time_boot_ms)
        period_ms = 1000.0 * self.fc.config.dt_s
        # On the vehicle's own clock: a step per control period of its time, or at once when
        # its time went back (it rebooted: _tick starts afresh).
        if kind == "ATTITUDE" and not self.options.lockstep:
            since_ms = msg.time_boot_ms - self.last_step_ms
            if since_ms >= period_ms - 0.5 or since_ms < 0:
                return self._tick(msg.time_boot_ms)
        return []

    def _ack(self, msg) -> None:
        """A refused actuator command is reported (first, then every 100th), never dropped silently."""
        if msg.result in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS):
            return
        if msg.command not in actuators.COMMANDS:  # a stream or home request: worth a note, once
            if msg.command not in self.command_failures:
                self.command_failures[msg.command] = 1
                self.say(INFO, f"vehicle declined request {msg.command} (MAV_RESULT {msg.result})")
            return
        n = self.command_failures.get(msg.command, 0) + 1
        self.command_failures[msg.command] = n
        if n == 1 or n % 100 == 0:
            self.say(ERROR, f"vehicle refused command {msg.command} (MAV_RESULT {msg.result}), {n} times")

    # ---- ticks and holds ---------------------------------------------------------------------------

    def _believable(self, t_ms: int, now_s: float | None) -> bool:
        """Whether a sample's time may be used: not more than JUMP_MS ahead of the last step,
        unless REBOOT_SAMPLES samples (each at or after the one before) say the clock is there."""
        if self.last_step_ms < 0 or t_ms <= self.last_step_ms + JUMP_MS:
            self.ahead = []
            return True
        if _confirmed(self.ahead, t_ms):
            self.ahead = []
            return True
        self.drop("time jump", f"a sample {t_ms - self.last_step_ms} ms ahead of the last step", now_s)
        return False

    def _rebooted(self, t_ms: int) -> bool:
        """A sample at ``t_ms``, behind the last step: True once the clock has stayed back for
        :data:`REBOOT_SAMPLES` samples (each at or after the one before)."""
        confirmed = _confirmed(self.behind, t_ms)
        if len(self.behind) == 1:
            self.say(WARNING, f"vehicle time went back ({self.last_step_ms} -> {t_ms} ms): a reboot?")
        return confirmed

    def _tick(self, t_ms: int) -> list:
        if t_ms == self.last_step_ms:  # a re-sent bundle: answer again, do not step twice
            return self.reply
        if t_ms > self.last_step_ms:
            self.behind = []
            self._check_rate(t_ms)
        elif not self._rebooted(t_ms):
            return []  # one stray sample is not a reboot: dropped
        else:  # the vehicle rebooted: start the controllers afresh
            self.say(WARNING, f"vehicle rebooted: its time went back ({self.last_step_ms} -> {t_ms} ms)")
            self.behind = []
            self.fc.reboot()
            self.state.time_ms, self.last_step_ms, self.last_command_ms = t_ms, -1, -(10**9)
            self.next_nmea_ms = 0.0  # the SITL's NMEA schedule starts again at t = 0 too
        if self._held_for_auto():  # said to the SITL, which would otherwise think us gone
            self.pending_tick_ms = t_ms
            return [holding_heartbeat()]
        if self._held_for_nmea(t_ms):  # for at most NMEA_WAIT_S: nothing to say
            self.pending_tick_ms = t_ms
            return []
        return self._step(t_ms)

    def _check_rate(self, t_ms: int) -> None:
        """Say once if the vehicle ticks at another period than the control rate."""
        if self.last_step_ms < 0 or self.warned_rate:
            return
        period_ms = 1000.0 * self.fc.config.dt_s
        if abs((t_ms - self.last_step_ms) - period_ms) > 0.5:
            self.warned_rate = True
            gap = t_ms - self.last_step_ms
            self.say(WARNING, f"vehicle ticks every {gap} ms, control at {period_ms:g} ms")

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
        return self.resume()

    def nmea_timeout(self) -> list:
        """The fix a held tick waits for has not come (lost or corrupted): step without it."""
        if not self.waiting_for_nmea:
            return []
        self.nmea_late += 1
        if self.nmea_late == 1 or self.nmea_late % 10 == 0:
            self.say(WARNING, f"NMEA: {self.nmea_late} due fixes missing, stepped without")
        return self._step(self.pending_tick_ms)

    def resume(self) -> list:
        """Answer a held lockstep tick once nothing holds it (flying; the due NMEA fix here)."""
        t_ms = self.pending_tick_ms
        if t_ms is not None and not self._held_for_auto() and not self._held_for_nmea(t_ms):
            return self._step(t_ms)
        return []

    # ---- the step ----------------------------------------------------------------------------------

    def _step(self, t_ms: int) -> list:
        self.pending_tick_ms = None
        if self._nmea_due(t_ms):  # this tick takes the due fix (or goes without it)
            if self.nmea_fresh and self.state.position_time_ms >= 0:
                # The fix is of this tick, whether its sentences came before or after the tick's
                # MAVLink (its arrival stamped it with the latest vehicle time then): its age is 0.
                self.state.position_time_ms = t_ms
            period_ms = 1000.0 / self.options.nmea_rate_hz
            while self.next_nmea_ms <= t_ms + 0.5:
                self.next_nmea_ms += period_ms
            self.nmea_fresh = False
        m = self.state.measurement(t_ms)
        self.command = NEUTRAL if m is None else self.fc.step(m)
        self.last_step_ms = t_ms
        self.after_step()
        o = self.options
        throttled = o.backend != "sitl" and not o.lockstep  # lockstep: the link's own speed paces the sim
        if throttled and (t_ms - self.last_command_ms) < 1000.0 / o.max_command_rate_hz - 0.5:
            return []  # the link cannot carry a command set every tick: the next one goes out later
        self.last_command_ms = t_ms
        c = self.command
        controls = (c.delta_left, c.delta_right, c.thrust_N / self.fc.config.thrust_max_N)
        self.reply = actuators.encode(o.backend, controls, o.outputs, t_ms * 1000, o.lockstep, VEHICLE)
        return self.reply


def _confirmed(evidence: list[int], t_ms: int) -> bool:
    """Add the sample ``t_ms`` to ``evidence`` (samples on a new clock, each at or after the one
    before; one that goes back starts the evidence over): True once there are REBOOT_SAMPLES."""
    if evidence and t_ms < evidence[-1]:
        evidence.clear()
    evidence.append(t_ms)
    return len(evidence) >= REBOOT_SAMPLES


def _flight_controller(msg) -> bool:
    """A HEARTBEAT from an autopilot (not a ground station, a radio or a companion)."""
    return msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and msg.type != mavlink.MAV_TYPE_GCS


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
            *VEHICLE, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, us, 0, 0, 0, 0, 0
        )
        for msg_id, us in wanted
    ]
    legacy = (
        (mavlink.MAV_DATA_STREAM_EXTRA1, rate_hz),  # ATTITUDE
        (mavlink.MAV_DATA_STREAM_POSITION, rate_hz),  # GLOBAL_POSITION_INT
        (mavlink.MAV_DATA_STREAM_EXTENDED_STATUS, 2),  # GPS_RAW_INT, SYS_STATUS
    )
    out += [mavlink.MAVLink_request_data_stream_message(*VEHICLE, stream, rate, 1) for stream, rate in legacy]
    return out


def home_request():
    """MAV_CMD_REQUEST_MESSAGE(HOME_POSITION) for the flight controller."""
    return mavlink.MAVLink_command_long_message(
        *VEHICLE, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0
    )
