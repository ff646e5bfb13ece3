"""The vehicle link over a serial line: ``ppf sitl`` and ``ppf autopilot`` on the two ends of a
virtual null-modem cable (real ptys, paced to the baud rate), flying exactly as over UDP, with
the ArduPilot backend as on a Pixhawk's USB port."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
from fullstack import from_vehicle, ppf, running_stack

from ppf.protocol import topics
from ppf.stack.summary import truth_arrays
from ppf.telemetry import read_log


def _fly(out, *extra: str) -> dict:
    """``ppf fly`` for 25 s of sim time (the controllers start at 20 s), the summary as JSON."""
    proc = subprocess.run(
        ppf("fly", "--duration", "25", "--wind", "1,2,0@21", "--out", str(out), "--json", *extra),
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_ardupilot_backend_over_a_serial_line_flies_exactly_as_over_udp(tmp_path):
    """DO_SET_SERVO per output on a serial line, in lockstep: the SITL steps once all three
    outputs are set. The same messages in the same order whatever carries them, so the same
    flight, bit for bit; the line only sets the pace (460800 baud here, a quarter of 115200's
    wall time: the bytes and their order are the same at any baud)."""
    serial = _fly(tmp_path / "serial", "--backend", "ardupilot", "--serial", "460800")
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
    command_topic = topics.mavlink_topic(topics.VEHICLE_LINK, "out", "COMMAND_LONG")
    servo = [r for r in servo_log.records if r.topic == command_topic]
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
    second_log = tmp_path / "sitl2.mcap"
    with running_stack(tmp_path, ("--speedup", "4"), serial_baud=921600) as s, s.client() as gcs:
        gcs.wait_sim_time(5.0, timeout_s=30)
        first_ms = gcs.sim_time_ms
        s.kill("sitl")  # unplugged
        gcs.wait_text("vehicle link lost")
        s.start("sitl", s.sitl_command(second_log))
        gcs.wait_text("vehicle link regained")
        # The new simulation's clock started again at zero, and runs on.
        gcs.wait_for(lambda m: from_vehicle("SYSTEM_TIME")(m) and m.time_boot_ms < first_ms)
        gcs.wait_sim_time(2.5)
        s.check()
    truth = [r.decoded["t_s"] for r in read_log(second_log).records if r.topic == topics.SITL_TRUTH]
    assert truth[-1] > 2.0  # the new simulation ran: the autopilot answered its lockstep ticks
