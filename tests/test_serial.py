"""The vehicle link over a serial line: ``ppf sitl`` and ``ppf autopilot`` on the two ends of a
virtual null-modem cable (real ptys, paced to the baud rate), flying exactly as over UDP, with
the ArduPilot backend as on a Pixhawk's USB port."""

from __future__ import annotations

import json
import os
import subprocess
import time

import numpy as np
from fullstack import autopilot_command, ppf, wait_for

from ppf.experiments.fly import truth_arrays
from ppf.telemetry import read_log
from ppf.telemetry.link import Link, free_udp_port
from ppf.telemetry.ptypair import PtyPair


def _fly(out, *extra: str) -> dict:
    """``ppf fly`` for 25 s of sim time (the controllers start at 20 s), the summary as JSON."""
    proc = subprocess.run(
        ppf("fly", "--duration", "25", "--wind", "1,2,0@21", "--out", str(out), "--json", *extra),
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_ardupilot_backend_over_115200_baud_flies_exactly_as_over_udp(tmp_path):
    """DO_SET_SERVO per output on a 115200-baud serial line, in lockstep: the SITL steps once all
    three outputs are set. The same messages in the same order whatever carries them, so the
    same flight, bit for bit; the line only sets the pace."""
    serial = _fly(tmp_path / "serial", "--backend", "ardupilot", "--serial", "115200")
    udp = _fly(tmp_path / "udp", "--backend", "ardupilot")
    hil_controls = _fly(tmp_path / "sitl-backend")
    a, b, c = (
        truth_arrays(next(p for p in s["logs"] if p.endswith("sitl.mcap")))
        for s in (serial, udp, hil_controls)
    )
    assert len(a["t_s"]) == len(b["t_s"]) == 1250
    assert np.array_equal(a["states"], b["states"])
    assert serial["smc"] == udp["smc"]
    # Against HIL_ACTUATOR_CONTROLS the only difference is PWM's 1 µs step (1/1000 of each
    # output's travel; for thrust 0.27 N of 273 N), which over 5 s of control moves the payload
    # by millimetres to a centimetre (1.2 cm over 10 s of control, mostly in altitude).
    assert 0 < np.max(np.abs(a["states"][:, :3] - c["states"][:, :3])) < 0.05
    servo_log = read_log(next(p for p in serial["logs"] if p.endswith("autopilot.mcap")))
    servo = [r for r in servo_log.records if r.topic == "/mavlink/vehicle/out/COMMAND_LONG"]
    sent = [r for r in servo if r.decoded["command"] == 183]  # MAV_CMD_DO_SET_SERVO
    assert len(sent) >= 3 * 1250 - 3  # three DO_SET_SERVO a tick, every tick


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
