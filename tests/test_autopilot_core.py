"""The autopilot's decisions without sockets: the same objects the process drives, fed real
pymavlink messages (what a socket would deliver after decoding)."""

from __future__ import annotations

import math

from ppf.autopilot.core import Autopilot, AutopilotOptions
from ppf.autopilot.mission_server import MissionServer
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.protocol.dialect import mavlink
from ppf.protocol.lockstep import is_holding
from ppf.protocol.missions import item_message
from ppf.protocol.modes import Mode, custom_mode
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.vehicle import SitlVehicle

GCS = mavlink.MAVLink(None, 255, 190)
S_PATH, _ = load_mission(example_path("s-path"))


def _from_gcs(msg):
    """A message as the autopilot receives it: packed by a GCS, decoded by pymavlink."""
    return mavlink.MAVLink(None, 1, 1).decode(bytearray(msg.pack(GCS)))


def _from_vehicle(msg):
    """A message from the flight controller (sysid 1, compid 1), as the vehicle link decodes it."""
    return mavlink.MAVLink(None, 255, 191).decode(bytearray(msg.pack(mavlink.MAVLink(None, 1, 1))))


def _tick(ap: Autopilot, v: SitlVehicle) -> list:
    replies = []
    for m in v.bundle():
        replies += ap.on_vehicle(mavlink.MAVLink(None, 255, 191).decode(bytearray(m.pack(v.mav))))
    return replies


def _upload(ap: Autopilot, items) -> int:
    out = ap.on_gcs(_from_gcs(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0)), 0.0)
    for seq, item in enumerate(items):
        assert out[0].get_type() == "MISSION_REQUEST_INT" and out[0].seq == seq
        out = ap.on_gcs(_from_gcs(item_message((1, 1), seq, item)), 0.0)
    return out[0].type


def test_a_lost_final_ack_is_sent_again():
    server = MissionServer()
    ap = Autopilot(missions=server)
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    again = ap.on_gcs(_from_gcs(item_message((1, 1), len(S_PATH) - 1, S_PATH[-1])), 0.1)
    assert [m.get_type() for m in again] == ["MISSION_ACK"] and again[0].type == mavlink.MAV_MISSION_ACCEPTED


def test_a_nan_attitude_gives_a_neutral_command_and_streams_keep_going():
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    bad = mavlink.MAVLink_attitude_message(20, math.nan, 0.0, math.nan, 0.0, 0.0, 0.0)
    ap.on_vehicle(_from_vehicle(bad))
    sent = ap.gcs.streams(100.0, 0)  # every stream due: none may raise on the NaN
    assert any(m.get_type() == "HEARTBEAT" for m in sent)
    reply = ap.on_vehicle(_from_vehicle(mavlink.MAVLink_system_time_message(0, 40)))
    controls = reply[0].controls[:3]
    assert all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in controls)


