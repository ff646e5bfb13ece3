"""Full-stack speed: ``ppf fly``'s 400 s circle (two processes, lockstep over UDP, both logging),
the processes' start-up, and the autopilot's latency in real-time mode.

Targets: circle real-time factor ≥ 100 (wall from upload to the end), start-up (command
to first heartbeat) ≤ 2 s, latency p99 (vehicle datagram read → actuator command sent,
measured inside the autopilot and logged per step) ≤ 2 ms.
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


def run(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        duration = 40.0 if quick else 400.0
        lockstep = fly(FlyOptions(example_path("circle"), duration_s=duration, wind=["1,2,0@200"],
                                  out=Path(tmp) / "lockstep", quiet=True))  # fmt: skip
        realtime = fly(FlyOptions(example_path("circle"), duration_s=6.0 if quick else 30.0, realtime=True,
                                  out=Path(tmp) / "realtime", quiet=True))  # fmt: skip
        log = next(p for p in realtime.logs if p.endswith("autopilot.mcap"))
        latency = [
            r.decoded["latency_ms"] for r in read_log(log).records if r.topic == topics.AUTOPILOT_INTERNALS
        ]
        latency = np.array([x for x in latency if x is not None])
    rtt_us = udp_round_trip_us(500 if quick else 3000)
    return {
        "circle_realtime_factor": duration / lockstep.wall_s,
        # 50 Hz lockstep can go no faster than one round trip per tick, even with no work at all.
        "udp_round_trip_us": rtt_us,
        "lockstep_ceiling_realtime_factor": 0.02 / (rtt_us * 1e-6),
        "startup_s": lockstep.startup_s,
        "autopilot_latency_p99_ms": float(np.percentile(latency, 99)),
        "autopilot_latency_median_ms": float(np.median(latency)),
    }
