"""``ppf sitl``: the simulator process — a flight controller on a MAVLink link.

Owns the process loop around :class:`~sitl.vehicle.SitlVehicle`: the link, the two timing
modes, the truth log, and shutting down cleanly.

- Lockstep (default): per control tick, send the bundle (one datagram), wait for the
  autopilot's answer — HIL_ACTUATOR_CONTROLS echoing the tick's time, or a full set of any
  other backend's commands (:attr:`~sitl.vehicle.SitlVehicle.outputs_complete`) — and
  integrate to the next tick.
  The bundle is re-sent after 1 s of silence, and the simulation waits at its first tick
  until someone answers, so a flight does not depend on how fast the processes start. A tick
  unanswered for 5 s is said on stderr, with its likely cause, every 10 s while it lasts
  (:mod:`.tickwatch`; a tick the autopilot holds on purpose is said once, as such).
  ``--speedup N`` paces sim time to N × wall time; 0 runs as fast as the two processes can.
- Real time (``--realtime``): integrate on the wall clock and apply the latest command.

The truth log (MCAP, sim-time stamps) holds every frame in and out (and, on the raw topic,
whatever came in that was not a frame), the truth state of both bodies with wind and actuators
per tick (``/sitl/truth``), joint loads, line tension and canopy air data (``/sitl/loads``) and
the track as foxglove.LocationFix, both at 1/5 of the tick rate, and its events (warnings, the
autopilot it locked onto) on ``/sitl/events`` and as foxglove.Log on ``/sitl/log``.

The link has one autopilot. With ``udpout`` (the default) it is whoever speaks from the address
the SITL sends to; on a listening or serial link, the first to send an actuator command. From
then on only its frames are used; anyone else's are dropped and counted, so a stranger can
neither steer the model nor change its streams. An autopilot silent for 2 s that comes back
from another address with the same ids (restarted) is taken there once it commands. A held
lockstep tick is re-sent each second with a HEARTBEAT, by which a restarted autopilot locks on.
Every received frame is handled under one guard, and each kind of warning (a clamped command,
a dropped frame) is printed at most once a second with its count. ``--signing-key`` signs the
link and drops every unsigned frame.
"""

from __future__ import annotations

import argparse
import gc
import math
import re
import selectors
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.protocol import actuators, inbound, topics
from ppf.protocol.ids import VEHICLE
from ppf.protocol.nmea import sentences
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params, load_params
from ppf.sitl.wind import Gust1Cos, parse_wind
from ppf.telemetry import TelemetryLog
from ppf.telemetry.schemas import LOG_INFO, LOG_WARNING
from ppf.transport import Link, LinkError, reject_kind
from ppf.transport.signing import load_key

from .sensors import SensorConfig
from .tickwatch import TickWatch
from .vehicle import SitlVehicle, VehicleConfig

RESEND_S = 1.0
AUTOPILOT_LOST_S = 2.0  # silent this long, the autopilot may come back from another address


@dataclass
class SitlOptions:
    link: str = "udpout:127.0.0.1:14560"
    baud: int = 115200
    speedup: float = 1.0
    realtime: bool = False
    duration_s: float = math.inf
    log: Path | None = None
    nmea: NmeaOut | None = None
    signing_key: bytes | None = None


