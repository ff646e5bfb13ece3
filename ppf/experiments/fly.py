"""``ppf fly [MISSION]``: the full stack on one command, flown the way a user would fly it.

Owns the orchestration: start ``ppf sitl`` and ``ppf autopilot`` as processes on free loopback
ports (lockstep; the autopilot holds the simulation at its first tick until the mission
starts, so every run is the same) — or, with ``--serial BAUD``, on the two ends of a baud-paced
pty pair as a USB cable would join them — act as the GCS — upload the mission over the GCS link with
the mission protocol, start it with MAV_CMD_DO_SET_MODE as MAVSDK does — wait for the end,
stop the processes so their logs are closed, and summarise the flight from the SITL's truth
log with the experiments' metric names (and a PNG).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import select
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from ppf.autopilot.core import set_mode_params
from ppf.autopilot.flight import CONTROLLERS, FlightConfig, Mode
from ppf.autopilot.guidance import Guidance
from ppf.autopilot.link.backends import BACKENDS
from ppf.gcs.transfer import MissionUpload
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.geometry import Path as FlightPath
from ppf.missions.model import MissionItem, mission_path
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.sensors import SensorConfig, Sensors
from ppf.sitl.wind import parse_wind
from ppf.telemetry import read_log
from ppf.telemetry.link import Link, free_udp_port
from ppf.telemetry.ptypair import PtyPair

from . import metrics
from .report import json_safe, short
from .runner import FlightSetup, mavlink_measurement, nmea_measurement
from .runner import fly as run_in_process

PAPER_WIND = "1,2,0@200"
HIL_RATE_HZ = 1.0  # the paper's semi-physical rig: GPS and control at 1 Hz
NMEA_BAUD = 115200
GCS_IDS = (255, 190)


@dataclass
class FlyOptions:
    mission: Path
    controller: str = "smc"
    duration_s: float = 400.0
    speedup: float = 0.0
    realtime: bool = False
    wind: list[str] = field(default_factory=list)
    out: Path = Path("ppf-logs")
    quiet: bool = False
    backend: str = "sitl"  # the autopilot's actuator backend (lockstep whichever it is)
    serial_baud: int | None = None  # vehicle link over a baud-paced pty pair instead of UDP
    hil: bool = False  # the paper's semi-physical rig: 1 Hz control, GPS as 1 Hz NMEA over a pty


@dataclass
class FlightResult:
    controller: str
    metrics: dict
    logs: list[str]
    wall_s: float  # from the mission upload to the end of the flight
    startup_s: float  # from starting the processes to the autopilot's first heartbeat
    plot: str | None = None


class FlyError(ChildProcessError):
    """A full-stack flight that could not be flown (an OSError, so the CLI prints one line)."""


class _ProcessExitedError(FlyError):
    """A child process ended early; :func:`fly` adds where its output is (processes.log)."""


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
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration: must be > 0 s, got {args.duration!r}")
    if not (math.isfinite(args.speedup) and args.speedup >= 0):
        raise ValueError(f"--speedup: must be >= 0, got {args.speedup!r}")
    mission = Path(args.mission) if args.mission else example_path("circle")
    wind = args.wind if args.wind is not None else ([] if args.mission else [PAPER_WIND])
    parse_wind(wind)  # a bad spec is said here (it names the --wind), not in the SITL's log
    stamp = time.strftime("%Y%m%d-%H%M%S")
    controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
    summary: dict = {"mission": str(mission), "logs": []}
    for controller in controllers:
        out = Path(args.out) / f"{stamp}-{controller}"
        options = FlyOptions(
            mission, controller, args.duration, args.speedup, args.realtime, wind, out, args.json,
            args.backend, args.serial, args.hil,
        )  # fmt: skip
        result = fly(options)
        summary[controller] = result.metrics
        summary["logs"] += result.logs
        summary.setdefault("plots", []).append(result.plot)
        summary.setdefault("wall_s", {})[controller] = result.wall_s
        if not args.json:
            shown = ", ".join(f"{k}={short(v)}" for k, v in result.metrics.items() if not isinstance(v, list))
            print(f"{controller}: {shown}")
            print(f"  logs: {', '.join(result.logs)}; plot: {result.plot}; {result.wall_s:.1f} s wall")
    if args.json:
        print(json.dumps(json_safe(summary), indent=2))
    return 0


def _ppf(*args: str) -> list[str]:
    return [sys.executable, "-m", "ppf", *args]


def fly(o: FlyOptions) -> FlightResult:
    """Fly one mission with one controller on the full stack; raises FlyError with one line."""
    items, file_home = load_mission(o.mission)
    home = DEFAULT_HOME if file_home is None else file_home
    o.out.mkdir(parents=True, exist_ok=True)
    gcs_port = free_udp_port()
    with contextlib.ExitStack() as stack:
        if o.serial_baud is None:
            vehicle_port = free_udp_port()
            while vehicle_port == gcs_port:
                vehicle_port = free_udp_port()
            ends = (f"udpout:127.0.0.1:{vehicle_port}", f"udpin:127.0.0.1:{vehicle_port}")
        else:
            ends = stack.enter_context(PtyPair(o.serial_baud)).paths
        nmea = stack.enter_context(PtyPair(NMEA_BAUD)).paths if o.hil else None
        return _fly(o, items, home, ends, gcs_port, nmea)


def _fly(
    o: FlyOptions,
    items: list[MissionItem],
    home: Home,
    ends: tuple[str, str],
    gcs_port: int,
    nmea: tuple[str, str] | None,
) -> FlightResult:
    sitl_log, ap_log = o.out / "sitl.mcap", o.out / "autopilot.mcap"
    baud = str(o.serial_baud or 115200)
    sitl_cmd = _ppf(
        "sitl", "--link", ends[0], "--baud", baud, "--duration", repr(o.duration_s),
        "--log", str(sitl_log), "--home", f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_m!r}",
    )  # fmt: skip
    sitl_cmd += ["--realtime"] if o.realtime else ["--speedup", repr(o.speedup)]
    for w in o.wind:
        sitl_cmd += ["--wind", w]
    ap_cmd = _ppf(
        "autopilot", "--vehicle", ends[1], "--baud", baud, "--gcs", f"udpout:127.0.0.1:{gcs_port}",
        "--state-dir", str(o.out / "state"), "--log", str(ap_log), "--controller", o.controller,
        "--backend", o.backend,
    )  # fmt: skip
    if not o.realtime:
        ap_cmd += ["--lockstep", "--wait-for-auto"]
    if nmea is not None:  # the semi-physical rig: position from 1 Hz NMEA, control at 1 Hz
        rate = str(HIL_RATE_HZ)
        sitl_cmd += ["--rate", rate, "--gps-rate", rate, "--nmea", nmea[0], "--nmea-rate", rate]
        sitl_cmd += ["--nmea-baud", str(NMEA_BAUD)]
        ap_cmd += ["--rate", rate, "--gps-nmea", nmea[1], "--gps-nmea-rate", rate]
        ap_cmd += ["--gps-nmea-baud", str(NMEA_BAUD)]
    gcs = Link(f"udpin:127.0.0.1:{gcs_port}", *GCS_IDS)
    t_start = time.monotonic()
    stderr = open(o.out / "processes.log", "wb")  # noqa: SIM115 - closed below
    procs: list[subprocess.Popen] = []
    try:
        for cmd in (ap_cmd, sitl_cmd):
            procs.append(subprocess.Popen(cmd, stdout=stderr, stderr=stderr))
        startup_s = _wait_heartbeat(gcs, procs, t_start)
        t_upload = time.monotonic()
        _upload(gcs, items, procs)
        _start(gcs, procs)
        _wait_end(procs, o, gcs)
        wall_s = time.monotonic() - t_upload
    except _ProcessExitedError as exc:  # the children's own words are in this run's processes.log
        raise FlyError(f"{exc} (see {o.out / 'processes.log'})") from None
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        stderr.close()
        gcs.close()
    m, arrays, path = truth_metrics(sitl_log, items, home)
    plot = _plot(o, path, arrays)
    return FlightResult(o.controller, m, [str(sitl_log), str(ap_log)], wall_s, startup_s, plot)


def _check_alive(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is not None and p.returncode != 0:
            name = p.args[3] if len(p.args) > 3 else "process"
            raise _ProcessExitedError(f"ppf {name} exited with code {p.returncode}")


def _receive(gcs: Link, timeout_s: float) -> list:
    select.select([gcs.fileno()], [], [], timeout_s)
    return gcs.receive()


def _wait_heartbeat(gcs: Link, procs, t0: float, timeout_s: float = 30.0) -> float:
    while time.monotonic() - t0 < timeout_s:
        _check_alive(procs)
        for msg in _receive(gcs, 0.1):
            if msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1:
                return time.monotonic() - t0
    raise FlyError(f"no heartbeat from ppf autopilot within {timeout_s:.0f} s")


def _upload(gcs: Link, items: list[MissionItem], procs) -> None:
    up = MissionUpload(items, (1, 1))
    gcs.send(up.start(time.monotonic()))
    while not up.done:
        _check_alive(procs)
        now = time.monotonic()
        for msg in _receive(gcs, 0.05):
            gcs.send(up.handle(msg, time.monotonic()))
        gcs.send(up.poll(now))
    if up.error:
        raise FlyError(f"mission upload failed: {up.error}")


def _start(gcs: Link, procs, timeout_s: float = 30.0) -> None:
    cmd = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, *set_mode_params(Mode.AUTO), 0, 0, 0, 0
    )
    t0 = time.monotonic()
    gcs.send([cmd])
    next_send = t0 + 1.0
    while time.monotonic() - t0 < timeout_s:
        _check_alive(procs)
        for msg in _receive(gcs, 0.05):
            if msg.get_type() == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                if msg.result == mavlink.MAV_RESULT_ACCEPTED:
                    return
                if msg.result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                    raise FlyError(f"the autopilot refused to start the mission (MAV_RESULT {msg.result})")
        if time.monotonic() >= next_send:  # e.g. no position yet: ask again
            gcs.send([cmd])
            next_send = time.monotonic() + 1.0
    raise FlyError("the autopilot did not start the mission")


def _wait_end(procs: list[subprocess.Popen], o: FlyOptions, gcs: Link) -> None:
    """Until the SITL ends the flight (its --duration); the autopilot must stay up meanwhile.
    The GCS keeps its 1 Hz heartbeat, so the autopilot's log holds no false "GCS link lost"."""
    pace = o.speedup if o.speedup > 0 else 5.0  # flat out is well above 5× on any machine we know
    if o.serial_baud is not None:  # the line paces lockstep: ≤ 400 bytes a 50 Hz tick, 8N1
        pace = min(pace, o.serial_baud / 10.0 / 400.0 / 50.0)
    limit = 60.0 + o.duration_s / (1.0 if o.realtime else pace)
    autopilot, sitl = procs
    deadline = time.monotonic() + limit
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
    )
    next_beat = 0.0
    while sitl.poll() is None:
        if time.monotonic() >= next_beat:
            gcs.send([heartbeat])
            gcs.receive()  # what the vehicle says meanwhile is in the autopilot's log
            next_beat = time.monotonic() + 1.0
        if autopilot.poll() is not None:
            raise _ProcessExitedError(f"ppf autopilot exited with code {autopilot.returncode} mid-flight")
        if time.monotonic() > deadline:
            raise FlyError(f"the flight did not end within {limit:.0f} s of wall time")
        time.sleep(0.1)
    if sitl.returncode != 0:
        raise _ProcessExitedError(f"ppf sitl exited with code {sitl.returncode}")


