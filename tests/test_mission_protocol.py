"""The autopilot's mission, parameter and command protocol, driven by raw pymavlink frames over
real UDP against a real ``ppf autopilot`` process (the simulation held at its first tick)."""

from __future__ import annotations

import os
import time

import pytest
from fullstack import CIRCLE, S_PATH, TARGET, ack_of, is_, running_stack

from ppf.autopilot.mission_server import PROTOCOL_TIMEOUT_S, REQUEST_INTERVAL_S, MissionServer
from ppf.gcs.transfer import MissionUpload
from ppf.missions.model import MissionItem
from ppf.protocol.dialect import mavlink, parser
from ppf.protocol.missions import item_message
from ppf.stack.client import GcsClient, MissionRefused


@pytest.fixture
def gcs(tmp_path):
    with running_stack(tmp_path, ("--speedup", "1"), ("--wait-for-auto",)) as s, s.client() as client:
        client.connect()
        client.stack = s
        yield client


def _command(gcs: GcsClient, command: int, *params: float):
    """A raw COMMAND_LONG and its ACK (whatever it says)."""
    gcs.link.send(
        [mavlink.MAVLink_command_long_message(*TARGET, command, 0, *params, *[0] * (7 - len(params)))]
    )
    return gcs.wait_for(ack_of(command))


def test_upload_then_download_is_identical(gcs):
    gcs.upload(S_PATH)
    assert gcs.download() == S_PATH


def test_download_answers_out_of_order_and_duplicate_requests(gcs):
    gcs.upload(S_PATH)
    gcs.link.send([mavlink.MAVLink_mission_request_list_message(*TARGET, 0)])
    assert gcs.wait_for(is_("MISSION_COUNT")).count == len(S_PATH)
    for seq in (2, 0, 0, 3, 1):
        gcs.link.send([mavlink.MAVLink_mission_request_int_message(*TARGET, seq, 0)])
        item = gcs.wait_for(lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s)
        assert (item.x, item.y) == (round(S_PATH[seq].x * 1e7), round(S_PATH[seq].y * 1e7))
    gcs.link.send([mavlink.MAVLink_mission_request_int_message(*TARGET, len(S_PATH), 0)])
    assert gcs.wait_for(is_("MISSION_ACK")).type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    # The deprecated float protocol is answered too.
    gcs.link.send([mavlink.MAVLink_mission_request_message(*TARGET, 1, 0)])
    old = gcs.wait_for(is_("MISSION_ITEM"))
    # MISSION_ITEM carries float32 degrees: at 49° their spacing is 3.8e-6° (~0.4 m), which is
    # why the protocol was deprecated for MISSION_ITEM_INT.
    assert old.seq == 1 and old.x == pytest.approx(S_PATH[1].x, abs=4e-6)


def test_a_dropped_item_is_requested_again(gcs):
    gcs.link.send([mavlink.MAVLink_mission_count_message(*TARGET, len(S_PATH), 0)])
    asked = []
    while True:
        msg = gcs.wait_for(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
        if msg.get_type() == "MISSION_ACK":
            break
        asked.append(msg.seq)
        if msg.seq == 1 and asked.count(1) == 1:
            continue  # "lose" item 1 once: the autopilot must ask for it again
        gcs.link.send([item_message(TARGET, msg.seq, S_PATH[msg.seq])])
    assert msg.type == mavlink.MAV_MISSION_ACCEPTED
    assert asked == [0, 1, 1, 2, 3]
    assert gcs.download() == S_PATH


def test_the_vehicle_times_out_items_on_its_own_clock():
    """An item not yet here is asked for every 250 ms for as long as the GCS keeps talking; 5 s
    after its last word the transfer is cancelled: on the time passed in, so the timing is exact
    (the process test above shows the retry happens at all)."""
    server = MissionServer()
    gcs = parser(255, 190)

    def received(msg):
        return parser(1, 1).parse_buffer(bytes(msg.pack(gcs)))[0]

    first = server.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 10.0)
    assert first[0].get_type() == "MISSION_REQUEST_INT" and first[0].seq == 0
    assert server.poll(10.0 + REQUEST_INTERVAL_S - 1e-6) == []
    # Item 0 at 12 s restarts the protocol timeout; item 1 never comes.
    steps = round(PROTOCOL_TIMEOUT_S / REQUEST_INTERVAL_S)
    early = [server.poll(10.0 + REQUEST_INTERVAL_S * k) for k in range(1, 8)]
    assert all(a[0].get_type() == "MISSION_REQUEST_INT" and a[0].seq == 0 for a in early)
    server.handle(received(item_message(TARGET, 0, S_PATH[0])), 12.0)
    asked = [server.poll(12.0 + REQUEST_INTERVAL_S * k) for k in range(1, steps)]
    assert all(len(a) == 1 and a[0].get_type() == "MISSION_REQUEST_INT" and a[0].seq == 1 for a in asked)
    cancelled = server.poll(12.0 + PROTOCOL_TIMEOUT_S)
    assert (
        cancelled[0].get_type() == "MISSION_ACK"
        and cancelled[0].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    )
    assert server.upload is None and server.poll(20.0) == []
    assert [text for _, text in server.notes] == [
        "mission upload cancelled: nothing from the GCS for 5 s, item 1 of 2 never arrived; "
        "previous mission kept"
    ]


