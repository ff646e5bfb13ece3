"""The autopilot's decisions without sockets: the same objects the process drives, fed real
pymavlink messages (what a socket would deliver after decoding)."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import MODE_ENCODING, Autopilot, AutopilotOptions
from autopilot.flight import Mode
from autopilot.mission_server import MissionServer
from gcs.transfer import item_int_message
from missions.examples import example_path
from missions.formats import load_mission
from missions.geo import DEFAULT_HOME
from sitl.model import PAPER_INITIAL_STATE, default_params
from sitl.vehicle import SitlVehicle

GCS = mavlink.MAVLink(None, 255, 190)
S_PATH, _ = load_mission(example_path("s-path"))


def _from_gcs(msg):
    """A message as the autopilot receives it: packed by a GCS, decoded by pymavlink."""
    return mavlink.MAVLink(None, 1, 1).decode(bytearray(msg.pack(GCS)))


def _tick(ap: Autopilot, v: SitlVehicle) -> list:
    replies = []
    for m in v.bundle():
        replies += ap.on_vehicle(mavlink.MAVLink(None, 255, 191).decode(bytearray(m.pack(v.mav))))
    return replies


def _upload(ap: Autopilot, items) -> int:
    out = ap.on_gcs(_from_gcs(mavlink.MAVLink_mission_count_message(1, 1, len(items), 0)), 0.0)
    for seq, item in enumerate(items):
        assert out[0].get_type() == "MISSION_REQUEST_INT" and out[0].seq == seq
        out = ap.on_gcs(_from_gcs(item_int_message((1, 1), seq, item)), 0.0)
    return out[0].type


def test_a_lost_final_ack_is_sent_again():
    server = MissionServer()
    ap = Autopilot(missions=server)
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    again = ap.on_gcs(_from_gcs(item_int_message((1, 1), len(S_PATH) - 1, S_PATH[-1])), 0.1)
    assert [m.get_type() for m in again] == ["MISSION_ACK"] and again[0].type == mavlink.MAV_MISSION_ACCEPTED


def test_a_nan_attitude_gives_a_neutral_command_and_streams_keep_going():
    ap = Autopilot(options=AutopilotOptions(lockstep=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    _tick(ap, v)
    bad = mavlink.MAVLink_attitude_message(20, math.nan, 0.0, math.nan, 0.0, 0.0, 0.0)
    ap.on_vehicle(_from_gcs(bad))
    sent = ap.streams(100.0, 0)  # every stream due: none may raise on the NaN
    assert any(m.get_type() == "HEARTBEAT" for m in sent)
    reply = ap.on_vehicle(_from_gcs(mavlink.MAVLink_system_time_message(0, 40)))
    controls = reply[0].controls[:3]
    assert all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in controls)


def test_wait_for_auto_holds_only_the_first_tick():
    ap = Autopilot(options=AutopilotOptions(lockstep=True, wait_for_auto=True))
    v = SitlVehicle(default_params(), PAPER_INITIAL_STATE, DEFAULT_HOME)
    assert _tick(ap, v) == []  # held: no mission started yet
    assert _upload(ap, S_PATH) == mavlink.MAV_MISSION_ACCEPTED
    assert ap.set_mode(Mode.AUTO) is None
    assert len(ap.resume_lockstep()) == 1  # the held tick is answered at once
    for _ in range(3):
        v.advance()
        assert len(_tick(ap, v)) == 1
    assert ap.set_mode(Mode.IDLE) is None  # e.g. DO_SET_MODE MANUAL from a GCS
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
    assert ap.set_mode(Mode.AUTO) is None
    path = ap.fc.path
    assert ap.set_mode(Mode.AUTO) is None and ap.fc.path is path  # a GCS retry: same path, not rebuilt
    assert ap.heartbeat().custom_mode == MODE_ENCODING[Mode.AUTO]