class NmeaOut:
    """GGA + RMC on a serial port at ``rate_hz`` of sim time, optionally corrupted (seeded)."""

    def __init__(self, port: str, baud: int, rate_hz: float, corrupt: float, seed: int) -> None:
        import serial  # pyserial

        try:
            self.port = serial.Serial(port, baud, timeout=0, write_timeout=0)
        except (OSError, ValueError, serial.SerialException) as exc:
            raise ValueError(f"--nmea {port}: {exc}") from None
        self.period, self.corrupt = 1.0 / rate_hz, corrupt
        self.rng = np.random.default_rng(seed + 7919)  # its own stream: NMEA never shifts the model's
        self.next_t = 0.0
        self.lost = 0
        self.last_text = ""  # the latest burst, as written (a held lockstep tick repeats it)

    def due(self, t_s: float) -> bool:
        if t_s < self.next_t - 1e-9:
            return False
        self.next_t += self.period
        return True

    def write(self, lines: list[str]) -> None:
        self.last_text = "".join(self._maybe_corrupt(line) for line in lines)
        self.repeat()

    def repeat(self) -> None:
        """Write the latest burst again, byte for byte (a GPS repeats its fix; the RNG is untouched)."""
        text = self.last_text
        try:
            self.port.write(text.encode("ascii"))
        except Exception:
            self.lost += 1

    def _maybe_corrupt(self, line: str) -> str:
        if self.corrupt <= 0 or self.rng.random() >= self.corrupt:
            return line
        k = int(self.rng.integers(1, len(line) - 5))
        return line[:k] + ("X" if line[k] != "X" else "Y") + line[k + 1 :]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sitl",
        help="the simulator process: the 8-DOF model as a flight controller over MAVLink",
        description="Run the parafoil model as a MAVLink flight controller (sysid 1) on a link; "
        "the autopilot drives it with HIL_ACTUATOR_CONTROLS in lockstep.",
    )
    p.add_argument("--link", default="udpout:127.0.0.1:14560", help="vehicle link URL (default %(default)s)")
    p.add_argument("--baud", type=int, default=115200, help="serial baud rate")
    p.add_argument(
        "--speedup", type=float, default=1.0, help="lockstep pace: sim time / wall time; 0 = flat out"
    )
    p.add_argument(
        "--realtime", action="store_true", help="free-running on the wall clock instead of lockstep"
    )
    p.add_argument("--rate", type=float, default=50.0, help="control ticks per second (default 50)")
    p.add_argument(
        "--gps-rate", type=float, default=5.0, help="GPS_RAW_INT rate in Hz, up to --rate (default 5)"
    )
    p.add_argument("--wind", action="append", default=[], metavar="N,E,D[@T]", help="wind schedule, m/s NED")
    p.add_argument("--turbulence", choices=("light", "moderate", "severe"), help="Dryden turbulence")
    p.add_argument(
        "--gust",
        action="append",
        default=[],
        metavar="N,E,D@T:S",
        help="1-cos gust of peak N,E,D m/s at T for S s",
    )
    p.add_argument("--gps-noise", type=float, default=0.0, metavar="M", help="1-σ GPS position noise (m)")
    p.add_argument(
        "--gps-outage", action="append", default=[], metavar="T:S", help="no GPS fix from T for S seconds"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--home", metavar="LAT,LON,ALT", help="home (default 49.1,8.7,110)")
    p.add_argument("--params", metavar="TOML", help="model parameters")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this much sim time")
    p.add_argument("--nmea", metavar="PORT", help="also send GPS as NMEA GGA + RMC on this serial port")
    p.add_argument("--nmea-rate", type=float, default=1.0, metavar="HZ", help="NMEA rate (default 1 Hz)")
    p.add_argument("--nmea-baud", type=int, default=115200, help="NMEA port baud rate (default 115200)")
    p.add_argument(
        "--nmea-corrupt", type=float, default=0.0, metavar="P", help="corrupt a sentence with probability P"
    )
    p.add_argument("--log", metavar="MCAP", help="truth log (default: none)")
    p.add_argument(
        "--log-epoch-ns",
        type=int,
        metavar="NS",
        help="the Unix time (ns) the log stamps sim time 0 as (default: when the log opens)",
    )
    p.add_argument(
        "--signing-key", metavar="FILE", help="sign the link with this key file and drop unsigned frames"
    )
    p.set_defaults(handler=run)


def _home(text: str | None) -> Home:
    if text is None:
        return DEFAULT_HOME
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--home: expected LAT,LON,ALT, got {text!r}") from None
    return Home(lat, lon, alt)


def _gust(spec: str) -> Gust1Cos:
    try:
        vector, _, timing = spec.partition("@")
        start, _, duration = timing.partition(":")
        n, e, d = (float(v) for v in vector.split(","))
        return Gust1Cos(float(start), float(duration), (n, e, d))
    except ValueError as exc:
        raise ValueError(f"--gust {spec!r}: expected N,E,D@T:S, e.g. 0,3,0@120:8 ({exc})") from None


def build(args: argparse.Namespace) -> tuple[SitlVehicle, SitlOptions]:
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ValueError(f"--rate: must be > 0 Hz, got {args.rate!r}")
    if not (math.isfinite(args.gps_rate) and 0 < args.gps_rate <= args.rate):
        raise ValueError(
            f"--gps-rate: must be > 0 and at most --rate ({args.rate:g} Hz), got {args.gps_rate!r}"
        )
    if not (math.isfinite(args.speedup) and args.speedup >= 0):
        raise ValueError(f"--speedup: must be >= 0, got {args.speedup!r}")
    params = load_params(args.params) if args.params else default_params()
    wind = parse_wind(args.wind, args.turbulence, args.seed) if (args.wind or args.turbulence) else None
    for spec in args.gust:
        gust = _gust(spec)
        wind = gust if wind is None else wind + gust
    sensors = SensorConfig(rate_hz=args.rate, gps_noise_m=args.gps_noise, seed=args.seed)
    vehicle = SitlVehicle(
        params, PAPER_INITIAL_STATE, _home(args.home), wind, sensors, VehicleConfig(tick_hz=args.rate)
    )
    vehicle.intervals_us[24] = round(1e6 / args.gps_rate)  # GPS_RAW_INT
    for spec in args.gps_outage:
        try:
            start, duration = (float(v) for v in spec.split(":"))
        except ValueError:
            raise ValueError(f"--gps-outage {spec!r}: expected T:S in seconds, e.g. 150:10") from None
        if not (math.isfinite(start) and math.isfinite(duration) and duration > 0):
            raise ValueError(f"--gps-outage {spec!r}: T and S must be finite, S > 0")
        vehicle.gps_outages.append((start, start + duration))
    duration = math.inf if args.duration is None else args.duration
    if not duration > 0:
        raise ValueError(f"--duration: must be > 0 s, got {args.duration!r}")
    options = SitlOptions(
        args.link, args.baud, args.speedup, args.realtime, duration, Path(args.log) if args.log else None
    )
    if args.signing_key:
        options.signing_key = load_key(args.signing_key)
    if args.nmea:
        if not (math.isfinite(args.nmea_rate) and 0 < args.nmea_rate <= args.rate):
            raise ValueError(
                f"--nmea-rate: must be > 0 and at most --rate ({args.rate:g} Hz), got {args.nmea_rate!r}"
            )
        if not (math.isfinite(args.nmea_corrupt) and 0 <= args.nmea_corrupt <= 1):
            raise ValueError(f"--nmea-corrupt: a probability in 0..1, got {args.nmea_corrupt!r}")
        options.nmea = NmeaOut(args.nmea, args.nmea_baud, args.nmea_rate, args.nmea_corrupt, args.seed)
    return vehicle, options


def run(args: argparse.Namespace) -> int:
    vehicle, options = build(args)
    try:
        link = Link(options.link, *VEHICLE, options.baud)
    except LinkError as exc:
        raise ValueError(str(exc)) from None
    if options.signing_key is not None:
        link.enable_signing(options.signing_key)
    log = None
    if options.log:
        try:
            log = TelemetryLog(options.log, source="ppf sitl", start_epoch_ns=args.log_epoch_ns)
        except ValueError as exc:
            raise ValueError(f"--log-epoch-ns: {exc}") from None
    loop = Loop(vehicle, link, log, options)
    signal.signal(signal.SIGTERM, loop.request_stop)  # leave the loop between ticks, never mid-write
    print(f"ppf sitl: {'real time' if options.realtime else 'lockstep'} on {options.link}", file=sys.stderr)
    vehicle.warm_up()  # the compiled model loaded now, not in the flight's first tick
    # Everything built so far (modules, the model, the parameters) lives as long as the process:
    # out of the collector's sight, a full collection in flight no longer walks it (a tick's
    # worth of pause), nor does the one at exit.
    gc.freeze()
    try:
        loop.run()
    except KeyboardInterrupt:
        pass
    finally:
        if log is not None:
            log.close()
        link.close()
    return 0


class Loop:
    def __init__(
        self, vehicle: SitlVehicle, link: Link, log: TelemetryLog | None, options: SitlOptions
    ) -> None:
        self.vehicle, self.link, self.log, self.options = vehicle, link, log, options
        self.selector = selectors.DefaultSelector()
        self.selector.register(link.fileno(), selectors.EVENT_READ)
        self.answered = False
        self.stopping = False
        self.drops = inbound.Drops()  # frames dropped, per kind
        self.stall = TickWatch()  # what is known about a tick nobody answers
        self.said = inbound.RateLimited()  # warnings printed, per kind
        # The autopilot: (sysid, compid, address). With udpout, whoever speaks from the address
        # we send to; otherwise the first to command an actuator.
        self.autopilot: tuple | None = None
        self.autopilot_heard_s = -math.inf  # wall time of its latest frame
        # Log records made while a tick is answered, written after the next bundle went out
        # (the log is not in the control path): (method, args, what for a fault).
        self.pending: list[tuple[str, tuple, str]] = []

    def request_stop(self, signum=None, frame=None) -> None:
        self.stopping = True

    def t_ns(self) -> int:
        return round(self.vehicle.t_s * 1e9)

    def send(self, msgs: list, truth: bool = False) -> None:
        """Send ``msgs`` in one write, then log what is pending, the truth (``truth``: a
        tick's bundle) and the frames sent, in that order."""
        frames = self.link.send(msgs)
        if self.log is not None:
            self.flush_log()
            if truth:
                self.log_truth()
            t = self.t_ns()
            for raw, msg in zip(frames, msgs, strict=True):
                self.log.frame(topics.VEHICLE_LINK, "out", t, raw, msg)

    def _log_later(self, method: str, what: str, *args) -> None:
        if self.log is not None:
            self.pending.append((method, args, what))

    def flush_log(self) -> None:
        """Write the pending records, in the order they were made, with their stamps; one the
        log cannot write is said (a fault may add records: they are written too)."""
        pending, i = self.pending, 0
        while i < len(pending):
            method, args, what = pending[i]
            i += 1
            try:
                getattr(self.log, method)(*args)
            except Exception as exc:  # a log that cannot write: said, the simulation goes on
                self._drop("fault logging", f"{what} not logged: {exc}")
        pending.clear()

    def receive(self) -> None:
        for msg in self.link.receive():
            try:  # everything one frame touches, under one guard: no frame ends the simulation
                self._handle(msg)
            except Exception as exc:
                self._drop(f"fault {msg.get_type()}", f"{msg.get_type()}: {type(exc).__name__}: {exc}")
        for data, reason in self.link.pop_rejects():
            self._log_later("raw", "raw bytes", topics.VEHICLE_LINK, "in", self.t_ns(), data, reason)
            self._drop(reject_kind(reason), reason)
        self.report()

    def _drop(self, kind: str, reason: str) -> None:
        line = self.drops.drop(topics.VEHICLE_LINK, kind, reason, time.monotonic())  # once a second per kind
        if line is not None:
            self._say(line, LOG_WARNING)

    def _from_autopilot(self, msg) -> bool:
        """Whether ``msg`` is the autopilot's; locks onto it (module docstring)."""
        who = (msg.get_srcSystem(), msg.get_srcComponent(), getattr(msg, "link_source", None))
        if self.autopilot is None:
            conn = self.link.conn
            udpout = getattr(conn, "udp_server", True) is False and not getattr(conn, "broadcast", False)
            if udpout:  # the address we send to (pymavlink resolves a host name at the first send)
                if who[2] != conn.destination_addr:
                    self.stall.stranger()
                    self._drop("stranger's", f"{msg.get_type()} from {who[2]}, not the autopilot's address")
                    return False
            elif not actuators.is_command(msg):
                return True  # no autopilot yet: anyone may look (and set the wind)
            self.autopilot, self.autopilot_heard_s = who, time.monotonic()
            self._say(f"autopilot: sysid {who[0]}, compid {who[1]}")
            return True
        now = time.monotonic()
        if who != self.autopilot:
            silent = now - self.autopilot_heard_s > AUTOPILOT_LOST_S
            if silent and who[:2] == self.autopilot[:2] and actuators.is_command(msg):  # restarted elsewhere
                self.autopilot = who
                self._say(f"autopilot: sysid {who[0]}, compid {who[1]}, now at {who[2]}")
            else:
                self.stall.stranger()
                self._drop("stranger's", f"{msg.get_type()} from {who[0]}/{who[1]}, not the autopilot")
                return False
        self.autopilot_heard_s = now
        return True

    def _handle(self, msg) -> None:
        # Logged after the next bundle went out; a frame the log cannot write is still handled.
        t, raw = self.t_ns(), msg.get_msgbuf()
        self._log_later("frame", msg.get_type(), topics.VEHICLE_LINK, "in", t, raw, msg)
        if not self._from_autopilot(msg):
            return
        reason = inbound.check(msg)
        if reason is not None:
            self._drop("out of range", reason)
            return
        if msg.get_type() == "HIL_ACTUATOR_CONTROLS":
            if self.options.realtime or msg.time_usec == self.vehicle.time_us:
                self.vehicle.apply_hil_controls(msg)
                self.answered = True
            else:
                self.stall.stale(msg.time_usec, time.monotonic())
            return
        self.stall.frame(msg, time.monotonic())
        replies = self.vehicle.handle(msg)
        if replies:
            self.send(replies)
        if not self.options.realtime and self.vehicle.outputs_complete:
            self.answered = True  # a hardware backend's command set (ppf autopilot --lockstep)

    def report(self) -> None:
        """The vehicle's warnings on stderr and in the log: each kind (its first word: PARAM_SET,
        HIL_ACTUATOR_CONTROLS, ground, ...) at most once a second, with how many there were."""
        now = time.monotonic()
        for text in self.vehicle.warnings:
            self._log_event(text, LOG_WARNING)  # every one
            n = self.said.count(("sitl", re.split(r"[\s:]", text, maxsplit=1)[0][:32]), now)
            if n is not None:
                print(f"ppf sitl: {text}" + (f" ({n} like it so far)" if n > 1 else ""), file=sys.stderr)
        self.vehicle.warnings.clear()

    def _say(self, text: str, level: int = LOG_INFO) -> None:
        self._log_event(text, level)
        print(f"ppf sitl: {text}", file=sys.stderr)

    def _log_event(self, text: str, level: int) -> None:
        """An event on /sitl/events and, for Foxglove's Log panel, as a foxglove.Log."""
        t = self.t_ns()
        self._log_later("json", "event", topics.SITL_EVENTS, t, {"text": text})
        self._log_later("text", "event", topics.SITL_LOG, t, text, level)

    def send_nmea(self) -> None:
        nmea, v = self.options.nmea, self.vehicle
        if nmea is None or not nmea.due(v.t_s):
            return
        fix = v.cfg.gps_fix and not any(start <= v.t_s < end for start, end in v.gps_outages)
        sample = v.sensors.sample(v.t_s, v.sim.x)
        nmea.write(
            sentences(
                sample.t_s, sample.position_ned_m, sample.velocity_ned_m_s, v.home, fix, v.cfg.satellites
            )
        )

    def log_truth(self) -> None:
        if self.log is None:
            return
        t = self.t_ns()
        truth = self.vehicle.truth()
        self.log.json(topics.SITL_TRUTH, t, truth)
        if self.vehicle.tick % 5 == 0:  # 10 Hz at the default tick rate
            self.log.json(topics.SITL_LOADS, t, self.vehicle.loads())
            lat, lon, alt = self.vehicle.home.to_global(truth["x_N_m"], truth["y_E_m"], truth["z_D_m"])
            self.log.location(topics.SITL_TRACK, t, lat, lon, alt)

    def wait(self, timeout_s: float, until_answered: bool = False) -> None:
        """Handle what arrives until ``timeout_s`` has passed (or the tick's answer came)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while not self.stopping:
            left = deadline - time.monotonic()
            if self.selector.select(max(0.0, left)):
                self.receive()
            if left <= 0 or (until_answered and self.answered):
                return

    def done(self) -> bool:
        v = self.vehicle
        return self.stopping or v.ground_contact or v.t_s >= self.options.duration_s - 1e-9

    def run(self) -> None:
        try:
            if self.options.realtime:
                self.run_realtime()
            else:
                self.run_lockstep()
            self.report()
        finally:
            if self.log is not None:
                self.flush_log()

    def run_lockstep(self) -> None:
        v, speedup = self.vehicle, self.options.speedup
        wall0 = sim0 = None
        while not self.done():
            bundle = v.bundle()
            self.send_nmea()
            self.answered = False
            self.send(bundle, truth=True)  # the log after the bundle: the autopilot works meanwhile
            sent_s = time.monotonic()
            resend_at = sent_s + RESEND_S
            while not self.answered and not self.stopping:
                self.wait(resend_at - time.monotonic(), until_answered=True)
                now = time.monotonic()
                if not self.answered and now >= resend_at:
                    line = self.stall.check(now, v.tick, v.t_s, sent_s, v.outputs_set, wall0 is not None)
                    if line is not None:
                        self._say(line)
                    if self.options.nmea is not None and self.options.nmea.last_text:
                        self.options.nmea.repeat()  # a reader that opened late gets this tick's fix
                    # With a HEARTBEAT each time: an autopilot that started meanwhile locks on
                    # to its flight controller by the heartbeat (a held tick has at most one).
                    beat = [] if bundle[0].get_type() == "HEARTBEAT" else [v.heartbeat()]
                    self.send([*beat, *bundle])
                    resend_at = time.monotonic() + RESEND_S
            if self.stopping:
                break
            if wall0 is None:  # pacing starts at the first answer
                wall0, sim0 = time.monotonic(), v.t_s
            v.advance()
            if speedup > 0:
                lag = wall0 + (v.t_s - sim0) / speedup - time.monotonic()
                if lag > 0:
                    self.wait(lag)

    def run_realtime(self) -> None:
        v = self.vehicle
        period = v.steps_per_tick * v.cfg.dt_s
        wall0, sim0 = time.monotonic(), v.t_s
        while not self.done():
            self.send(v.bundle())
            self.send_nmea()
            self.log_truth()
            self.wait(wall0 + (v.t_s + period - sim0) - time.monotonic())
            v.advance()