# ---- the summary, from the truth log ------------------------------------------------------------


def truth_arrays(sitl_log: Path) -> dict[str, np.ndarray]:
    """Per tick: time, truth state (16), and the command (δa, 0, T) from the SITL's log."""
    from ppf.sitl.model.dynamics import STATE_NAMES

    rows = [r.decoded for r in read_log(sitl_log).records if r.topic == "/sitl/truth"]
    if not rows:
        raise FlyError(f"{sitl_log}: no truth records")
    t = np.array([r["t_s"] for r in rows])
    states = np.array([[r[n] for n in STATE_NAMES] for r in rows])
    commands = np.array([[r["command_delta_a"], 0.0, r["command_thrust_N"]] for r in rows])
    return {"t_s": t, "states": states, "commands": commands}


def tracking(arrays: dict[str, np.ndarray], path: FlightPath, k_e_m: float, startup_s: float) -> dict:
    """Cross-track error, altitude target and segment per tick from the truth positions, with
    the autopilot's segment switching (guidance stepped from when control starts)."""
    g = Guidance(path, k_e_m)
    s = arrays["states"]
    e_p, alt, seg = [], [], []
    for t, x in zip(arrays["t_s"], s, strict=True):
        if t < startup_s - 1e-9:
            e_p.append(path.segments[0].project(x[0], x[1]).cross_track_m)
            alt.append(math.nan)
            seg.append(0)
            continue
        out = g.step(x[0], x[1], 0.0, 0.0)
        e_p.append(out.cross_track_m)
        alt.append(out.alt_ref_m)
        seg.append(out.segment)
    return {**arrays, "cross_track_m": np.array(e_p), "alt_target_m": np.array(alt), "segment": np.array(seg)}


