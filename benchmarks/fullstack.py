"""Full-stack speed: ``ppf fly``'s 400 s circle (two processes, lockstep over UDP, both logging),
the processes' start-up, and the autopilot's latency in real-time mode.

Issue targets: circle real-time factor ≥ 100 (wall from upload to the end), start-up (command
to first heartbeat) ≤ 2 s, latency p99 (vehicle datagram read → actuator command sent,
measured inside the autopilot and logged per step) ≤ 2 ms.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from experiments.fly import FlyOptions, fly
from missions.examples import example_path
from telemetry import read_log


def run(quick: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        duration = 100.0 if quick else 400.0
        lockstep = fly(FlyOptions(example_path("circle"), duration_s=duration, wind=["1,2,0@200"],
                                  out=Path(tmp) / "lockstep", quiet=True))  # fmt: skip
        realtime = fly(FlyOptions(example_path("circle"), duration_s=10.0 if quick else 30.0, realtime=True,
                                  out=Path(tmp) / "realtime", quiet=True))  # fmt: skip
        log = next(p for p in realtime.logs if p.endswith("autopilot.mcap"))
        latency = [
            r.decoded["latency_ms"] for r in read_log(log).records if r.topic == "/autopilot/internals"
        ]
        latency = np.array([x for x in latency if x is not None])
    return {
        "circle_realtime_factor": duration / lockstep.wall_s,
        "startup_s": lockstep.startup_s,
        "autopilot_latency_p99_ms": float(np.percentile(latency, 99)),
        "autopilot_latency_median_ms": float(np.median(latency)),
    }