def test_items_outside_the_count_and_a_count_too_large_are_refused(gcs):
    gcs.upload(CIRCLE)
    # An item the autopilot did not ask for (seq beyond the count) is answered with the request
    # for the one it needs; then a count beyond its capacity is refused with NO_SPACE.
    gcs.link.send([mavlink.MAVLink_mission_count_message(*TARGET, 2, 0)])
    gcs.wait_for(lambda m: m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0)
    gcs.link.send([item_message(TARGET, 5, S_PATH[0])])
    assert gcs.wait_for(is_("MISSION_REQUEST_INT")).seq == 0
    gcs.link.send([mavlink.MAVLink_mission_count_message(*TARGET, 50_000, 0)])
    assert gcs.wait_for(is_("MISSION_ACK")).type == mavlink.MAV_MISSION_NO_SPACE
    assert gcs.download() == CIRCLE  # the old mission is kept


def test_unsupported_command_is_rejected_and_the_old_mission_kept(gcs):
    gcs.upload(CIRCLE)
    jump = MissionItem(177, 0.0, 0.0, 0.0, param1=1.0, param2=3.0)  # MAV_CMD_DO_JUMP: not flown by ppf
    with pytest.raises(MissionRefused, match="MAV_MISSION_UNSUPPORTED"):
        gcs.upload([S_PATH[0], jump])
    assert gcs.download() == CIRCLE
    said = gcs.wait_text("refused, previous mission kept")  # long texts arrive in 50-byte chunks
    assert "DO_JUMP (177) is not supported" in said


def _upload_raw(gcs: GcsClient, items) -> MissionUpload:
    """The mission protocol's upload as any GCS runs it, even of no items (a clear)."""
    up = MissionUpload(items, TARGET)
    gcs.link.send(up.start(time.monotonic()))
    while not up.done:
        for msg in gcs.pump():
            gcs.link.send(up.handle(msg, time.monotonic()))
        gcs.link.send(up.poll(time.monotonic()))
    return up


