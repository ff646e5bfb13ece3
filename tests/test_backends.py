"""Every actuator backend moves the right surface in ``ppf sitl`` (a real process on real UDP),
and the autopilot flies the SITL through a hardware backend."""

from __future__ import annotations

import os
import subprocess
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from fullstack import ppf, receive, running_stack, start_mission, wait_for
from pymavlink.dialects.v20 import common as mavlink

from ppf.autopilot.flight import Command
from ppf.autopilot.link.backends import BACKENDS, OutputMap, actuator_messages, fractions
from ppf.telemetry import read_log
from ppf.telemetry.link import Link, free_udp_port

THRUST_MAX_N = 272.7


@pytest.fixture
def sitl(tmp_path):
    port = free_udp_port()
    link = Link(f"udpin:127.0.0.1:{port}", 255, 190)  # we stand where the autopilot would
    proc = subprocess.Popen(
        ppf("sitl", "--realtime", "--link", f"udpout:127.0.0.1:{port}", "--log", str(tmp_path / "sitl.mcap")),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT")
        yield link
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        link.close()


@pytest.mark.parametrize("backend", [b for b in BACKENDS])
def test_each_backend_moves_the_right_surface(sitl, backend):
    command = Command(delta_left=0.6, delta_right=0.0, thrust_N=0.5 * THRUST_MAX_N)
    expected = [OutputMap().pwm(f) for f in fractions(command, THRUST_MAX_N)]  # 1600, 1000, 1500 µs
    deadline = time.monotonic() + 10.0
    servo = None
    while time.monotonic() < deadline:
        sitl.send(actuator_messages(backend, command, THRUST_MAX_N))
        for m in receive(sitl):
            if m.get_type() == "COMMAND_ACK":
                assert m.result == mavlink.MAV_RESULT_ACCEPTED
            if m.get_type() == "SERVO_OUTPUT_RAW":
                servo = [m.servo1_raw, m.servo2_raw, m.servo3_raw]
        # The SITL reports what its actuators applied: they slew (brake 1/s) and lag, so wait.
        if servo is not None and all(abs(a - b) <= 3 for a, b in zip(servo, expected, strict=True)):
            break
        time.sleep(0.05)
    assert servo is not None and all(abs(a - b) <= 3 for a, b in zip(servo, expected, strict=True)), servo


def test_the_sitl_refuses_unwired_outputs_and_nan(sitl):
    set_servo = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_DO_SET_SERVO, 0, 9, 1500, 0, 0, 0, 0, 0
    )
    sitl.send([set_servo])
    ack = wait_for(
        sitl, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_SET_SERVO
    )
    assert ack.result == mavlink.MAV_RESULT_DENIED
    nan = float("nan")
    actuator = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_DO_SET_ACTUATOR, 0, nan, nan, nan, 0, 0, 0, 0
    )
    sitl.send([actuator])  # NaN = "leave unchanged" (PX4): accepted, nothing moves
    ack = wait_for(
        sitl, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_SET_ACTUATOR
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


def test_the_autopilot_flies_the_sitl_through_the_ardupilot_backend(tmp_path):
    from test_mission_protocol import CIRCLE, TARGET, upload

    with running_stack(tmp_path, sitl_args=("--realtime",), autopilot_args=("--backend", "ardupilot")) as s:
        link = s.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        link.send(
            [mavlink.MAVLink_param_set_message(*TARGET, b"START_DELAY", 0.0, mavlink.MAV_PARAM_TYPE_REAL32)]
        )
        assert wait_for(link, lambda m: m.get_type() == "PARAM_VALUE").param_value == 0.0
        assert upload(link, CIRCLE).error is None
        start_mission(link, timeout_s=20)
        time.sleep(4.0)
        assert not any("refused command" in t for t in link.statustexts)
        link.close()
    truth = [r.decoded for r in read_log(s.sitl_log).records if r.topic == "/sitl/truth"]
    # Flying the mission: thrust on (the climb/hold toward 160 m from 230 m needs some) and the
    # brakes moved by DO_SET_SERVO, within a second of the start.
    late = truth[-50:]
    assert (
        max(r["thrust_N"] for r in late) > 1.0 or max(r["brake_right"] + r["brake_left"] for r in late) > 0.01
    )
    commanded = [r for r in truth if r["command_delta_a"] != 0.0 or r["command_thrust_N"] != 0.0]
    assert commanded, "no command from the autopilot reached the SITL"