def test_wait_for_auto_holds_only_the_first_tick():
    ap = Autopilot(options=AutopilotOptions(lockstep=True, wait_for_auto=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    held = _tick(ap, v)  # held: no mission started yet, and the SITL is told so
    assert [is_holding(m) for m in held] == [True]
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    ap.gcs.arm()  # as a GCS does before a flying mode (ARMING_REQUIRE 1)
    ap.gcs.set_mode(Mode.AUTO)
    assert len(ap.vehicle.resume()) == 1  # the held tick is answered at once
    for _ in range(3):
        v.advance()
        assert len(_tick(ap, v)) == 1
    ap.gcs.set_mode(Mode.IDLE)  # e.g. DO_SET_MODE MANUAL from a GCS
    for _ in range(3):
        v.advance()
        assert len(_tick(ap, v)) == 1  # idle later on never freezes the simulation
    assert ap.mode is Mode.IDLE


def test_command_int_is_acknowledged_and_a_repeated_start_does_not_restart():
    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    cmd = mavlink.MAVLink_command_int_message(
        1, 1, 0, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    ack = ap.on_gcs(_from_gcs(cmd), 0.0)
    assert ack[0].get_type() == "COMMAND_ACK" and ack[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    ap.gcs.arm()  # as a GCS does before a flying mode (ARMING_REQUIRE 1)
    ap.gcs.set_mode(Mode.AUTO)
    path = ap.fc.path
    ap.gcs.set_mode(Mode.AUTO)  # a GCS retry: the same path, not rebuilt
    assert ap.fc.path is path
    assert ap.gcs.heartbeat().custom_mode == custom_mode(Mode.AUTO)


def _fly_core(ap: Autopilot, v: SitlVehicle, until_s: float, log: list) -> None:
    """Lockstep in one process: bundle → autopilot → HIL controls back into the vehicle."""
    while v.t_s < until_s - 1e-9:
        for reply in _tick(ap, v):
            v.apply_hil_controls(mavlink.MAVLink(None, 1, 1).decode(bytearray(reply.pack(GCS))))
        log.append((v.t_s, tuple(v.controls), ap.fc.failsafes.gps_lost, ap.fc.failsafes.below_floor))
        for _, text in list(ap.gcs.status):
            log.append(("say", text))
        ap.gcs.status.clear()
        v.advance()


def _started(ap: Autopilot, v: SitlVehicle, items) -> None:
    _tick(ap, v)
    assert _upload(ap, items) == mavlink.MAV_MISSION_ACCEPTED
    ap.gcs.arm()  # as a GCS does before a flying mode (ARMING_REQUIRE 1)
    ap.gcs.set_mode(Mode.AUTO)


def test_gps_blackout_neutral_brakes_level_thrust_then_back_to_the_mission():
    circle, _ = load_mission(example_path("circle"))
    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    v.gps_outages.append((40.0, 50.0))
    _started(ap, v, circle)
    log: list = []
    _fly_core(ap, v, 70.0, log)
    ticks = [r for r in log if r[0] != "say"]
    said = [r[1] for r in log if r[0] == "say"]
    lost = [t for t, _, gps_lost, _ in ticks if gps_lost]
    # Lost 2 s after the last fix (40 s) and back with the first fix at 50 s.
    assert abs(lost[0] - 42.02) < 0.05 and abs(lost[-1] - 49.98) < 0.05
    level = 150.0 / ap.fc.config.thrust_max_N
    for _, (left, right, throttle), gps_lost, _ in ticks:
        assert all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in (left, right, throttle))
        if gps_lost:
            assert (left, right) == (0.0, 0.0) and abs(throttle - level) < 1e-6
    assert any(s.startswith("GPS lost") for s in said) and any(s.startswith("GPS back") for s in said)
    after = [c for t, c, _, _ in ticks if t > 52.0]
    assert len({c for c in after}) > 10  # the controllers fly again
    assert ap.mode is Mode.AUTO


def test_return_to_launch_flies_home_and_loiters_about_it():
    """NAV_RETURN_TO_LAUNCH (QGC's RTL, MAVSDK's return_to_launch) 700 m out on the S-path:
    a line back, then the HOLD_RADIUS loiter about home at RTL_ALT."""
    ap = Autopilot()
    rtl_alt = mavlink.MAVLink_param_set_message(1, 1, b"RTL_ALT", 200.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert ap.on_gcs(_from_gcs(rtl_alt), 0.0)[0].param_value == 200.0
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _started(ap, v, S_PATH)
    log: list = []
    _fly_core(ap, v, 150.0, log)
    assert math.hypot(*v.sim.x[0:2]) > 700.0
    rtl = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0
    )
    ack = [m for m in ap.on_gcs(_from_gcs(rtl), 0.0) if m.get_type() == "COMMAND_ACK"]
    assert ack[0].result == mavlink.MAV_RESULT_ACCEPTED and ap.mode is Mode.RTL
    assert ap.gcs.heartbeat().custom_mode == custom_mode(Mode.RTL)
    track = []
    while v.t_s < 450.0:
        _fly_core(ap, v, v.t_s + 1.0, log)
        track.append((v.t_s, math.hypot(*v.sim.x[0:2]), -v.sim.x[2]))
    # The last 60 s: on the 60 m circle about home and at 200 m. In calm air the controllers
    # hold a circle to about 0.5 m (the paper circle's final |e_p|); 2 m and 1 m leave room for
    # the tighter turn, and fail if the loiter is placed or flown wrongly by anything more.
    settled = [(r, h) for t, r, h in track if t > 390.0]
    assert all(abs(r - 60.0) < 2.0 and abs(h - 200.0) < 1.0 for r, h in settled), settled[::10]
    assert ap.mode is Mode.RTL


def test_altitude_floor_gives_full_thrust_until_above_it():
    circle, _ = load_mission(example_path("circle"))
    from dataclasses import replace

    from ppf.autopilot.params import Parameters

    ap = Autopilot(params=Parameters(replace(Parameters().config, fs_alt_floor_m=200.0)))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _started(ap, v, circle)
    log: list = []
    _fly_core(ap, v, 60.0, log)
    said = [r[1] for r in log if r[0] == "say"]
    assert any("below the altitude floor" in s for s in said)
    floor_ticks = [c for _, c, _, below in (r for r in log if r[0] != "say") if below]
    assert floor_ticks and all(c == (0.0, 0.0, 1.0) for c in floor_ticks)
    assert any("above the altitude floor again" in s for s in said)  # full thrust climbs back


def test_gcs_and_vehicle_link_loss_are_reported_and_gcs_loss_can_hold():
    from dataclasses import replace

    from ppf.autopilot.params import Parameters

    circle, _ = load_mission(example_path("circle"))
    ap = Autopilot(params=Parameters(replace(Parameters().config, fs_gcs_action=1)))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _started(ap, v, circle)
    ap.on_vehicle(_from_vehicle(mavlink.MAVLink_heartbeat_message(1, 0, 0, 0, 0, 3)), now_s=0.0)
    ap.on_gcs(_from_gcs(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0.0)
    sent = ap.gcs.streams(4.0, 0)  # the vehicle's 2 s timeout has passed, the GCS's 5 s not yet
    assert ap.mode is Mode.AUTO and not ap.watch.gcs_lost and ap.watch.vehicle_lost
    sent += ap.gcs.streams(6.0, 0)
    texts = [m.text for m in sent if m.get_type() == "STATUSTEXT"]
    assert ap.watch.gcs_lost and ap.mode is Mode.HOLD
    assert any(t.startswith("GCS link lost") for t in texts) and any(
        t.startswith("vehicle link lost") for t in texts
    )
    ap.on_gcs(_from_gcs(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 7.0)
    assert ap.mode is Mode.AUTO and not ap.watch.gcs_lost  # back to the mode it left
    ap.on_vehicle(_from_vehicle(mavlink.MAVLink_heartbeat_message(1, 0, 0, 0, 0, 3)), now_s=7.0)
    assert not ap.watch.vehicle_lost


def test_a_mission_cleared_in_flight_holds_instead_of_gliding_idle():
    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _started(ap, v, S_PATH)
    ap.on_gcs(_from_gcs(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert ap.mode is Mode.HOLD and not ap.missions.items
    assert any("mission cleared in flight: holding" in text for _, text in ap.gcs.status)
    _tick(ap, v)
    assert ap.mode is Mode.HOLD  # the loiter flies on; nothing idles the vehicle


def test_gcs_loss_can_return_to_launch_which_carries_on_when_the_gcs_is_back():
    """As PX4's NAV_DLL_ACT and ArduPlane's long failsafe: a flapping link must not toggle the
    vehicle between going home and the mission; and the text says what was done."""
    from dataclasses import replace

    from ppf.autopilot.params import Parameters

    heartbeat = _from_gcs(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    ap = Autopilot(params=Parameters(replace(Parameters().config, fs_gcs_action=2)))
    _started(ap, SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME), S_PATH)
    ap.on_gcs(heartbeat, 0.0)
    texts = [m.text for m in ap.gcs.streams(6.0, 0) if m.get_type() == "STATUSTEXT"]
    assert ap.mode is Mode.RTL and "GCS link lost (5 s silent): returning to launch" in texts
    ap.on_gcs(heartbeat, 7.0)
    assert ap.mode is Mode.RTL and not ap.watch.gcs_lost
    held = Autopilot(params=Parameters(replace(Parameters().config, fs_gcs_action=2)))
    _started(held, SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME), S_PATH)
    held.gcs.set_mode(Mode.HOLD)
    held.on_gcs(heartbeat, 0.0)
    texts = [m.text for m in held.gcs.streams(6.0, 0) if m.get_type() == "STATUSTEXT"]
    assert held.mode is Mode.HOLD and "GCS link lost (5 s silent): staying in hold" in texts


def test_lockstep_ticks_wait_for_their_nmea_fix():
    """With NMEA at 1 Hz and control at 50 Hz, only the ticks a fix is due at (every 50th) wait
    for it; a fix that never comes costs one timeout, not the rest of the flight."""
    ap = Autopilot(options=AutopilotOptions(lockstep=True, nmea_rate_hz=1.0))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    assert _tick(ap, v) == [] and ap.vehicle.waiting_for_nmea  # t = 0: a fix is due
    assert ap.vehicle.nmea_epoch()[0].get_type() == "HIL_ACTUATOR_CONTROLS"
    assert not ap.vehicle.waiting_for_nmea
    for _ in range(49):  # t = 0.02 .. 0.98 s: nothing due, answered at once
        v.advance()
        assert len(_tick(ap, v)) == 1
    v.advance()
    assert _tick(ap, v) == [] and ap.vehicle.pending_tick_ms == 1000  # t = 1 s: held for the next fix
    assert len(ap.vehicle.nmea_timeout()) == 1 and ap.vehicle.nmea_late == 1  # lost: stepped without it
    v.advance()
    assert len(_tick(ap, v)) == 1  # t = 1.02 s: the schedule goes on


def test_an_nmea_position_before_the_home_does_not_start_a_mission():
    """NMEA can give a position before the vehicle's HOME_POSITION: start is refused (the GCS
    asks again), never crashed on, and the first tick with a home flies."""
    ap = Autopilot()
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    ap.state.use_nmea((10.0, 5.0, -230.0), (8.0, 0.0), 1, 10)
    ap.on_vehicle(_from_vehicle(mavlink.MAVLink_attitude_message(20, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    start = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = [m for m in ap.on_gcs(_from_gcs(start), 0.0) if m.get_type() == "COMMAND_ACK"]
    assert ack[0].result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert ap.fc.mode is Mode.IDLE
    _tick(ap, SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME))  # brings HOME_POSITION
    ap.gcs.arm()  # as a GCS does before a flying mode (ARMING_REQUIRE 1)
    ap.gcs.set_mode(Mode.AUTO)


def test_mission_progress_survives_a_restart(tmp_path):
    """The item being flown is stored as it changes, so after a reboot AUTO resumes there."""
    ap = Autopilot(missions=MissionServer(tmp_path / "mission.json"))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    _tick(ap, v)
    ap.gcs.arm()  # as a GCS does before a flying mode (ARMING_REQUIRE 1)
    ap.gcs.start_mission()
    while ap.missions.current < 2 and v.t_s < 120.0:  # the first 300 m leg and on
        v.advance()
        for command in _tick(ap, v):
            v.apply_hil_controls(command)
    assert ap.missions.current == 2
    rebooted = Autopilot(missions=MissionServer(tmp_path / "mission.json"))
    assert rebooted.missions.current == 2 and rebooted.missions.items == ap.missions.items


def test_a_lost_vehicle_is_not_passed_off_as_live_telemetry():
    """Once the vehicle link is silent, the GCS gets a CRITICAL heartbeat and no stale position."""
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    for m in v.bundle():
        ap.on_vehicle(mavlink.MAVLink(None, 255, 191).decode(bytearray(m.pack(v.mav))), 0.0)
    live = {m.get_type() for m in ap.gcs.streams(0.5, 0)}
    assert "GLOBAL_POSITION_INT" in live
    ap.gcs.next_stream_s.clear()
    later = ap.gcs.streams(5.0, 0)  # 5 s without the vehicle
    kinds = {m.get_type() for m in later}
    assert "GLOBAL_POSITION_INT" not in kinds and "ATTITUDE" not in kinds and "VFR_HUD" not in kinds
    heartbeat = next(m for m in later if m.get_type() == "HEARTBEAT")
    assert heartbeat.system_status == mavlink.MAV_STATE_CRITICAL


def test_a_flight_controller_that_reboots_is_seen_on_its_own_clock_too():
    """Off lockstep the autopilot steps on ATTITUDE once a control period of vehicle time has
    passed; a clock that goes back (a Pixhawk that rebooted) is a reboot, stepped at once."""
    ap = Autopilot(options=AutopilotOptions(lockstep=False))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    for _ in range(5):
        _tick(ap, v)
        v.advance()

    def attitude(t_ms: int):
        return _from_vehicle(mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))

    # A minute on (a link outage): believed once three samples say so, then stepped.
    assert ap.on_vehicle(attitude(60_000)) == [] and ap.on_vehicle(attitude(60_020)) == []
    assert ap.on_vehicle(attitude(60_040))
    # Back to 0.12 s and staying there: a reboot after three samples (60 ms at 50 Hz), not a
    # minute later; the first two are dropped.
    assert ap.on_vehicle(attitude(120)) == [] and ap.on_vehicle(attitude(140)) == []
    assert ap.on_vehicle(attitude(160))
    assert ap.vehicle.last_step_ms == 160
    texts = [text for _, text in ap.gcs.status]
    assert any("vehicle time went back (60040 -> 120 ms)" in text for text in texts)
    assert any("vehicle rebooted: its time went back (60040 -> 160 ms)" in text for text in texts)


def test_one_stray_sample_from_the_past_changes_nothing():
    """A frame from the flight controller's own address whose time is behind (a delayed or
    forged one) is dropped: the flight computer is not rebuilt, the next tick steps as before."""
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    for _ in range(50):
        _tick(ap, v)
        v.advance()
    fc, last = ap.fc, ap.vehicle.last_step_ms
    state = fc.internals()
    assert ap.on_vehicle(_from_vehicle(mavlink.MAVLink_system_time_message(0, 20))) == []
    assert ap.fc is fc and fc.internals() == state and ap.vehicle.last_step_ms == last
    assert _tick(ap, v) and ap.vehicle.last_step_ms == last + 20  # the old clock goes on
    assert not any("rebooted" in text for _, text in ap.gcs.status)


def test_one_stray_sample_from_the_future_changes_nothing():
    """A time far ahead (a forged or corrupted stamp) is not believed from one frame: the next
    genuine ticks step as before, the position does not age into a GPS failsafe, no reboot."""
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    for _ in range(50):
        _tick(ap, v)
        v.advance()
    last = ap.vehicle.last_step_ms
    assert ap.on_vehicle(_from_vehicle(mavlink.MAVLink_system_time_message(0, 2**32 - 1))) == []
    assert ap.state.time_ms == last
    for k in range(1, 4):
        assert _tick(ap, v) and ap.vehicle.last_step_ms == last + 20 * k
        v.advance()
    texts = " ".join(text for _, text in ap.gcs.status)
    assert "rebooted" not in texts and "went back" not in texts and "GPS lost" not in texts
    assert ap.drops.counts[("vehicle", "time jump")] == 1


def test_the_vehicle_link_locks_onto_its_flight_controller():
    """The first autopilot to heartbeat is the flight controller; a second one's telemetry
    and a ground station's frames on the vehicle link are dropped and counted."""
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    assert ap.vehicle.peer == (1, 1)
    rogue = mavlink.MAVLink(None, 7, 1)
    for m in (
        mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3),
        mavlink.MAVLink_system_time_message(0, 10_000),
        mavlink.MAVLink_global_position_int_message(20, 0, 0, 0, 0, 0, 0, 0, 0),
    ):
        assert ap.on_vehicle(mavlink.MAVLink(None, 255, 191).decode(bytearray(m.pack(rogue))), 0.1) == []
    assert ap.vehicle.peer == (1, 1) and ap.state.time_ms == 0
    assert ap.drops.counts[("vehicle", "stranger's")] == 3


def test_arming_is_checked_named_and_needed_for_a_flying_mode():
    from ppf.protocol.results import Denied, Refused

    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    try:
        ap.gcs.arm()
        raise AssertionError("armed without telemetry")
    except Refused as exc:
        assert "arming refused: no telemetry from the flight controller" in str(exc)
    assert not ap.gcs.sys_status().onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    _tick(ap, v)
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    status = ap.gcs.sys_status()
    for bit in ("SENSOR_GPS", "SENSOR_3D_GYRO", "SENSOR_3D_ACCEL", "SENSOR_3D_MAG", "PREARM_CHECK"):
        flag = getattr(mavlink, f"MAV_SYS_STATUS_{bit}")
        assert status.onboard_control_sensors_present & status.onboard_control_sensors_health & flag, bit
    start = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = ap.on_gcs(_from_gcs(start), 0.0)[0]
    assert ack.result == mavlink.MAV_RESULT_DENIED and ap.mode is Mode.IDLE
    assert any("MISSION_START (300) refused: auto: disarmed, arm first" in t for _, t in ap.gcs.status)
    assert not ap.gcs.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    arm = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )
    assert ap.on_gcs(_from_gcs(arm), 0.0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    heartbeat = ap.gcs.heartbeat()
    assert (
        heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        and heartbeat.system_status == mavlink.MAV_STATE_ACTIVE
    )
    assert ap.on_gcs(_from_gcs(start), 0.0)[0].result == mavlink.MAV_RESULT_ACCEPTED and ap.mode is Mode.AUTO
    # In the air (the paper's start, 230 m up): a disarm is refused unless forced.
    assert ap.gcs.landed_state() == mavlink.MAV_LANDED_STATE_IN_AIR
    disarm = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert ap.on_gcs(_from_gcs(disarm), 0.0)[0].result == mavlink.MAV_RESULT_DENIED and ap.gcs.armed
    forced = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
    )
    assert ap.on_gcs(_from_gcs(forced), 0.0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    assert not ap.gcs.armed and ap.mode is Mode.IDLE
    # ARMING_REQUIRE 0: a flying mode arms the vehicle itself (after the same checks).
    set_param = mavlink.MAVLink_param_set_message(1, 1, b"ARMING_REQUIRE", 0.0, mavlink.MAV_PARAM_TYPE_REAL32)
    ap.on_gcs(_from_gcs(set_param), 0.0)
    ap.gcs.set_mode(Mode.HOLD)
    assert ap.gcs.armed and ap.mode is Mode.HOLD
    try:
        ap.gcs.disarm()
        raise AssertionError("disarmed in flight")
    except Denied as exc:
        assert "needs force" in str(exc)


def test_a_vehicle_on_the_ground_disarms_without_force():
    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    ap.gcs.arm()
    h = DEFAULT_HOME  # at rest at home's height: landed
    still = mavlink.MAVLink_global_position_int_message(
        60, round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1000), 0, 0, 0, 0, 0
    )
    ap.on_vehicle(_from_vehicle(still))
    assert ap.gcs.landed_state() == mavlink.MAV_LANDED_STATE_ON_GROUND
    ap.gcs.disarm()
    assert not ap.gcs.armed


def test_start_delay_counts_from_the_first_arming_not_from_boot():
    """A mission started 30 s after boot still gets the paper's 20 s of zero inputs, from the
    arming; before, control began 20 s after boot, whatever was left of the delay."""
    ap = Autopilot()
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    said: list[tuple[float, str]] = []
    while v.t_s < 60.0:
        if abs(v.t_s - 30.0) < 1e-9:
            ap.gcs.arm()
            ap.gcs.set_mode(Mode.AUTO)
        for reply in _tick(ap, v):
            v.apply_hil_controls(mavlink.MAVLink(None, 1, 1).decode(bytearray(reply.pack(GCS))))
        said += [(v.t_s, text) for _, text in ap.gcs.status]
        ap.gcs.status.clear()
        v.advance()
    active = [t for t, text in said if text == "control active"]
    assert active and abs(active[0] - 50.0) < 0.03  # one 50 Hz tick: when the step sees 20 s elapsed
    assert any("armed: control starts 20 s from now" in text for _, text in said)
