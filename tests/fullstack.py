"""Real ``ppf sitl`` + ``ppf autopilot`` processes on free loopback ports, for the tests."""

from __future__ import annotations

import contextlib
import select
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ppf.telemetry.link import Link, free_udp_port


@dataclass
class Stack:
    gcs_port: int
    vehicle_port: int
    state_dir: Path
    log: Path
    sitl_log: Path
    procs: dict[str, subprocess.Popen]

    def gcs_link(self, sysid: int = 255, compid: int = 190) -> Link:
        return Link(f"udpin:127.0.0.1:{self.gcs_port}", sysid, compid)


def ppf(*args: str) -> list[str]:
    return [sys.executable, "-m", "ppf", *args]


def sitl_command(vehicle_port: int, log: Path, *extra: str) -> list[str]:
    return ppf("sitl", "--link", f"udpout:127.0.0.1:{vehicle_port}", "--log", str(log), *extra)


def autopilot_command(vehicle_port: int, gcs_port: int, state: Path, log: Path, *extra: str) -> list[str]:
    return ppf(
        "autopilot", "--vehicle", f"udpin:127.0.0.1:{vehicle_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}",
        "--state-dir", str(state), "--log", str(log), *extra,
    )  # fmt: skip


@contextlib.contextmanager
def running_stack(tmp: Path, sitl_args=("--speedup", "2"), autopilot_args=(), gcs_port: int | None = None):
    """Start both processes; stop them (SIGTERM, so logs are closed) on exit."""
    vehicle_port, gcs_port = free_udp_port(), gcs_port or free_udp_port()
    state, log, sitl_log = tmp / "state", tmp / "autopilot.mcap", tmp / "sitl.mcap"
    out = open(tmp / "processes.log", "ab")  # noqa: SIM115
    procs = {
        "autopilot": subprocess.Popen(
            autopilot_command(vehicle_port, gcs_port, state, log, *autopilot_args), stdout=out, stderr=out
        ),
        "sitl": subprocess.Popen(sitl_command(vehicle_port, sitl_log, *sitl_args), stdout=out, stderr=out),
    }
    try:
        yield Stack(gcs_port, vehicle_port, state, log, sitl_log, procs)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        out.close()


def receive(link: Link) -> list:
    """Messages put back by :func:`wait_for`, then ``link.receive()``; every STATUSTEXT is also
    kept in ``link.statustexts`` for later checks."""
    pending = link.__dict__.setdefault("pending", [])
    fresh = link.receive()
    link.__dict__.setdefault("statustexts", []).extend(m.text for m in fresh if m.get_type() == "STATUSTEXT")
    msgs = pending + fresh
    pending.clear()
    return msgs


def wait_for(link: Link, predicate, timeout_s: float = 20.0):
    """Receive until a message satisfies ``predicate``; returns it (AssertionError on timeout)."""
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        select.select([link.fileno()], [], [], 0.05)
        msgs = receive(link)
        for i, msg in enumerate(msgs):
            seen.append(msg.get_type())
            if predicate(msg):
                link.pending.extend(msgs[i + 1 :])  # the rest of the batch waits for the next call
                return msg
    raise AssertionError(f"timed out; saw {sorted(set(seen))}")


def start_mission(link: Link, timeout_s: float = 30.0) -> None:
    """MAV_CMD_MISSION_START, repeated while the autopilot answers TEMPORARILY_REJECTED (it has
    no position from the vehicle yet), as a pilot would press start again."""
    from pymavlink.dialects.v20 import common as mavlink

    start = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + timeout_s
    while True:
        link.send([start])
        ack = wait_for(
            link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_MISSION_START
        )
        if ack.result == mavlink.MAV_RESULT_ACCEPTED:
            return
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED, ack.result
        assert time.monotonic() < deadline, "the autopilot never had a position to start from"
        time.sleep(0.3)
