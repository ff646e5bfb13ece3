"""Failsafes on the running stack (real processes, real UDP and ptys): a GPS blackout in the
middle of the circle, a silent GCS with the hold action, and a GCS gone for 30 s while the
vehicle's serial cable is pulled for 5 s."""

from __future__ import annotations

import os
import subprocess
import time

os.environ.setdefault("MAVLINK20", "1")
from fullstack import autopilot_command, ppf, receive, running_stack, start_mission, wait_for
from pymavlink.dialects.v20 import common as mavlink
from test_mission_protocol import CIRCLE, TARGET, upload

from ppf.autopilot.core import MODE_ENCODING
from ppf.autopilot.flight import Mode
from ppf.telemetry import read_log
from ppf.telemetry.link import Link, free_udp_port
from ppf.telemetry.ptypair import PtyPair


def _set(link, name: bytes, value: float) -> None:
    link.send([mavlink.MAVLink_param_set_message(*TARGET, name, value, mavlink.MAV_PARAM_TYPE_REAL32)])
    assert (
        wait_for(link, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name.decode()).param_value
        == value
    )


def test_gps_blackout_in_the_circle_then_back_to_the_mission(tmp_path):
    sitl_args = ("--speedup", "0", "--duration", "90", "--gps-outage", "60:10")
    with running_stack(tmp_path, sitl_args=sitl_args, autopilot_args=("--wait-for-auto",)) as s:
        link = s.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        assert upload(link, CIRCLE).error is None
        start_mission(link)
        s.procs["sitl"].wait(timeout=120)
        link.close()
    said = "".join(
        r.decoded["text"] for r in read_log(s.log).records if r.topic == "/mavlink/gcs/out/STATUSTEXT"
    )
    assert "GPS lost 2 s: neutral brakes, 150 N" in said and "GPS back: controllers restarted" in said
    truth = [r.decoded for r in read_log(s.sitl_log).records if r.topic == "/sitl/truth"]
    during = [r for r in truth if 63.0 <= r["t_s"] < 70.0]  # the actuators have followed the failsafe
    assert all(abs(r["command_thrust_N"] - 150.0) < 0.01 and r["command_delta_a"] == 0.0 for r in during)
    after = [r["command_delta_a"] for r in truth if r["t_s"] > 75.0]
    assert len(set(after)) > 10  # the controllers steer again


def test_a_silent_gcs_with_the_hold_action_holds_and_resumes(tmp_path):
    with running_stack(tmp_path, sitl_args=("--speedup", "1"), autopilot_args=()) as s:
        link = s.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        _set(link, b"FS_GCS_TIMEOUT", 1.0)
        _set(link, b"FS_GCS_ACTION", 1.0)
        assert upload(link, CIRCLE).error is None
        start_mission(link)
        auto, hold = MODE_ENCODING[Mode.AUTO], MODE_ENCODING[Mode.HOLD]
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == auto)
        # Say nothing for a while: only listen.
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == hold, timeout_s=10)
        assert any("GCS link lost" in t and "holding" in t for t in link.statustexts)
        # The GCS is back, with its 1 Hz heartbeat as a real one sends (here faster than the 1 s timeout).
        deadline, modes = time.monotonic() + 10, []
        while time.monotonic() < deadline and auto not in modes[-1:]:
            link.send([mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)])
            modes += [m.custom_mode for m in receive(link) if m.get_type() == "HEARTBEAT"]
            time.sleep(0.3)
        assert modes and modes[-1] == auto, link.statustexts
        receive(link)
        assert any("GCS link regained" in t for t in link.statustexts)
        link.close()


def test_gcs_gone_30_s_and_the_vehicle_cable_pulled_5_s(tmp_path):
    """The issue's drops at full length, on a serial vehicle link: the GCS closes its socket for
    30 s (the mission goes on, as FS_GCS_ACTION = 0 says) and, meanwhile, the vehicle cable is
    pulled for 5 s (CRITICAL status; lockstep pauses the simulation, which resumes on replug)."""
    gcs_port = free_udp_port()
    out = open(tmp_path / "processes.log", "ab")  # noqa: SIM115
    ap_log, sitl_log = tmp_path / "ap.mcap", tmp_path / "sitl.mcap"
    with PtyPair(921600) as cable:
        sitl = subprocess.Popen(
            ppf("sitl", "--link", cable.paths[0], "--baud", "921600", "--speedup", "2",
                "--log", str(sitl_log)),
            stdout=out, stderr=out,
        )  # fmt: skip
        cmd = autopilot_command(0, gcs_port, tmp_path / "state", ap_log, "--baud", "921600")
        cmd[cmd.index("--vehicle") + 1] = cable.paths[1]
        autopilot = subprocess.Popen(cmd, stdout=out, stderr=out)
        link = Link(f"udpin:127.0.0.1:{gcs_port}", 255, 190)
        try:
            wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
            assert upload(link, CIRCLE).error is None
            start_mission(link)
            link.close()  # the GCS is gone
            time.sleep(10.0)
            cable.unplug()
            time.sleep(5.0)
            cable.plug()
            time.sleep(15.0)
            link = Link(f"udpin:127.0.0.1:{gcs_port}", 255, 190)  # and back, on the same port
            link.statustexts = []
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline and not any("GCS link regained" in t for t in link.statustexts):
                link.send([mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)])  # a GCS's 1 Hz heartbeat
                receive(link)
                time.sleep(0.5)
            assert autopilot.poll() is None and sitl.poll() is None
        finally:
            for p in (autopilot, sitl):
                p.terminate()
                p.wait(timeout=10)
            link.close()
            out.close()
    log = read_log(ap_log).records
    said = [r.decoded["text"] for r in log if r.topic == "/mavlink/gcs/out/STATUSTEXT"]
    said_text = "\n".join(said)
    assert "GCS link lost (5 s silent): continuing the mission" in said_text
    assert "vehicle link lost (2 s silent)" in said_text and "vehicle link regained" in said_text
    critical = [
        r.decoded
        for r in log
        if r.topic == "/mavlink/gcs/out/STATUSTEXT" and "vehicle link lost" in r.decoded["text"]
    ]
    assert critical[0]["severity"] == mavlink.MAV_SEVERITY_CRITICAL
    modes = [r.decoded["mode"] for r in log if r.topic == "/autopilot/internals"]
    first_auto = modes.index("auto")
    assert set(modes[first_auto:]) == {"auto"}  # the mission was flown throughout
    truth = [r.decoded["t_s"] for r in read_log(sitl_log).records if r.topic == "/sitl/truth"]
    # Speedup 2 for ~30 s of wall time, 5 s of it paused: the simulation ran on after the replug.
    assert truth[-1] > 40.0
