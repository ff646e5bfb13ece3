"""``ppf autopilot``: the flight computer as a process between a vehicle and any GCS.

Owns the process: the two links (vehicle: the SITL or a flight controller; GCS: MAVProxy,
MAVSDK, QGroundControl or ``ppf gcs``), one selector loop over both, the state directory
(parameters and the mission persist there and survive a restart), and the MCAP log: every
frame in and out on both links, decoded, plus the controller internals per control step and
the track as foxglove.LocationFix, all stamped with vehicle (sim) time.

The decisions are :class:`ppf.autopilot.core.Autopilot`'s; this module only moves bytes. Every
received frame is handled under one guard — decoded, checked, acted on, answered and logged —
so no frame, and no fault in handling one, ends the process.
"""

from __future__ import annotations

import argparse
import math
import os
import selectors
import signal
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from ppf.protocol import ids, topics
from ppf.protocol.actuators import BACKENDS, OutputMap, frame_bytes
from ppf.protocol.nmea import NmeaFix, NmeaReader
from ppf.protocol.severity import ERROR, WARNING
from ppf.telemetry import TelemetryLog
from ppf.transport import Link, LinkError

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
        "--lockstep",
        action=argparse.BooleanOptionalAction,
        help="step on the vehicle's bundle end marker and answer every tick, as a lockstep ppf sitl "
        "expects (default: on for --backend sitl, off for the hardware backends)",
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
    if args.rate is not None:
        try:
            params.config = replace(params.config, control_rate_hz=args.rate)
        except ValueError as exc:
            raise ValueError(f"--rate: {exc}") from None
    if not (math.isfinite(args.gps_nmea_rate) and 0 < args.gps_nmea_rate <= 50):
        raise ValueError(f"--gps-nmea-rate: must be > 0 and at most 50 Hz, got {args.gps_nmea_rate!r}")
    missions = MissionServer(state / "mission.json")
    options = AutopilotOptions(
        backend=args.backend,
        lockstep=args.backend == "sitl" if args.lockstep is None else args.lockstep,
        wait_for_auto=args.wait_for_auto,
        outputs=_outputs(args.servos, args.pwm),
        max_command_rate_hz=_command_rate(args.vehicle, args.baud, args.backend),
        nmea_rate_hz=args.gps_nmea_rate if args.gps_nmea else None,
    )
    autopilot = Autopilot(params, missions, options)
    for severity, text in autopilot.gcs.status:  # the stored state's troubles: the GCS hears them too
        if severity <= WARNING:
            print(f"ppf autopilot: {text}", file=sys.stderr)
    try:
        vehicle = Link(args.vehicle, *ids.COMPANION, baud=args.baud)
        gcs = Link(args.gcs, *ids.VEHICLE)
    except LinkError as exc:
        raise ValueError(str(exc)) from None
    log = None
    if not args.no_log:
        path = Path(args.log) if args.log else state / "logs" / time.strftime("autopilot-%Y%m%d-%H%M%S.mcap")
        log = TelemetryLog(path, source="ppf autopilot")
        print(f"ppf autopilot: logging to {path}", file=sys.stderr)
    loop = Loop(autopilot, Links(vehicle, gcs, _open_nmea(args.gps_nmea, args.gps_nmea_baud)), log)
    signal.signal(signal.SIGTERM, loop.request_stop)  # leave the loop between messages, never mid-write
    print(f"ppf autopilot: vehicle {args.vehicle}, GCS {args.gcs}", file=sys.stderr)
    try:
        loop.run()
    except KeyboardInterrupt:
        pass
    finally:
        if log is not None:
            log.close()
        vehicle.close()
        gcs.close()
    return 0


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
        self.latency_ms = float("nan")  # vehicle datagram read → actuator command sent, last step
        self.stopping = False
        self.next_home_request_s = 0.0
        self.next_stream_request_s = 0.0
        self._rate_probe: tuple[int, int] | None = None  # (ATTITUDE count, vehicle ms) at the last check
        self.errors = 0

    def request_stop(self, signum=None, frame=None) -> None:
        self.stopping = True

    def _guarded(self, handler, msg, *args) -> None:
        """Everything one received frame touches; a failure is one line on stderr and a
        STATUSTEXT, and the loop goes on with the next frame (a bad frame or a bug must not take
        the vehicle down)."""
        try:
            handler(msg, *args)
        except Exception as exc:
            self._fault(f"error handling {msg.get_type()}: {type(exc).__name__}: {exc}")

    def _fault(self, text: str) -> None:
        """A fault said on stderr and to the GCS: the first 20, then every 1000th (a peer that
        sends a bad frame 50 times a second must not flood a radio with STATUSTEXT)."""
        self.errors += 1
        if self.errors <= 20 or self.errors % 1000 == 0:
            print(f"ppf autopilot: {text}", file=sys.stderr)
            self.ap.gcs.say(ERROR, f"{text} ({self.errors} faults so far)" if self.errors > 20 else text)

    def t_ns(self) -> int:
        return max(0, self.ap.state.time_ms) * 1_000_000

    def send(self, link_name: str, msgs: list) -> None:
        if not msgs:
            return
        frames = getattr(self.links, link_name).send(msgs)
        if self.log is not None:
            t = self.t_ns()
            for raw, msg in zip(frames, msgs, strict=True):
                self.log.frame(link_name, "out", t, raw, msg)

    def _log_in(self, link_name: str, msg) -> None:
        """Log a received frame; a frame the log refuses (a MAVLink 1 frame, say) is still
        handled, and the refusal is a fault like any other."""
        if self.log is None:
            return
        try:
            self.log.frame(link_name, "in", self.t_ns(), msg.get_msgbuf(), msg)
        except Exception as exc:
            self._fault(f"{link_name} frame {msg.get_type()} not logged: {exc}")

    def _vehicle_frame(self, msg, now: float, t_rx: float) -> None:
        try:
            reply = self.ap.on_vehicle(msg, now)
            if reply:  # answer first, log after: the log is not in the control path
                self.send(topics.VEHICLE_LINK, reply)
                self.latency_ms = 1000.0 * (time.perf_counter() - t_rx)
        finally:  # a frame whose handling failed is the one most worth having in the log
            self._log_in(topics.VEHICLE_LINK, msg)

    def _gcs_frame(self, msg, now: float) -> None:
        self._log_in(topics.GCS_LINK, msg)  # first: a replay reads a request before its answer
        self.send(topics.GCS_LINK, self.ap.on_gcs(msg, now))

    def run(self) -> None:
        ap = self.ap
        while not self.stopping:
            now = time.monotonic()
            self.send("gcs", ap.gcs.streams(now, time.time_ns() // 1000))
            self.send("gcs", ap.gcs.poll_missions(now))
            if ap.state.counts.get("HEARTBEAT") and now >= self.next_stream_request_s:
                # Until ATTITUDE comes at the control rate, ask for it (a Pixhawk starts slow).
                self.next_stream_request_s = now + 10.0
                if not self._attitude_at_rate():
                    self.send("vehicle", stream_requests(ap.fc.config.dt_s))
            if ap.state.home is None and now >= self.next_home_request_s:
                # A flight controller sends HOME_POSITION on request (ArduPilot only then).
                self.next_home_request_s = now + 2.0
                self.send("vehicle", [home_request()])
            self._nmea_watch(now)
            for key, _ in self.selector.select(timeout=0.02):
                if key.data == "nmea":
                    self._read_nmea()
                    self._log_step()
                elif key.data == "vehicle":
                    t_rx, now = time.perf_counter(), time.monotonic()
                    for msg in self.links.vehicle.receive():
                        self._guarded(self._vehicle_frame, msg, now, t_rx)
                    self._log_step()
                else:
                    now = time.monotonic()
                    for msg in self.links.gcs.receive():
                        self._guarded(self._gcs_frame, msg, now)
                    self.send("vehicle", ap.vehicle.resume())
                    self._log_step()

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
            self.log.location(topics.AUTOPILOT_TRACK, t, lat, lon, alt)
