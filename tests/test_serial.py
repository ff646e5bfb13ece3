"""The vehicle link over a serial line: ``ppf sitl`` and ``ppf autopilot`` on the two ends of a
virtual null-modem cable (real ptys, paced to the baud rate), flying exactly as over UDP."""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np
from fullstack import autopilot_command, ppf, wait_for

from experiments.fly import truth_arrays
from telemetry import read_log
from telemetry.link import Link, free_udp_port
from telemetry.ptypair import PtyPair


def _fly(tmp, vehicle_args: tuple[str, str], duration_s: float) -> dict:
    sitl_end, autopilot_end = vehicle_args
    log, out = tmp / "sitl.mcap", open(tmp / "processes.log", "ab")  # noqa: SIM115
    sitl = subprocess.Popen(
        ppf("sitl", "--link", sitl_end, "--baud", "921600", "--speedup", "0", "--duration", str(duration_s),
            "--wind", "1,2,0@5", "--log", str(log)),
        stdout=out, stderr=out,
    )  # fmt: skip
    cmd = autopilot_command(0, free_udp_port(), tmp / "state", tmp / "ap.mcap")
    cmd[cmd.index("--vehicle") + 1] = autopilot_end
    autopilot = subprocess.Popen([*cmd, "--baud", "921600"], stdout=out, stderr=out)
    try:
        sitl.wait(timeout=300)
    finally:
        autopilot.terminate()
        autopilot.wait(timeout=10)
        out.close()
    assert sitl.returncode == 0
    return truth_arrays(log)


def test_serial_vehicle_link_flies_exactly_as_udp(tmp_path):
    (tmp_path / "serial").mkdir()
    (tmp_path / "udp").mkdir()
    with PtyPair(921600) as pair:
        t0 = time.monotonic()
        serial = _fly(tmp_path / "serial", pair.paths, 30.0)
        wall = time.monotonic() - t0
        assert pair.bytes_moved[0] > 0 and pair.bytes_moved[1] > 0
    port = free_udp_port()
    udp = _fly(tmp_path / "udp", (f"udpout:127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"), 30.0)
    # Lockstep: the same messages in the same order whatever carries them, so the same flight.
    assert len(serial["t_s"]) == len(udp["t_s"]) == 1500
    assert np.array_equal(serial["states"], udp["states"])
    assert wall < 120.0, "a 921600-baud line carries a 50 Hz lockstep bundle with room to spare"


def test_serial_pair_command_prints_two_devices():
    proc = subprocess.Popen(ppf("serial-pair", "--baud", "57600"), stdout=subprocess.PIPE, text=True)
    try:
        a, b = proc.stdout.readline().split()
        assert os.path.exists(a) and os.path.exists(b) and a != b
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_unplug_the_sitl_mid_flight_and_plug_it_back(tmp_path):
    """Kill ``ppf sitl`` on the serial line and start it again: the autopilot survives, reports
    the lost vehicle link, and flies the new one (whose clock starts again at zero)."""
    gcs_port = free_udp_port()
    out = open(tmp_path / "processes.log", "ab")  # noqa: SIM115
    with PtyPair(921600) as pair:
        sitl_end, autopilot_end = pair.paths

        def start_sitl(log):
            return subprocess.Popen(
                ppf("sitl", "--link", sitl_end, "--baud", "921600", "--speedup", "1", "--log", str(log)),
                stdout=out, stderr=out,
            )  # fmt: skip

        cmd = autopilot_command(0, gcs_port, tmp_path / "state", tmp_path / "ap.mcap")
        cmd[cmd.index("--vehicle") + 1] = autopilot_end
        autopilot = subprocess.Popen([*cmd, "--baud", "921600"], stdout=out, stderr=out)
        link = Link(f"udpin:127.0.0.1:{gcs_port}", 255, 190)
        first = start_sitl(tmp_path / "sitl1.mcap")
        try:
            wait_for(link, lambda m: m.get_type() == "GLOBAL_POSITION_INT", timeout_s=30)
            first.kill()  # unplugged
            first.wait(timeout=10)
            wait_for(link, lambda m: False if m.get_type() != "STATUSTEXT" else "vehicle link lost" in m.text)
            second = start_sitl(tmp_path / "sitl2.mcap")
            wait_for(link, lambda m: m.get_type() == "STATUSTEXT" and "vehicle link regained" in m.text)
            time.sleep(3.0)
            assert autopilot.poll() is None and second.poll() is None
            second.terminate()
            second.wait(timeout=10)
        finally:
            for p in (autopilot, first):
                if p.poll() is None:
                    p.terminate()
                    p.wait(timeout=10)
            link.close()
            out.close()
    truth = [r.decoded["t_s"] for r in read_log(tmp_path / "sitl2.mcap").records if r.topic == "/sitl/truth"]
    assert truth[-1] > 2.0  # the new simulation ran: the autopilot answered its lockstep ticks