def test_count_zero_and_clear_all_clear_the_mission(gcs):
    gcs.upload(S_PATH)
    assert _upload_raw(gcs, []).error is None
    assert gcs.download() == []
    gcs.upload(S_PATH)
    gcs.link.send([mavlink.MAVLink_mission_clear_all_message(*TARGET, 0)])
    assert gcs.wait_for(is_("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.download() == []


def test_set_current_and_mission_current(gcs):
    gcs.upload(S_PATH)
    ack = _command(gcs, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_for(lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 2 and m.total == len(S_PATH))
    assert _command(gcs, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 9).result != mavlink.MAV_RESULT_ACCEPTED


def test_the_mission_and_parameters_survive_a_restart(tmp_path):
    with running_stack(tmp_path, ("--speedup", "1"), ("--wait-for-auto",)) as s, s.client() as gcs:
        gcs.connect()
        gcs.upload(S_PATH)
        assert gcs.set_param("GUID_KE", 25.0) == 25.0
        port = s.gcs_port
    with (
        running_stack(tmp_path, ("--speedup", "1"), ("--wait-for-auto",), gcs_port=port) as s2,
        s2.client() as gcs,
    ):
        gcs.connect()
        assert gcs.download() == S_PATH
        gcs.link.send([mavlink.MAVLink_param_request_read_message(*TARGET, b"GUID_KE", -1)])
        assert gcs.wait_for(is_("PARAM_VALUE")).param_value == 25.0


def test_parameters_list_read_set_with_range_checks(gcs):
    gcs.link.send([mavlink.MAVLink_param_request_list_message(*TARGET)])
    values = {}
    while not values or len(values) < next(iter(values.values())).param_count:
        msg = gcs.wait_for(is_("PARAM_VALUE"))
        values[msg.param_index] = msg
    count = next(iter(values.values())).param_count
    assert sorted(values) == list(range(count))
    assert {v.param_id for v in values.values()} >= {"CTRL_TYPE", "LAT_WO", "ALT_WO", "GUID_KE"}
    assert gcs.set_param("LAT_WO", -5.0) == pytest.approx(2.5)  # refused: the value in force
    said = gcs.wait_text("LAT_WO")
    assert "outside" in said
    assert gcs.set_param("LAT_WO", 3.0) == pytest.approx(3.0)
    gcs.link.send([mavlink.MAVLink_param_request_read_message(*TARGET, b"", values[0].param_index)])
    assert gcs.wait_for(is_("PARAM_VALUE")).param_id == values[0].param_id


def test_commands_are_acknowledged_and_autopilot_version_has_mission_int(gcs):
    # The client's own session asks for AUTOPILOT_VERSION on connect: its answer first, then ours.
    gcs.until(lambda: gcs.session.model.capabilities != 0, 10.0, "the session's AUTOPILOT_VERSION")
    gcs.link.send(
        [
            mavlink.MAVLink_command_long_message(
                *TARGET, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
            )
        ]
    )
    version = gcs.wait_for(is_("AUTOPILOT_VERSION"))
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert _command(gcs, 31000).result == mavlink.MAV_RESULT_UNSUPPORTED  # unknown
    # Starting without a mission is refused with a reason, not ignored.
    assert _command(gcs, mavlink.MAV_CMD_MISSION_START).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def _mavlink1_heartbeat() -> bytes:
    from pymavlink.dialects.v10 import common as mavlink1

    return bytes(mavlink1.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mavlink1.MAVLink(None, 255, 190)))


def test_malformed_frames_and_unknown_messages_do_not_stop_the_autopilot(gcs):
    # The autopilot's address, as learnt from its heartbeats; send it garbage from our socket.
    sock, peer = gcs.link.conn.port, next(iter(gcs.link.conn.clients))
    garbage = [
        os.urandom(200),
        _mavlink1_heartbeat(),  # a valid MAVLink 1 frame: the log keeps MAVLink 2, and must not fall over
        b"\xfd\x09\x00\x00\x07\x01\x01\x00\x00",  # a truncated MAVLink 2 header
        b"\xfd\x00\x00\x00\x08\xff\xbe\x50\xc3\x00\x12\x34",  # unknown msgid 50000, bad CRC
        bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs.link.mav))[:-2]
        + b"\x00\x00",  # bad CRC
    ]
    for g in garbage:
        sock.sendto(g, peer)
    gcs.upload(S_PATH)  # still serving, mission protocol intact
    gcs.stack.check()
    # A MAVLink 1 GCS is still answered: the log keeps MAVLink 2 frames, the command is handled.
    from pymavlink.dialects.v10 import common as mavlink1

    v1 = mavlink1.MAVLink_command_long_message(*TARGET, 31000, 0, 0, 0, 0, 0, 0, 0, 0)
    sock.sendto(bytes(v1.pack(mavlink1.MAVLink(None, 255, 190))), peer)
    assert gcs.wait_for(ack_of(31000)).result == mavlink.MAV_RESULT_UNSUPPORTED
