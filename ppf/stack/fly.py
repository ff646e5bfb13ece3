"""``ppf fly [MISSION]``: the full stack on one command, flown the way a user would fly it.

Owns the flight as a user would fly it: start ``ppf sitl`` and ``ppf autopilot`` (lockstep; the
autopilot holds the simulation at its first tick until the mission starts, so every run is the
same) over UDP, a baud-paced serial cable (``--serial``) or the semi-physical rig's NMEA line
(``--hil``) — :mod:`.launcher` —; be the ground station — upload the mission with the mission
protocol, start it with MAV_CMD_DO_SET_MODE as MAVSDK does — (:mod:`.client`); wait for the end;
stop the processes so their logs are closed; and summarise the flight from the SITL's truth log
with the experiments' metric names (:mod:`.summary`) and a figure (:mod:`ppf.figures`).

A mission the vehicle would refuse is refused when the file is read, before anything starts
(:func:`check_mission`: the vehicle's own checks); on a terminal, the flight's progress is one
line on stderr meanwhile (:mod:`.progress`).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from ppf.autopilot.config import CONTROLLERS
from ppf.experiments.report import json_safe, short
from ppf.experiments.scenarios import HIL_RATE_HZ
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.model import MissionError, MissionItem, check_upload, items_said
from ppf.protocol.actuators import BACKENDS
from ppf.protocol.modes import Mode
from ppf.sitl.wind import parse_wind
from ppf.transport.signing import new_key, write_key

from .client import CommandRefused, MissionRefused, Timeout
from .launcher import Stack, StackError, StackSpec
from .progress import Progress
from .summary import truth_metrics

PAPER_WIND = "1,2,0@200"
NMEA_BAUD = 115200


@dataclass
class FlyOptions:
    mission: Path
    controller: str = "smc"
    duration_s: float = 400.0
    speedup: float = 0.0
    realtime: bool = False
    wind: list[str] = field(default_factory=list)
    out: Path = Path("ppf-logs")
    quiet: bool = False  # no progress line (it is drawn only on a terminal's stderr anyway)
    backend: str = "sitl"  # the autopilot's actuator backend (lockstep whichever it is)
    serial_baud: int | None = None  # vehicle link over a baud-paced pty pair instead of UDP
    hil: bool = False  # the paper's semi-physical rig: 1 Hz control, GPS as 1 Hz NMEA over a pty
    signing: bool = False  # every link MAVLink 2 signed: fresh keys, out/signing.key for the GCS link
    control_rate_hz: float | None = None  # with hil: the control (and attitude) rate; default 1 Hz


@dataclass
class FlightResult:
    controller: str
    metrics: dict
    logs: list[str]
    wall_s: float  # from the mission upload (once the vehicle has a position) to the end of the flight
    startup_s: float  # from starting the processes to the autopilot's first heartbeat
    plots: list[str] = field(default_factory=list)


class FlyError(StackError):
    """A full-stack flight that could not be flown (an OSError, so the CLI prints one line)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fly",
        help="fly a mission on the full stack (ppf sitl + ppf autopilot, over MAVLink) and summarise it",
        description="Start the simulator and the autopilot as processes, upload MISSION over the GCS "
        "link as a ground station would, fly it, and print the tracking metrics from the truth log.",
    )
    p.add_argument("mission", nargs="?", help="QGC .plan or WPL 110 file (default: the paper's circle)")
    p.add_argument("--controller", choices=(*CONTROLLERS, "both"), default="smc")
    p.add_argument(
        "--duration", type=float, default=400.0, metavar="S", help="sim seconds to fly (default 400)"
    )
    p.add_argument("--speedup", type=float, default=0.0, help="sim time / wall time; 0 = flat out (default)")
    p.add_argument("--realtime", action="store_true", help="free-running SITL on the wall clock")
    p.add_argument(
        "--wind", action="append", metavar="N,E,D[@T]", help=f"wind schedule (default mission: {PAPER_WIND})"
    )
    p.add_argument(
        "--out", default="ppf-logs", metavar="DIR", help="logs and plot go here (default ppf-logs/)"
    )
    p.add_argument(
        "--backend", choices=BACKENDS, default="sitl", help="the autopilot's actuator commands (default sitl)"
    )
    p.add_argument(
        "--serial",
        type=int,
        metavar="BAUD",
        help="vehicle link over a serial line (a pty pair paced to BAUD, as ppf serial-pair) instead of UDP",
    )
    p.add_argument(
        "--hil",
        action="store_true",
        help="the paper's semi-physical configuration: 1 Hz control, GPS as 1 Hz NMEA over a 115200-baud pty",
    )
    p.add_argument(
        "--control-rate",
        type=float,
        metavar="HZ",
        help="with --hil: the control and attitude rate (default 1; 50 = the rig with an IMU, the GPS "
        "still 1 Hz NMEA)",
    )
    p.add_argument(
        "--signing",
        action="store_true",
        help="sign every link (MAVLink 2 signing) with fresh keys for the run: signing.key (the GCS link) "
        "and vehicle-signing.key in its log directory",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON (and no progress line)")
    p.add_argument(
        "--quiet", action="store_true", help="no progress line on stderr (it is shown only on a terminal)"
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration: must be > 0 s, got {args.duration!r}")
    if not (math.isfinite(args.speedup) and args.speedup >= 0):
        raise ValueError(f"--speedup: must be >= 0, got {args.speedup!r}")
    if args.control_rate is not None:
        if not args.hil:
            raise ValueError("--control-rate: only with --hil (the full stack otherwise runs at 50 Hz)")
        if not (math.isfinite(args.control_rate) and HIL_RATE_HZ <= args.control_rate <= 50):
            raise ValueError(f"--control-rate: 1 to 50 Hz, got {args.control_rate!r}")
    mission = Path(args.mission) if args.mission else example_path("circle")
    wind = args.wind if args.wind is not None else ([] if args.mission else [PAPER_WIND])
    parse_wind(wind)  # a bad spec is said here (it names the --wind), not in the SITL's log
    stamp = time.strftime("%Y%m%d-%H%M%S")
    controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
    summary: dict = {"mission": str(mission), "logs": []}
    for controller in controllers:
        out = Path(args.out) / f"{stamp}-{controller}"
        options = FlyOptions(
            mission, controller, args.duration, args.speedup, args.realtime, wind, out,
            args.json or args.quiet, args.backend, args.serial, args.hil, args.signing, args.control_rate,
        )  # fmt: skip
        result = fly(options)
        summary[controller] = result.metrics
        summary["logs"] += result.logs
        summary.setdefault("plots", []).extend(result.plots)
        summary.setdefault("wall_s", {})[controller] = result.wall_s
        if not args.json:
            shown = ", ".join(f"{k}={short(v)}" for k, v in result.metrics.items() if not isinstance(v, list))
            print(f"{controller}: {shown}")
            shown_plots = ", ".join(result.plots)
            print(f"  logs: {', '.join(result.logs)}; plots: {shown_plots}; {result.wall_s:.1f} s wall")
    if args.json:
        print(json.dumps(json_safe(summary), indent=2))
    return 0


def fly(o: FlyOptions) -> FlightResult:
    """Fly one mission with one controller on the full stack; raises FlyError with one line."""
    items, file_home = load_mission(o.mission)
    home = DEFAULT_HOME if file_home is None else file_home
    check_mission(o.mission, items, home)  # what the vehicle would refuse: before any process starts
    key_file = None
    if o.signing:  # a fresh key per run, for the run's processes and ground station only
        o.out.mkdir(parents=True, exist_ok=True)
        key_file = o.out / "signing.key"
        write_key(key_file, new_key())
    spec = StackSpec(
        o.out, _sitl_args(o, home), _autopilot_args(o), serial_baud=o.serial_baud,
        nmea_baud=NMEA_BAUD if o.hil else None, signing_key=key_file,
    )  # fmt: skip
    progress = Progress.on_terminal(o.quiet, f"ppf fly {o.controller}", o.duration_s)
    try:
        return _fly(o, items, home, spec, progress)
    finally:
        progress.close()  # the summary, or an error's line, starts on a clean line


def _fly(
    o: FlyOptions, items: list[MissionItem], home: Home, spec: StackSpec, progress: Progress
) -> FlightResult:
    t_start = time.monotonic()
    try:
        progress.phase("starting ppf autopilot and ppf sitl")
        with Stack(spec) as stack, stack.start_all().client() as gcs:
            gcs.connect()
            startup_s = time.monotonic() - t_start
            # The flight is timed from a vehicle that is there: the SITL (which starts after
            # the autopilot) has sent its first position.
            progress.phase("waiting for the vehicle's first position")
            gcs.until(lambda: gcs.position_seen, 60.0, "the vehicle's first position")
            t_upload = time.monotonic()
            progress.phase(f"uploading the mission ({items_said(len(items))})")
            gcs.upload(items)
            progress.phase("arming")
            gcs.arm()  # ARMING_REQUIRE 1: auto only when armed; asked again until the checks pass
            progress.phase("starting the mission")
            gcs.set_mode(Mode.AUTO)  # DO_SET_MODE, as MAVSDK's start_mission
            _wait_end(stack, o, gcs, progress)
            wall_s = time.monotonic() - t_upload
            progress.phase("stopping the processes")
    except MissionRefused as exc:
        raise FlyError(f"mission upload failed: {exc}") from None
    except CommandRefused as exc:
        raise FlyError(f"the autopilot refused to start the mission ({exc})") from None
    except Timeout as exc:
        raise FlyError(f"{exc} (see {spec.out / 'processes.log'})") from None
    progress.phase("summarising the flight")
    m, arrays, path = truth_metrics(stack.sitl_log, items, home, wind_step_time(o.wind))
    plots = _plot(o, path, arrays)
    return FlightResult(
        o.controller, m, [str(stack.sitl_log), str(stack.autopilot_log)], wall_s, startup_s, plots
    )


def _sitl_args(o: FlyOptions, home: Home) -> list[str]:
    args = ["--duration", repr(o.duration_s), "--home", f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_m!r}"]
    args += ["--realtime"] if o.realtime else ["--speedup", repr(o.speedup)]
    for w in o.wind:
        args += ["--wind", w]
    if o.hil:  # the semi-physical rig: position from 1 Hz NMEA, control at 1 Hz (or its own rate)
        gps = str(HIL_RATE_HZ)
        args += ["--rate", str(o.control_rate_hz or HIL_RATE_HZ), "--gps-rate", gps, "--nmea-rate", gps]
    return args


def _autopilot_args(o: FlyOptions) -> list[str]:
    args = ["--controller", o.controller, "--backend", o.backend]
    if not o.realtime:
        args += ["--lockstep", "--wait-for-auto"]
    if o.hil:
        args += ["--rate", str(o.control_rate_hz or HIL_RATE_HZ), "--gps-nmea-rate", str(HIL_RATE_HZ)]
    return args


def check_mission(source: Path, items: list[MissionItem], home: Home) -> None:
    """ValueError (one line) for a mission the vehicle would refuse: more items than its mission
    server stores, or items that make no path (empty, every point where the vehicle starts, an
    altitude below home, a loiter too tight): :func:`~ppf.missions.model.check_upload`, the
    checks the vehicle runs on an upload, against the same home."""
    try:
        check_upload(items, home)
    except MissionError as exc:
        raise ValueError(f"{source}: the vehicle would refuse this mission: {exc}") from None


def _wait_end(stack: Stack, o: FlyOptions, gcs, progress: Progress) -> None:
    """Until the SITL ends the flight (its --duration); the autopilot must stay up meanwhile.
    The client keeps its 1 Hz heartbeat, so the autopilot's log holds no false "GCS link lost"."""
    pace = o.speedup if o.speedup > 0 else 5.0  # flat out is well above 5× on any machine we know
    if o.serial_baud is not None:  # the line paces lockstep: ≤ 400 bytes a 50 Hz tick, 8N1
        pace = min(pace, o.serial_baud / 10.0 / 400.0 / 50.0)
    limit = 60.0 + o.duration_s / (1.0 if o.realtime else pace)
    deadline = time.monotonic() + limit
    sitl = stack.procs["sitl"]
    while sitl.poll() is None:
        received = gcs.pump(0.1)  # checks that the autopilot is alive; what it says is in its log
        progress.flight(gcs, received)
        if time.monotonic() > deadline:
            raise FlyError(f"the flight did not end within {limit:.0f} s of wall time")
    stack.check()


def wind_step_time(specs: list[str]) -> float | None:
    """When the wind steps (the first ``--wind`` with an ``@T``), for the metrics that compare
    before and after it; None without one."""
    for spec in specs:
        if "@" in spec:
            return float(spec.partition("@")[2])
    return None


def _plot(o: FlyOptions, path, log: dict) -> list[str]:
    from ppf.figures import scenario_figures

    return [str(f) for f in scenario_figures("flight", path, {o.controller: log}, o.out)]
