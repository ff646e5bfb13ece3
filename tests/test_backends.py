"""Every actuator backend moves the right surface in ``ppf sitl`` (a real process on real UDP),
and the autopilot flies the SITL through a hardware backend."""

from __future__ import annotations

import subprocess

import pytest
from fullstack import CIRCLE, TARGET, ack_of, is_, ppf, running_stack

from ppf.protocol import topics
from ppf.protocol.actuators import BACKENDS, OutputMap, encode, sanitize
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import COMPANION
from ppf.stack.client import GcsClient
from ppf.telemetry import read_log
from ppf.transport import free_udp_port


@pytest.fixture
def sitl(tmp_path):
    """A real-time ``ppf sitl`` and a client where the autopilot would be."""
    port = free_udp_port()
    client = GcsClient(f"udpin:127.0.0.1:{port}", COMPANION)
    proc = subprocess.Popen(
        ppf("sitl", "--realtime", "--link", f"udpout:127.0.0.1:{port}", "--log", str(tmp_path / "sitl.mcap")),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        client.connect()
        yield client
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        client.close()


ACTUATOR_COMMANDS = (mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_DO_SET_ACTUATOR)


@pytest.mark.parametrize("backend", BACKENDS)
def test_each_backend_moves_the_right_surface(sitl, backend):
    controls = sanitize(0.6, 0.0, 0.5)  # left brake 0.6, right brake 0, half throttle
    expected = [OutputMap().pwm(f) for f in controls]  # 1600, 1000, 1500 µs

    def applied(m) -> bool:
        """The SITL reports what its actuators applied: they slew (brake 1/s) and lag, so the
        command is sent again with every report until the outputs are there (±3 µs)."""
        if m.get_type() == "COMMAND_ACK" and m.command in ACTUATOR_COMMANDS:
            assert m.result == mavlink.MAV_RESULT_ACCEPTED
        if m.get_type() != "SERVO_OUTPUT_RAW":
            return False
        sitl.link.send(encode(backend, controls))
        servo = [m.servo1_raw, m.servo2_raw, m.servo3_raw]
        return all(abs(a - b) <= 3 for a, b in zip(servo, expected, strict=True))

    sitl.link.send(encode(backend, controls))
    sitl.wait_for(applied, timeout_s=10.0, what="the outputs commanded")


def test_the_sitl_refuses_unwired_outputs_and_nan(sitl):
    set_servo = mavlink.MAVLink_command_long_message(
        *TARGET, mavlink.MAV_CMD_DO_SET_SERVO, 0, 9, 1500, 0, 0, 0, 0, 0
    )
    sitl.link.send([set_servo])
    assert sitl.wait_for(ack_of(mavlink.MAV_CMD_DO_SET_SERVO)).result == mavlink.MAV_RESULT_DENIED
    nan = float("nan")
    actuator = mavlink.MAVLink_command_long_message(
        *TARGET, mavlink.MAV_CMD_DO_SET_ACTUATOR, 0, nan, nan, nan, 0, 0, 0, 0
    )
    sitl.link.send([actuator])  # NaN = "leave unchanged" (PX4): accepted, nothing moves
    assert sitl.wait_for(ack_of(mavlink.MAV_CMD_DO_SET_ACTUATOR)).result == mavlink.MAV_RESULT_ACCEPTED


def test_the_autopilot_flies_the_sitl_through_the_ardupilot_backend(tmp_path):
    with running_stack(tmp_path, ("--realtime",), ("--backend", "ardupilot")) as s, s.client() as gcs:
        gcs.connect()
        assert gcs.set_param("START_DELAY", 0.0) == 0.0
        gcs.upload(CIRCLE)
        gcs.start_mission(timeout_s=20)
        started_s = gcs.wait_for(is_("SYSTEM_TIME")).time_boot_ms / 1000.0
        gcs.wait_sim_time(started_s + 4.0)
        assert not any("refused command" in t for t in gcs.texts)
    truth = [r.decoded for r in read_log(s.sitl_log).records if r.topic == topics.SITL_TRUTH]
    # Flying the mission: thrust on (the climb/hold toward 160 m from 230 m needs some) or the
    # brakes moved by DO_SET_SERVO, within a few seconds of the start.
    late = truth[-50:]
    assert (
        max(r["thrust_N"] for r in late) > 1.0 or max(r["brake_right"] + r["brake_left"] for r in late) > 0.01
    )
    commanded = [r for r in truth if r["command_delta_a"] != 0.0 or r["command_thrust_N"] != 0.0]
    assert commanded, "no command from the autopilot reached the SITL"
