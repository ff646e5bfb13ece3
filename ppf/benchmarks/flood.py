"""A flood on the GCS link (issue 12, point 5): does the control loop keep its pace, and does the
ground station's every command still get its answer?

The stack flies the circle in lockstep at speedup 1 (the SITL paces sim time to the wall clock,
so any tick the autopilot answers late makes sim time fall behind). A second sender floods the
autopilot's GCS link with ``FLOOD_HZ`` frames a second from the ground station's own ids: the
worst a buggy ground station on the same radio does, every frame one the vehicle must act on
(PARAM_SET, which once rewrote params.json each time; PARAM_REQUEST_READ; REQUEST_MESSAGE).
Meanwhile the real ground station sets a parameter to a new value twice a second and waits for
each answer.

Figures:

- ``flood_frames_per_s``: what the flood achieved;
- ``sim_lag_s``: wall time minus sim time over the flood (0: lockstep kept pace);
- ``sim_per_wall``: sim seconds per wall second over the flood (1.0: on time);
- ``commands_sent`` / ``commands_answered``: the ground station's PARAM_SETs and their answers;
- ``tick_latency_p99_ms``: the autopilot's vehicle datagram → actuator command during the flood;
- ``gcs_drops``: frames the autopilot's GCS link refused (0: the flood was all well-formed).

``python -m ppf.benchmarks.flood [--quick] [--rate HZ] [--json]``; part of ``ppf bench``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import GCS, VEHICLE
from ppf.protocol.parameters import param_name
from ppf.stack.client import Timeout
from ppf.stack.launcher import Stack, StackSpec
from ppf.telemetry import read_log
from ppf.transport import Link

FLOOD_HZ = 2000.0
BURST = 20  # frames per send: the flood goes out every 10 ms at 2000/s
COMMAND_PERIOD_S = 0.5
COMMAND_TIMEOUT_S = 5.0  # an answer later than this counts as lost
PARAM = "HOLD_RADIUS"  # the ground station's parameter: new values it can take safely


def _flood_frames() -> list:
    """One round of the flood: frames the vehicle has to act on."""
    real32 = mavlink.MAV_PARAM_TYPE_REAL32
    return [
        mavlink.MAVLink_param_set_message(*VEHICLE, b"FS_GCS_TIMEOUT", 5.0, real32),
        mavlink.MAVLink_param_request_read_message(*VEHICLE, b"HOLD_RADIUS", -1),
        mavlink.MAVLink_command_long_message(
            *VEHICLE,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            0,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            0,
            0,
            0,
            0,
            0,
            0,
        ),
        mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3),
    ]


class Flood(threading.Thread):
    """Sends ``rate_hz`` frames a second to ``address`` until stopped, from the GCS's own ids
    (another socket, as a second program on the ground station's radio would)."""

    def __init__(self, address: tuple[str, int], rate_hz: float) -> None:
        super().__init__(daemon=True, name="flood")
        self.link = Link(f"udpout:{address[0]}:{address[1]}", GCS[0], GCS[1] + 1)
        self.rate_hz, self.sent = rate_hz, 0
        self.stopping = threading.Event()
        self.t0 = self.t1 = 0.0

    def run(self) -> None:
        frames = _flood_frames()
        self.t0 = time.monotonic()
        while not self.stopping.is_set():
            due = int((time.monotonic() - self.t0) * self.rate_hz)
            n = min(BURST, due - self.sent)
            if n > 0:
                self.link.send([frames[(self.sent + i) % len(frames)] for i in range(n)])
                self.sent += n
            else:
                time.sleep(0.002)
        self.t1 = time.monotonic()
        self.link.close()


def run(quick: bool = False, rate_hz: float = FLOOD_HZ) -> dict:
    flood_s = 10.0 if quick else 40.0
    items, _ = load_mission(example_path("circle"))
    with tempfile.TemporaryDirectory(prefix="ppf-flood-") as tmp:
        spec = StackSpec(Path(tmp), ("--speedup", "1", "--duration", str(flood_s + 60.0)))
        with Stack(spec) as stack, stack.start_all().client() as gcs:
            address = gcs.connect().link_source
            gcs.upload(items)
            gcs.start_mission()
            gcs.wait_sim_time(3.0)
            flood = Flood(address, rate_hz)
            wall0, sim0 = _sim_clock(gcs)
            flood.start()
            sent = answered = 0
            value = 60.0
            t_start = next_s = time.monotonic()
            while time.monotonic() - t_start < flood_s:
                if time.monotonic() >= next_s:
                    next_s += COMMAND_PERIOD_S
                    value = 60.0 if value != 60.0 else 61.0
                    sent += 1
                    answered += _set(gcs, value)
                gcs.pump(0.02)
            wall1, sim1 = _sim_clock(gcs)
            flood.stopping.set()
            flood.join()
        internals = [
            r for r in read_log(stack.autopilot_log).records if r.topic == topics.AUTOPILOT_INTERNALS
        ]
        refused = [r for r in read_log(stack.autopilot_log).records if r.topic.endswith("/gcs/in/raw")]
    during = [r.decoded["latency_ms"] for r in internals if sim0 <= r.log_time_ns / 1e9 <= sim1]
    latency = np.array([x for x in during if x is not None] or [np.nan])
    return {
        "flood_frames_per_s": flood.sent / max(flood.t1 - flood.t0, 1e-9),
        "flood_s": wall1 - wall0,
        "sim_lag_s": (wall1 - wall0) - (sim1 - sim0),
        "sim_per_wall": (sim1 - sim0) / (wall1 - wall0),
        "commands_sent": sent,
        "commands_answered": answered,
        "tick_latency_p99_ms": float(np.nanpercentile(latency, 99)),
        "gcs_drops": len(refused),
    }


def _sim_clock(gcs) -> tuple[float, float]:
    """(wall s, sim s) at the arrival of the next SYSTEM_TIME (1 Hz on the GCS link)."""
    m = gcs.wait_for(lambda m: m.get_type() == "SYSTEM_TIME" and m.get_srcSystem() == VEHICLE[0])
    return time.monotonic(), m.time_boot_ms / 1000.0


def _set(gcs, value: float) -> int:
    """PARAM_SET ``value``; 1 if the vehicle answers with it within COMMAND_TIMEOUT_S, else 0."""
    real32 = mavlink.MAV_PARAM_TYPE_REAL32
    gcs.link.send([mavlink.MAVLink_param_set_message(*VEHICLE, PARAM.encode(), value, real32)])
    try:
        gcs.wait_for(
            lambda m: (
                m.get_type() == "PARAM_VALUE" and param_name(m.param_id) == PARAM and m.param_value == value
            ),
            COMMAND_TIMEOUT_S,
        )
    except Timeout:
        return 0
    return 1


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m ppf.benchmarks.flood", description=(__doc__ or "").splitlines()[0]
    )
    p.add_argument("--quick", action="store_true", help="10 s of flood instead of 40")
    p.add_argument("--rate", type=float, default=FLOOD_HZ, help=f"frames per second (default {FLOOD_HZ:g})")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    figures = run(args.quick, args.rate)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for name, value in figures.items():
            print(f"flood.{name:24s} {value:14.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