def truth_metrics(sitl_log: Path, items: list[MissionItem], home: Home, wind_time_s: float | None = 200.0):
    arrays = truth_arrays(sitl_log)
    x0 = arrays["states"][0]
    path, _ = mission_path(items, home, start_ne=(float(x0[0]), float(x0[1])))
    cfg = FlightConfig()
    log = tracking(arrays, path, cfg.k_e_m, cfg.startup_delay_s)
    wind_time = wind_time_s if wind_time_s is not None and log["t_s"][-1] > wind_time_s else None
    return metrics.compute(log, default_params().thrust_max, wind_time), log, path


def in_process_reference(
    items: list[MissionItem],
    home: Home,
    duration_s: float,
    wind: list[str],
    controller: str = "smc",
    hil: bool = False,
) -> tuple[dict, FlightPath]:
    """The flight ``ppf fly`` makes, in one process: the same model, sensors and flight computer,
    with the measurements quantised exactly as the full stack carries them (MAVLink, or NMEA
    for ``hil``); the per-tick log arrays and the path."""
    rate = HIL_RATE_HZ if hil else FlightConfig().control_rate_hz
    sensors = SensorConfig(rate)
    first = Sensors(sensors).sample(0.0, np.array(PAPER_INITIAL_STATE))
    measure = nmea_measurement if hil else mavlink_measurement
    path, _ = mission_path(items, home, start_ne=measure(first, home).position_ned_m[:2])
    flight = FlightConfig(control_rate_hz=rate, controller=controller)
    wind_field = parse_wind(wind) if wind else None
    setup = FlightSetup(
        path, PAPER_INITIAL_STATE, duration_s, flight, default_params(), sensors, wind_field,
        mavlink_home=home, nmea=hil,
    )  # fmt: skip
    return run_in_process(setup).arrays(), path


def _plot(o: FlyOptions, path: FlightPath, log: dict) -> str | None:
    from .figures import scenario_figures

    files = scenario_figures("flight", path, {o.controller: log}, o.out)
    return str(files[0]) if files else None
