"""Ground-station load: ``ppf gcs`` fed telemetry at 50 Hz.

- ``gcs.cpu_percent_50hz`` (target ≤ 25 % of a core): ``ppf gcs`` headless, as a real process;
  its user + system CPU time over a window, from /proc, per wall second. The sender is in this
  process; only the GCS's own CPU is counted.
- ``gcs.key_latency_max_ms`` / ``_median_ms`` (target ≤ 100 ms): the app in this process,
  driven through Textual's test pilot; per tab key, the wall time from the key as the terminal
  delivers it until the tab is shown and one frame (1/60 s, Textual's screen update period)
  has been drawn, twelve presses while the telemetry flows.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from ppf.protocol.dialect import mavlink
from ppf.transport import Link, free_udp_port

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


def key_latencies_s(presses: int = 12) -> list[float]:
    """Seconds from a tab key to the tab shown and drawn, per press, with telemetry at 50 Hz."""
    import asyncio

    from textual import events
    from textual.widgets import TabbedContent

    from ppf.gcs.app import GcsApp
    from ppf.gcs.sources import LinkSource

    port = free_udp_port()
    stop = threading.Event()

    async def run() -> list[float]:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{port}"))
        async with app.run_test(size=(120, 40)) as pilot:
            model = app.source.session.model
            deadline = time.monotonic() + 20.0
            while len(model.trail) <= 50:  # the telemetry flows
                if time.monotonic() > deadline:
                    raise RuntimeError("no telemetry reached the ground station")
                await pilot.pause(0.05)
            tabs = app.query_one(TabbedContent)
            keys = [("2", "mission"), ("3", "params"), ("4", "messages"), ("1", "flight")]
            latencies = []
            for k in range(presses):
                key, tab = keys[k % len(keys)]
                t0 = time.perf_counter()
                app.post_message(events.Key(key, key))
                while tabs.active != tab and time.perf_counter() - t0 < 2.0:
                    await asyncio.sleep(0.001)
                await asyncio.sleep(1 / 60)
                latencies.append(time.perf_counter() - t0)
                await pilot.pause(0.2)
            return latencies

    sender = threading.Thread(target=telemetry_at_50_hz, args=(port, stop), daemon=True)
    sender.start()
    try:
        return asyncio.run(run())
    finally:
        stop.set()
        sender.join(timeout=5)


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
        time.sleep(2.0 if quick else 3.0)  # start-up (imports, first layout) is not the steady load
        window = 2.0 if quick else 10.0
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
    keys = sorted(key_latencies_s(4 if quick else 12))
    return {
        "cpu_percent_50hz": 100.0 * (c1 - c0) / (t1 - t0),
        "telemetry_messages_per_s": rate[0] if rate else math.nan,
        "key_latency_median_ms": 1000.0 * keys[len(keys) // 2],
        "key_latency_max_ms": 1000.0 * keys[-1],
    }
