"""Full-stack speed: ``ppf fly``'s 400 s circle (two processes, lockstep over UDP, both logging),
the same without logs, the processes' start-up, and the autopilot's latency in real-time mode.

Targets: circle real-time factor ≥ 100 with logging on (wall from upload to the end), start-up
(command to first heartbeat) ≤ 2 s, latency p99 (vehicle datagram read → actuator command sent,
measured inside the autopilot and logged per step, in real-time mode) ≤ 1 ms.

What a tick costs beyond the wire: ``tick_work_us`` is the wall per 50 Hz tick of the logged
circle less the loopback UDP round trip measured in the same run (the floor two processes
taking turns cannot go under), ``tick_work_nolog_us`` the same without logs;
``python -m ppf.benchmarks.tick_budget`` splits a tick into its parts (docs/performance.md).

Signing (issue 12): the same circle with every link signed (``ppf fly --signing``), and what
signing costs one lockstep tick in-process: the SITL's bundle packed and parsed, the actuator
command packed and parsed, signed and checked, beside the same unsigned (the anchor).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ppf.missions.examples import example_path
from ppf.protocol import topics
from ppf.stack.fly import FlyOptions, fly
from ppf.telemetry import read_log

_ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
while True:
    data, addr = s.recvfrom(2048)
    if data == b"stop":
        break
    s.sendto(data, addr)
"""


def udp_round_trip_us(n: int = 3000) -> float:
    """Median time for a 120-byte datagram to go to another process and back over loopback:
    the floor under one lockstep tick (two processes taking turns)."""
    echo = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    try:
        port = int(echo.stdout.readline())
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.settimeout(5.0)
            times = []
            for _ in range(n):
                t0 = time.perf_counter()
                s.sendto(b"x" * 120, ("127.0.0.1", port))
                s.recv(2048)
                times.append(time.perf_counter() - t0)
            s.sendto(b"stop", ("127.0.0.1", port))
    finally:
        echo.wait(timeout=10)
    return float(np.median(times) * 1e6)


def signing_us_per_tick(ticks: int = 2000) -> tuple[float, float]:
    """(unsigned, signed) µs for one tick's vehicle-link traffic, both ways, packed and parsed
    as the links do it (the tick's fast path, ``ppf.transport.fastframe``): a bundle of a tick
    without the lower-rate streams (ATTITUDE, GLOBAL_POSITION_INT, SYSTEM_TIME) and its
    HIL_ACTUATOR_CONTROLS."""
    from ppf.missions.geo import DEFAULT_HOME
    from ppf.protocol import actuators
    from ppf.protocol.ids import COMPANION, VEHICLE
    from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
    from ppf.sitl.vehicle import SitlVehicle
    from ppf.transport.fastframe import FastFrames
    from ppf.transport.signing import SigningMAVLink, key_from_passphrase, timestamp_now

    vehicle = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    vehicle.bundle()  # the first has the heartbeat and the home too
    bundle = vehicle.bundle()
    command = actuators.encode("sitl", (0.1, 0.2, 0.5), lockstep=True)
    results = []
    for signed in (False, True):
        ends = [SigningMAVLink(None, *ids) for ids in (VEHICLE, COMPANION, COMPANION, VEHICLE)]
        if signed:
            key, t0 = key_from_passphrase("bench"), timestamp_now(time.time())
            for end in ends:
                end.enable_signing(key, t0)
        sitl_out, ap_in, ap_out, sitl_in = (FastFrames(end) for end in ends)
        t_start = time.perf_counter()
        for _ in range(ticks):
            ap_in.parse(b"".join(sitl_out.pack(m) for m in bundle), 64, [])
            sitl_in.parse(b"".join(ap_out.pack(m) for m in command), 64, [])
        results.append((time.perf_counter() - t_start) / ticks * 1e6)
    return results[0], results[1]


def _position(msg) -> bool:
    return msg.get_type() == "GLOBAL_POSITION_INT" and msg.get_srcSystem() == 1


def circle_without_logs(duration_s: float, out: Path) -> float:
    """Wall seconds from the upload to the end of ``ppf fly``'s circle with neither process
    logging (``ppf sitl`` without ``--log``, ``ppf autopilot --no-log``)."""
    from ppf.missions.formats import load_mission
    from ppf.protocol.modes import Mode
    from ppf.stack.launcher import Stack, StackSpec

    items, _ = load_mission(example_path("circle"))
    sitl = ["--duration", repr(duration_s), "--speedup", "0", "--wind", "1,2,0@200"]
    spec = StackSpec(out, sitl, ["--controller", "smc", "--lockstep", "--wait-for-auto"], logs=False)
    with Stack(spec) as stack, stack.start_all().client() as gcs:
        gcs.connect()
        gcs.wait_for(_position, 60.0, "the vehicle's first position")  # as ppf fly times it
        t0 = time.monotonic()
        gcs.upload(items)
        gcs.set_mode(Mode.AUTO)
        sitl_proc = stack.procs["sitl"]
        deadline = t0 + 60.0 + duration_s
        while sitl_proc.poll() is None and time.monotonic() < deadline:
            gcs.pump(0.05)
        return time.monotonic() - t0


def run(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        duration = 40.0 if quick else 400.0
        lockstep = fly(FlyOptions(example_path("circle"), duration_s=duration, wind=["1,2,0@200"],
                                  out=Path(tmp) / "lockstep", quiet=True))  # fmt: skip
        nolog_duration = 10.0 if quick else duration
        nolog_s = circle_without_logs(nolog_duration, Path(tmp) / "nolog")
        signed_s = 10.0 if quick else duration
        signed = fly(FlyOptions(example_path("circle"), duration_s=signed_s, wind=["1,2,0@200"],
                                out=Path(tmp) / "signed", quiet=True, signing=True))  # fmt: skip
        realtime = fly(FlyOptions(example_path("circle"), duration_s=6.0 if quick else 30.0, realtime=True,
                                  out=Path(tmp) / "realtime", quiet=True))  # fmt: skip
        log = next(p for p in realtime.logs if p.endswith("autopilot.mcap"))
        latency = [
            r.decoded["latency_ms"] for r in read_log(log).records if r.topic == topics.AUTOPILOT_INTERNALS
        ]
        latency = np.array([x for x in latency if x is not None])
    rtt_us = udp_round_trip_us(500 if quick else 3000)
    unsigned_us, signed_us = signing_us_per_tick(200 if quick else 2000)
    ticks = duration * 50.0  # 50 Hz
    return {
        "circle_realtime_factor": duration / lockstep.wall_s,
        "circle_nolog_realtime_factor": nolog_duration / nolog_s,
        # Wall per tick less the round trip: what the two processes' work adds to the wire.
        "tick_work_us": 1e6 * lockstep.wall_s / ticks - rtt_us,
        "tick_work_nolog_us": 1e6 * nolog_s / (nolog_duration * 50.0) - rtt_us,
        "circle_signed_realtime_factor": signed_s / signed.wall_s,
        "tick_link_unsigned_us": unsigned_us,  # the anchor for the next
        "tick_link_signed_us": signed_us,
        # 50 Hz lockstep can go no faster than one round trip per tick, even with no work at all.
        "udp_round_trip_us": rtt_us,
        "lockstep_ceiling_realtime_factor": 0.02 / (rtt_us * 1e-6),
        "startup_s": lockstep.startup_s,
        "autopilot_latency_p99_ms": float(np.percentile(latency, 99)),
        "autopilot_latency_median_ms": float(np.median(latency)),
    }
