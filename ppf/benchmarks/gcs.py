"""Ground-station load: ``ppf gcs`` (headless, as a real process) fed telemetry at 50 Hz.

Issue target: with telemetry at 50 Hz the GCS process uses ≤ 25 % of a core
(``gcs.cpu_percent_50hz``: its user + system CPU time over a window, from /proc, per wall
second). The sender is in this process; only the GCS's own CPU is counted.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from ppf.telemetry.link import Link, free_udp_port

INTERNAL_NAMES = (b"lat_e1", b"lat_sigma", b"lat_z3", b"alt_e1", b"alt_sigma", b"alt_z3", b"xtrack_m")


def telemetry_at_50_hz(port: int, stop: threading.Event) -> float:
    """What a busy vehicle sends to its GCS, to udpout ``port``: ATTITUDE, GLOBAL_POSITION_INT
    and seven controller internals at 50 Hz, a heartbeat at 1 Hz, until ``stop``. Returns the
    messages sent per second."""
    link = Link(f"udpout:127.0.0.1:{port}", 1, 1)
    sent, k = 0, 0
    t0 = time.monotonic()
    try:
        while not stop.is_set():
            t_ms = 20 * k
            msgs = [
                mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, (0.01 * k) % 6.28, 0.0, 0.0, 0.0),
                mavlink.MAVLink_global_position_int_message(
                    t_ms, 491000000 + k, 87000000 + k, 270000, 160000, 500, 500, 0, 4500
                ),
                *(
                    mavlink.MAVLink_named_value_float_message(t_ms, n, math.sin(0.01 * k))
                    for n in INTERNAL_NAMES
                ),
            ]
            if k % 50 == 0:
                msgs.append(
                    mavlink.MAVLink_heartbeat_message(
                        mavlink.MAV_TYPE_PARAFOIL,
                        mavlink.MAV_AUTOPILOT_GENERIC,
                        0,
                        0,
                        mavlink.MAV_STATE_ACTIVE,
                        3,
                    )
                )
            link.send(msgs)
            sent += len(msgs)
            k += 1
            time.sleep(max(0.0, t0 + 0.02 * k - time.monotonic()))
    finally:
        link.close()
    return sent / max(1e-9, time.monotonic() - t0)


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def run(quick: bool = False) -> dict[str, float]:
    port = free_udp_port()
    stop = threading.Event()
    gcs = subprocess.Popen(
        [sys.executable, "-m", "ppf", "gcs", f"udpin:127.0.0.1:{port}", "--headless"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rate: list[float] = []
    sender = threading.Thread(target=lambda: rate.append(telemetry_at_50_hz(port, stop)), daemon=True)
    sender.start()
    try:
        time.sleep(3.0)  # start-up (imports, first layout) is not the steady load
        window = 3.0 if quick else 10.0
        c0, t0 = _cpu_s(gcs.pid), time.monotonic()
        time.sleep(window)
        c1, t1 = _cpu_s(gcs.pid), time.monotonic()
        if gcs.poll() is not None:
            raise RuntimeError(f"ppf gcs exited with code {gcs.returncode} during the benchmark")
    finally:
        stop.set()
        sender.join(timeout=5)
        gcs.terminate()
        try:
            gcs.wait(timeout=10)
        except subprocess.TimeoutExpired:
            gcs.kill()
    return {
        "cpu_percent_50hz": 100.0 * (c1 - c0) / (t1 - t0),
        "telemetry_messages_per_s": rate[0] if rate else math.nan,
    }
