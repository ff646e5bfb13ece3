"""``ppf autopilot``: the flight computer as a process between a vehicle and any GCS.

Owns the process: the two links (vehicle: the SITL or a flight controller; GCS: MAVProxy,
MAVSDK, QGroundControl or ``ppf gcs``), one selector loop over both, the state directory
(parameters and the mission persist there and survive a restart), and the MCAP log: every
frame in and out on both links, decoded, plus the controller internals per control step, the
track as foxglove.LocationFix, every STATUSTEXT as a foxglove.Log and the stored mission as a
foxglove.GeoJSON (at start and whenever a GCS replaces or clears it), all stamped with vehicle
(sim) time (docs/logs.md).

The decisions are :class:`ppf.autopilot.core.Autopilot`'s; this module only moves bytes. Every
received frame is handled under one guard — decoded, checked, acted on, answered and logged —
so no frame, and no fault in handling one, ends the process; bytes that are not a frame are
logged as they came and counted. Each loop turn takes a bounded batch from each link, the
vehicle's first, so a flooded GCS link never holds a control tick back; the parameters reach
their file at most once a second. With ``--signing-key`` the GCS link (and with
``--vehicle-signing-key`` the vehicle link) signs every frame and drops what is not signed.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import selectors
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ppf.missions.geojson import mission_geojson
from ppf.protocol import ids, topics
from ppf.protocol.actuators import BACKENDS, OutputMap, frame_bytes
from ppf.protocol.nmea import NmeaFix, NmeaReader
from ppf.protocol.severity import ERROR, WARNING
from ppf.telemetry import TelemetryLog
from ppf.telemetry.schemas import foxglove_level
from ppf.transport import Link, LinkError, reject_kind
from ppf.transport.signing import load_key, write_key

from .config import CONTROLLERS
from .core import Autopilot
from .mission_server import MissionServer
from .params import Parameters
from .vehicle_link import AutopilotOptions, home_request, stream_requests


def default_state_dir() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "ppf"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "autopilot",
        help="the flight computer: flies missions from a GCS on a vehicle (the SITL or a Pixhawk)",
        description="Fly line/arc missions with the LESO + sliding-mode controller. The autopilot is "
        "the vehicle on the GCS link (sysid 1, compid 1) and drives the flight controller on the "
        "vehicle link.",
    )
    p.add_argument("--vehicle", default="udpin:0.0.0.0:14560", help="vehicle link URL (default %(default)s)")
    p.add_argument("--gcs", default="udpout:127.0.0.1:14550", help="GCS link URL (default %(default)s)")
    p.add_argument("--baud", type=int, default=115200, help="serial baud rate of the vehicle link")
    p.add_argument("--controller", choices=CONTROLLERS, help="control law (default: parameter CTRL_TYPE)")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="sitl",
        help="actuator commands: sitl (lockstep HIL_ACTUATOR_CONTROLS, default), ardupilot (DO_SET_SERVO), "
        "px4 (DO_SET_ACTUATOR), rc-override (RC_CHANNELS_OVERRIDE)",
    )
    p.add_argument("--gps-nmea", metavar="PORT", help="position and course from NMEA GGA/RMC on this port")
    p.add_argument("--gps-nmea-baud", type=int, default=115200, help="NMEA port baud rate (default 115200)")
    p.add_argument(
        "--gps-nmea-rate",
        type=float,
        default=1.0,
        metavar="HZ",
        help="NMEA fixes per second; in lockstep each tick a fix is due waits for it (default 1)",
    )
    p.add_argument("--rate", type=float, metavar="HZ", help="control rate (default 50; the paper's rig: 1)")
    p.add_argument(
        "--servos", default="1,2,3", metavar="L,R,T", help="output numbers of left, right, throttle"
    )
    p.add_argument(
        "--pwm", default="1000,2000", metavar="MIN,MAX", help="PWM range in µs (default 1000,2000)"
    )
    p.add_argument(
        "--state-dir", metavar="DIR", help=f"parameters and mission (default {default_state_dir()})"
    )
    p.add_argument("--log", metavar="MCAP", help="log file (default: STATE_DIR/logs/autopilot-<time>.mcap)")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument(
        "--log-epoch-ns",
        type=int,
        metavar="NS",
        help="the Unix time (ns) the log stamps sim time 0 as (default: when the log opens; ppf fly "
        "gives the SITL the same, so both logs line up)",
    )
    p.add_argument(
        "--lockstep",
        action=argparse.BooleanOptionalAction,
        help="step on the vehicle's bundle end marker and answer every tick, as a lockstep ppf sitl "
        "expects (default: on for --backend sitl, off for the hardware backends)",
    )
    p.add_argument(
        "--vehicle-sysid",
        type=int,
        metavar="N",
        help="the flight controller's system id (default: the first autopilot that heartbeats)",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="sign the GCS link with this key file (ppf signing-key FILE) and drop unsigned frames",
    )
    p.add_argument(
        "--vehicle-signing-key",
        metavar="FILE",
        help="sign the vehicle link too (a flight controller or ppf sitl --signing-key with this key)",
    )
    p.add_argument(
        "--wait-for-auto",
        action="store_true",
        help="lockstep: hold the simulation at its first tick until a mission is started",
    )
    p.set_defaults(handler=run)


def _outputs(servos: str, pwm: str) -> OutputMap:
    try:
        left, right, throttle = (int(v) for v in servos.split(","))
        low, high = (int(v) for v in pwm.split(","))
    except ValueError:
        raise ValueError(
            f"--servos L,R,T and --pwm MIN,MAX: whole numbers, got {servos!r}, {pwm!r}"
        ) from None
    return OutputMap(left, right, throttle, low, high)


def _command_rate(url: str, baud: int, backend: str) -> float:
    """Command sets per second the vehicle link carries: unlimited over UDP/TCP; on a serial
    link half its bytes (8N1: baud/10 bytes/s), the rest left for telemetry."""
    if not (url.startswith("/dev/") or url.startswith("serial:")):
        return math.inf
    return max(1.0, 0.5 * (baud / 10.0) / frame_bytes(backend))


def _open_nmea(port: str | None, baud: int):
    if port is None:
        return None
    import serial  # pyserial

    try:
        s = serial.Serial(port, baud, timeout=0)
    except (OSError, ValueError, serial.SerialException) as exc:
        raise ValueError(f"--gps-nmea {port}: {exc}") from None
    s.reset_input_buffer()  # sentences from before we opened it are stale
    return s


# The loop's chores (GCS streams, mission timers, requests, the parameter file) run at most this
# often (a 10 ms stream, the shortest, keeps its period to 2 ms; the other timers are 0.1 s and more).
CHORES_S = 0.002
NMEA_WAIT_S = 0.75  # a GGA + RMC pair takes 0.3 s at 4800 baud; past this the fix is lost


@dataclass
class Links:
    vehicle: Link
    gcs: Link
    nmea: object | None = None  # a pyserial port with NMEA GPS, if the position comes from there


def run(args: argparse.Namespace) -> int:
    state = Path(args.state_dir) if args.state_dir else default_state_dir()
    params = Parameters(path=state / "params.json")
    if args.controller:
        params.override("CTRL_TYPE", float(CONTROLLERS.index(args.controller)))
    if not (math.isfinite(args.gps_nmea_rate) and 0 < args.gps_nmea_rate <= 50):
        raise ValueError(f"--gps-nmea-rate: must be > 0 and at most 50 Hz, got {args.gps_nmea_rate!r}")
    try:  # the gains made for these rates, unless the parameters already hold that set
        loaded = params.for_rates(
            params.config.control_rate_hz if args.rate is None else args.rate,
            args.gps_nmea_rate if args.gps_nmea else None,
        )
    except ValueError as exc:
        raise ValueError(f"--rate: {exc}") from None
    if loaded:
        print(f"ppf autopilot: {loaded}", file=sys.stderr)
    if args.vehicle_sysid is not None and not 1 <= args.vehicle_sysid <= 255:
        raise ValueError(f"--vehicle-sysid: 1..255, got {args.vehicle_sysid}")
    if (
        args.signing_key
        and args.vehicle_signing_key
        and Path(args.signing_key).resolve() == Path(args.vehicle_signing_key).resolve()
    ):
        raise ValueError(
            "--vehicle-signing-key: give it a file of its own (a SETUP_SIGNING from the ground "
            "station rewrites the --signing-key file, which would change the vehicle link's key too)"
        )
    gcs_key = load_key(args.signing_key) if args.signing_key else None
    vehicle_key = load_key(args.vehicle_signing_key) if args.vehicle_signing_key else None
    missions = MissionServer(state / "mission.json")
    options = AutopilotOptions(
        backend=args.backend,
        lockstep=args.backend == "sitl" if args.lockstep is None else args.lockstep,
        wait_for_auto=args.wait_for_auto,
        outputs=_outputs(args.servos, args.pwm),
        max_command_rate_hz=_command_rate(args.vehicle, args.baud, args.backend),
        nmea_rate_hz=args.gps_nmea_rate if args.gps_nmea else None,
        vehicle_sysid=args.vehicle_sysid,
    )
    autopilot = Autopilot(params, missions, options)
    for severity, text in autopilot.gcs.status:  # the stored state's troubles: the GCS hears them too
        _echo(severity, text)
    autopilot.gcs.echo = _echo
    try:
        vehicle = Link(args.vehicle, *ids.COMPANION, baud=args.baud)
        gcs = Link(args.gcs, *ids.VEHICLE)
    except LinkError as exc:
        raise ValueError(str(exc)) from None
    if gcs_key is not None:
        gcs.enable_signing(gcs_key)
    if vehicle_key is not None:
        vehicle.enable_signing(vehicle_key)
    log = None
    if not args.no_log:
        path = Path(args.log) if args.log else state / "logs" / time.strftime("autopilot-%Y%m%d-%H%M%S.mcap")
        try:
            log = TelemetryLog(path, source="ppf autopilot", start_epoch_ns=args.log_epoch_ns)
        except ValueError as exc:
            raise ValueError(f"--log-epoch-ns: {exc}") from None
        print(f"ppf autopilot: logging to {path}", file=sys.stderr)
    loop = Loop(autopilot, Links(vehicle, gcs, _open_nmea(args.gps_nmea, args.gps_nmea_baud)), log)
    autopilot.gcs.echo = loop.said
    loop.key_file = Path(args.signing_key) if args.signing_key else None
    signal.signal(signal.SIGTERM, loop.request_stop)  # leave the loop between messages, never mid-write
    signed = " (signed)" if gcs_key is not None else ""
    print(f"ppf autopilot: vehicle {args.vehicle}, GCS {args.gcs}{signed}", file=sys.stderr)
    # Everything built so far (modules, the model, the parameters) lives as long as the process:
    # out of the collector's sight, a full collection in flight no longer walks it (a tick's
    # worth of pause), nor does the one at exit.
    gc.freeze()
    try:
        loop.run()
    except KeyboardInterrupt:
        pass
    finally:
        params.flush()
        if log is not None:
            log.close()
        vehicle.close()
        gcs.close()
    return 0


def _echo(severity: int, text: str) -> None:
    """What the vehicle tells its GCS, on stderr too when it is a warning or worse."""
    if severity <= WARNING:
        print(f"ppf autopilot: {text}", file=sys.stderr)


class Loop:
    def __init__(self, autopilot: Autopilot, links: Links, log: TelemetryLog | None) -> None:
        self.ap, self.links, self.log = autopilot, links, log
        self.selector = selectors.DefaultSelector()
        self.selector.register(links.vehicle.fileno(), selectors.EVENT_READ, "vehicle")
        self.selector.register(links.gcs.fileno(), selectors.EVENT_READ, "gcs")
        self.nmea = None
        self.reported_nmea_errors = 0
        self.nmea_held: tuple[int, float] | None = None  # (held tick ms, since when) waiting for NMEA
        if links.nmea is not None:
            self.selector.register(links.nmea.fileno(), selectors.EVENT_READ, "nmea")
            self.nmea = NmeaReader(None, NmeaFix())
            autopilot.state.position_from_mavlink = False
        self.last_logged_step = -1
        self.vehicle_batch: list = []  # (t_ns, frame in, reply, reply frames) to log after the batch
        self.latency_ms = float("nan")  # vehicle datagram read → actuator command sent, last step
        self.stopping = False
        self.next_home_request_s = 0.0
        self.next_stream_request_s = 0.0
        self._rate_probe: tuple[int, int] | None = None  # (ATTITUDE count, vehicle ms) at the last check
        self.next_param_save_s = 0.0
        self.key_file: Path | None = None  # where a key set by SETUP_SIGNING is kept
        self.logged_mission: tuple | None = None  # (items, home) of the mission last logged
        if log is not None:
            for severity, text in autopilot.gcs.status:  # said before the log opened, not yet sent
                self._log_text(severity, text)
            self._guarded("logging", self._log_mission)  # the mission from the state directory

    def request_stop(self, signum=None, frame=None) -> None:
        self.stopping = True

    def _guarded(self, what: str, handler, *args) -> None:
        """Everything one received frame (or one loop chore) touches; a failure is counted and
        said (at most once a second: stderr and STATUSTEXT), and the loop goes on (a bad frame
        or a bug must not take the vehicle down)."""
        try:
            handler(*args)
        except Exception as exc:
            self._fault(what, f"{type(exc).__name__}: {exc}")

    def _fault(self, what: str, text: str) -> None:
        line = self.ap.drops.drop("autopilot", f"fault {what}", f"{what}: {text}", time.monotonic())
        if line is not None:
            self.ap.gcs.say(ERROR, line)

    def t_ns(self) -> int:
        return max(0, self.ap.state.time_ms) * 1_000_000

    def said(self, severity: int, text: str) -> None:
        """Every STATUSTEXT the autopilot says (GcsServer's echo): on stderr when it is a
        warning or worse, and in the log as a foxglove.Log."""
        _echo(severity, text)
        self._log_text(severity, text)

    def _log_text(self, severity: int, text: str) -> None:
        if self.log is None:
            return
        try:
            self.log.text(topics.AUTOPILOT_LOG, self.t_ns(), text, foxglove_level(severity))
        except Exception as exc:  # said on stderr only: saying it to the GCS would come back here
            print(f"ppf autopilot: {text!r} not logged: {exc}", file=sys.stderr)

    def _log_mission(self) -> None:
        """The stored mission as GeoJSON, when it is not the one last logged (a GCS uploaded or
        cleared one, or the vehicle's home moved the mission server's)."""
        missions = self.ap.missions
        last = self.logged_mission
        if last is not None and (
            (last[0] is missions.items or not (last[0] or missions.items))  # the same, or none still
            and (last[1] == missions.home or not missions.items)
        ):
            return
        self.logged_mission = (missions.items, missions.home)
        geojson = mission_geojson(missions.items, missions.home)
        self.log.geojson(topics.AUTOPILOT_MISSION, self.t_ns(), geojson)

    def send(self, link_name: str, msgs: list) -> None:
        if not msgs:
            return
        frames = getattr(self.links, link_name).send(msgs)
        if self.log is not None:
            t = self.t_ns()
            for raw, msg in zip(frames, msgs, strict=True):
                self.log.frame(link_name, "out", t, raw, msg)

    def _log_in(self, link_name: str, msg, t_ns: int | None = None) -> None:
        """Log a received frame (any bytes: a MAVLink 1 frame goes on the raw topic); a fault
        in the log is counted and said, and the frame is still handled."""
        if self.log is None:
            return
        try:
            self.log.frame(link_name, "in", self.t_ns() if t_ns is None else t_ns, msg.get_msgbuf(), msg)
        except Exception as exc:
            self._fault("logging", f"{link_name} {msg.get_type()}: {exc}")

    def _log_vehicle_batch(self) -> None:
        """The vehicle frames of one batch, in and out, logged once the batch is answered: each
        stamped and ordered as if logged at once, but the command went out first."""
        batch, self.vehicle_batch = self.vehicle_batch, []
        for t_ns, msg, reply, frames in batch:
            if frames:
                try:
                    for raw, out in zip(frames, reply, strict=True):
                        self.log.frame(topics.VEHICLE_LINK, "out", t_ns, raw, out)
                except Exception as exc:
                    self._fault("logging", f"{topics.VEHICLE_LINK} {out.get_type()}: {exc}")
            self._log_in(topics.VEHICLE_LINK, msg, t_ns)

    def _rejects(self, link_name: str) -> None:
        """Bytes a link could not use: logged as they came, counted and said per kind."""
        link = getattr(self.links, link_name)
        now = time.monotonic()
        for data, reason in link.pop_rejects():
            if self.log is not None:
                self.log.raw(link_name, "in", self.t_ns(), data, reason)
            line = self.ap.drops.drop(link_name, reject_kind(reason), reason, now)
            if line is not None:
                self.ap.gcs.say(WARNING, line)

    def _vehicle_frame(self, msg, now: float, t_rx: float) -> None:
        reply, frames = None, None
        try:
            reply = self.ap.on_vehicle(msg, now)
            if reply:  # answer first, log after the batch: the log is not in the control path
                frames = self.links.vehicle.send(reply)
                self.latency_ms = 1000.0 * (time.perf_counter() - t_rx)
        finally:  # a frame whose handling failed is the one most worth having in the log
            if self.log is not None:
                self.vehicle_batch.append((self.t_ns(), msg, reply, frames))

    def _gcs_frame(self, msg, now: float) -> None:
        self._log_in(topics.GCS_LINK, msg)  # first: a replay reads a request before its answer
        self.send(topics.GCS_LINK, self.ap.on_gcs(msg, now))
        if self.log is not None:
            self._guarded("logging", self._log_mission)

    def run(self) -> None:
        order = {"vehicle": 0, "nmea": 1, "gcs": 2}  # the control path first
        next_chores_s = -math.inf
        while not self.stopping:
            now = time.monotonic()
            if now >= next_chores_s:  # every few ms, not on every datagram: none is due sooner
                next_chores_s = now + CHORES_S
                self._guarded("chores", self._chores, now)
            ready = self.selector.select(timeout=0.02)
            if len(ready) > 1:
                ready.sort(key=lambda kv: order[kv[0].data])
            for key, _ in ready:
                if key.data == "nmea":
                    self._guarded("NMEA", self._read_nmea)
                elif key.data == "vehicle":
                    self._read_vehicle()
                else:
                    self._read_gcs()
                self._guarded("logging", self._log_step)

    def _chores(self, now: float) -> None:
        """What each loop turn does besides reading: streams, retries, requests, the parameter
        file, a new signing key."""
        ap = self.ap
        self.send("gcs", ap.gcs.streams(now, time.time_ns() // 1000))
        self.send("gcs", ap.gcs.poll_missions(now))
        if ap.state.counts.get("HEARTBEAT") and now >= self.next_stream_request_s:
            # Until ATTITUDE comes at the control rate, ask for it (a Pixhawk starts slow).
            self.next_stream_request_s = now + 10.0
            if not self._attitude_at_rate():
                self.send("vehicle", stream_requests(ap.fc.config.dt_s))
        if ap.state.home is None and ap.vehicle.peer is not None and now >= self.next_home_request_s:
            # A flight controller sends HOME_POSITION on request (ArduPilot only then).
            self.next_home_request_s = now + 2.0
            self.send("vehicle", [home_request()])
        if now >= self.next_param_save_s:
            self.next_param_save_s = now + 1.0
            ap.params.flush()
            for note in ap.params.warnings:  # a save that failed: said now, tried again next second
                ap.gcs.say(WARNING, note)
            ap.params.warnings.clear()
        while ap.gcs.new_keys:
            key, timestamp = ap.gcs.new_keys.pop(0)
            self.links.gcs.enable_signing(key, timestamp)
            if self.key_file is not None:
                write_key(self.key_file, key)
        self._nmea_watch(now)

    def _read_vehicle(self) -> None:
        t_rx, now = time.perf_counter(), time.monotonic()
        link = self.links.vehicle
        for msg in link.receive():
            try:  # _guarded, without building its text for every frame
                self._vehicle_frame(msg, now, t_rx)
            except Exception as exc:
                self._fault(f"handling vehicle {msg.get_type()}", f"{type(exc).__name__}: {exc}")
        if self.vehicle_batch:
            self._guarded("logging", self._log_vehicle_batch)
        if self.ap.vehicle.peer_source != link.peer:  # locked onto (or back from) its flight controller
            link.lock_peer(self.ap.vehicle.peer_source)
        self._guarded("logging", self._rejects, "vehicle")

    def _read_gcs(self) -> None:
        now = time.monotonic()
        for msg in self.links.gcs.receive():
            self._guarded(f"handling GCS {msg.get_type()}", self._gcs_frame, msg, now)
        self._guarded("logging", self._rejects, "gcs")
        self._guarded("resuming", lambda: self.send("vehicle", self.ap.vehicle.resume()))

    def _nmea_watch(self, now: float) -> None:
        """A lockstep tick held for an NMEA fix that does not come is stepped without it."""
        link = self.ap.vehicle
        if not link.waiting_for_nmea:
            self.nmea_held = None
        elif self.nmea_held is None or self.nmea_held[0] != link.pending_tick_ms:
            self.nmea_held = (link.pending_tick_ms, now)
        elif now - self.nmea_held[1] > NMEA_WAIT_S:
            self.send("vehicle", link.nmea_timeout())
            self._log_step()

    def _read_nmea(self) -> None:
        ap, reader = self.ap, self.nmea
        try:
            data = self.links.nmea.read(4096)
        except Exception as exc:
            ap.gcs.say(WARNING, f"NMEA port: {exc}")
            return
        reader.set_home(ap.state.home)  # local metres are about the vehicle's home, once it is known
        updates, epochs = reader.updates, reader.epochs
        reader.feed(data.decode("ascii", "replace"))
        if reader.updates > updates and reader.fix.position_ned_m is not None:
            f = reader.fix
            ap.state.use_nmea(f.position_ned_m, f.velocity_ne_m_s, f.quality, f.satellites)
        if reader.epochs > epochs:
            self.send("vehicle", ap.vehicle.nmea_epoch())
        bad = reader.checksum_errors + reader.parse_errors
        if bad > self.reported_nmea_errors and (self.reported_nmea_errors == 0 or bad % 10 == 0):
            ap.gcs.say(WARNING, f"NMEA: {bad} bad sentences skipped of {reader.sentences + bad}")
        self.reported_nmea_errors = max(self.reported_nmea_errors, bad)

    def _attitude_at_rate(self) -> bool:
        """ATTITUDE arriving at ≥ 80 % of the control rate over the last stretch of vehicle time."""
        v, ap = self.ap.state, self.ap
        n, t = v.counts.get("ATTITUDE", 0), v.time_ms
        last = self._rate_probe
        self._rate_probe = (n, t)
        if last is None or t <= last[1]:
            return False
        return (n - last[0]) / ((t - last[1]) / 1000.0) >= 0.8 / ap.fc.config.dt_s

    def _log_step(self) -> None:
        ap = self.ap
        step_ms = ap.vehicle.last_step_ms
        if self.log is None or step_ms == self.last_logged_step:
            return
        self.last_logged_step = step_ms
        t = step_ms * 1_000_000
        internals = ap.fc.internals()
        internals["mode"] = ap.fc.mode.value
        internals["latency_ms"] = self.latency_ms
        if self.nmea is not None:
            internals["nmea_sentences"] = self.nmea.sentences
            internals["nmea_checksum_errors"] = self.nmea.checksum_errors
        self.log.json(topics.AUTOPILOT_INTERNALS, t, internals)
        v = ap.state
        if v.home is not None and v.position_ned_m is not None and step_ms % 100 == 0:
            lat, lon, alt = v.home.to_global(*v.position_ned_m)
            if all(map(math.isfinite, (lat, lon, alt))) and abs(lat) <= 90 and abs(lon) <= 180:
                self.log.location(topics.AUTOPILOT_TRACK, t, lat, lon, alt)
