"""Failsafes on the running stack (real processes, real UDP and ptys): a GPS blackout in the
middle of the circle, a silent GCS with the hold action, and a GCS gone silent while the
vehicle's serial cable is pulled. Every step waits on what the vehicle says or on its clock."""

from __future__ import annotations

from fullstack import CIRCLE, running_stack

from ppf.protocol import topics
from ppf.protocol.dialect import mavlink
from ppf.protocol.modes import Mode, custom_mode
from ppf.telemetry import read_log


def _said(log) -> list[dict]:
    """The STATUSTEXTs an autopilot log says it sent, decoded."""
    topic = topics.mavlink_topic(topics.GCS_LINK, "out", "STATUSTEXT")
    return [r.decoded for r in read_log(log).records if r.topic == topic]


def test_gps_blackout_in_the_circle_then_back_to_the_mission(tmp_path):
    sitl_args = ("--speedup", "0", "--duration", "90", "--gps-outage", "60:10")
    with running_stack(tmp_path, sitl_args, ("--wait-for-auto",)) as s, s.client() as gcs:
        gcs.connect()
        gcs.upload(CIRCLE)
        gcs.start_mission()
        gcs.until(lambda: s.procs["sitl"].poll() is not None, 120.0, "the end of the flight")
    said = "".join(t["text"] for t in _said(s.autopilot_log))
    assert "GPS lost 2 s: neutral brakes, 150 N" in said and "GPS back: controllers restarted" in said
    truth = [r.decoded for r in read_log(s.sitl_log).records if r.topic == topics.SITL_TRUTH]
    during = [r for r in truth if 63.0 <= r["t_s"] < 70.0]  # the actuators have followed the failsafe
    assert all(abs(r["command_thrust_N"] - 150.0) < 0.01 and r["command_delta_a"] == 0.0 for r in during)
    after = [r["command_delta_a"] for r in truth if r["t_s"] > 75.0]
    assert len(set(after)) > 10  # the controllers steer again


def test_a_silent_gcs_with_the_hold_action_holds_and_resumes(tmp_path):
    auto, hold = custom_mode(Mode.AUTO), custom_mode(Mode.HOLD)
    with running_stack(tmp_path, ("--speedup", "1")) as s, s.client() as gcs:
        gcs.connect()
        # 3 s: three periods of the client's heartbeat, so a heard GCS is not declared lost even
        # if a busy machine holds the test up for a second.
        assert gcs.set_param("FS_GCS_TIMEOUT", 3.0) == 3.0
        assert gcs.set_param("FS_GCS_ACTION", 1.0) == 1.0
        gcs.upload(CIRCLE)
        gcs.start_mission()
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == auto)
        gcs.speaking, silent = False, len(gcs.texts)  # say nothing for a while: only listen
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == hold)
        assert "holding" in gcs.wait_text("GCS link lost", after=silent)
        gcs.speaking, back = True, len(gcs.texts)  # back, with the session's 1 Hz heartbeat
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == auto)
        gcs.wait_text("GCS link regained", after=back)


def test_a_silent_gcs_and_the_vehicle_cable_pulled(tmp_path):
    """On a serial vehicle link: the GCS falls silent (the mission goes on, as FS_GCS_ACTION = 0
    says) and, meanwhile, the vehicle cable is pulled (CRITICAL status; lockstep pauses the
    simulation, which resumes on replug); then the GCS is back."""
    with running_stack(tmp_path, ("--speedup", "2"), serial_baud=921600) as s, s.client() as gcs:
        gcs.connect()
        gcs.upload(CIRCLE)
        gcs.start_mission()
        gcs.speaking, mark = False, len(gcs.texts)  # the GCS is gone
        gcs.wait_text("GCS link lost (5 s silent): continuing the mission", timeout_s=30, after=mark)
        s.cable.unplug()
        gcs.wait_text("vehicle link lost (2 s silent)", after=mark)
        unplugged_ms = gcs.sim_time_ms
        s.cable.plug()
        gcs.wait_text("vehicle link regained", after=mark)
        gcs.wait_sim_time(unplugged_ms / 1000.0 + 10.0)  # the simulation runs on after the replug
        gcs.speaking, mark = True, len(gcs.texts)  # and the GCS is back, on the same port
        gcs.wait_text("GCS link regained", after=mark)
        s.check()
    said = _said(s.autopilot_log)
    critical = [t for t in said if "vehicle link lost" in t["text"]]
    assert critical[0]["severity"] == mavlink.MAV_SEVERITY_CRITICAL
    log = read_log(s.autopilot_log).records
    modes = [r.decoded["mode"] for r in log if r.topic == topics.AUTOPILOT_INTERNALS]
    first_auto = modes.index("auto")
    assert set(modes[first_auto:]) == {"auto"}  # the mission was flown throughout
