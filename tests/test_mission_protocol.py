"""The autopilot's mission, parameter and command protocol, driven by raw pymavlink frames over
real UDP against a real ``ppf autopilot`` process (the simulation held at its first tick)."""

from __future__ import annotations

import os
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from fullstack import receive, running_stack, wait_for
from pymavlink.dialects.v20 import common as mavlink

from ppf.gcs.transfer import MissionDownload, MissionUpload, item_int_message
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.model import MissionItem

TARGET = (1, 1)
S_PATH, _ = load_mission(example_path("s-path"))
CIRCLE, _ = load_mission(example_path("circle"))


@pytest.fixture
def stack(tmp_path):
    with running_stack(tmp_path, sitl_args=("--speedup", "1"), autopilot_args=("--wait-for-auto",)) as s:
        link = s.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        s.link = link
        yield s
        link.close()


def _run(link, transfer, timeout_s=10.0):
    link.send(transfer.start(time.monotonic()))
    deadline = time.monotonic() + timeout_s
    while not transfer.done and time.monotonic() < deadline:
        for msg in receive(link):
            link.send(transfer.handle(msg, time.monotonic()))
        link.send(transfer.poll(time.monotonic()))
        time.sleep(0.002)
    assert transfer.done, "transfer did not finish"
    return transfer


def upload(link, items):
    return _run(link, MissionUpload(items, TARGET))


def download(link):
    d = _run(link, MissionDownload(TARGET))
    assert d.error is None, d.error
    return d.items


def _is(kind):
    return lambda m: m.get_type() == kind


def test_upload_then_download_is_identical(stack):
    assert upload(stack.link, S_PATH).error is None
    assert download(stack.link) == S_PATH


def test_download_answers_out_of_order_and_duplicate_requests(stack):
    link = stack.link
    assert upload(link, S_PATH).error is None
    link.send([mavlink.MAVLink_mission_request_list_message(*TARGET, 0)])
    count = wait_for(link, _is("MISSION_COUNT"))
    assert count.count == len(S_PATH)
    for seq in (2, 0, 0, 3, 1):
        link.send([mavlink.MAVLink_mission_request_int_message(*TARGET, seq, 0)])
        item = wait_for(link, lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s)
        assert (item.x, item.y) == (round(S_PATH[seq].x * 1e7), round(S_PATH[seq].y * 1e7))
    link.send([mavlink.MAVLink_mission_request_int_message(*TARGET, len(S_PATH), 0)])
    ack = wait_for(link, _is("MISSION_ACK"))
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    # The deprecated float protocol is answered too.
    link.send([mavlink.MAVLink_mission_request_message(*TARGET, 1, 0)])
    old = wait_for(link, _is("MISSION_ITEM"))
    # MISSION_ITEM carries float32 degrees: at 49° their spacing is 3.8e-6° (~0.4 m), which is
    # why the protocol was deprecated for MISSION_ITEM_INT.
    assert old.seq == 1 and old.x == pytest.approx(S_PATH[1].x, abs=4e-6)


def test_a_dropped_item_is_requested_again(stack):
    link = stack.link
    link.send([mavlink.MAVLink_mission_count_message(*TARGET, len(S_PATH), 0)])
    asked = []
    dropped = False
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10:
        msg = wait_for(link, lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
        if msg.get_type() == "MISSION_ACK":
            break
        asked.append((msg.seq, time.monotonic()))
        if msg.seq == 1 and not dropped:
            dropped = True  # "lose" item 1 once: the autopilot must ask for it again
            continue
        link.send([item_int_message(TARGET, msg.seq, S_PATH[msg.seq])])
    assert msg.get_type() == "MISSION_ACK" and msg.type == mavlink.MAV_MISSION_ACCEPTED
    ones = [t for seq, t in asked if seq == 1]
    assert len(ones) == 2
    assert 0.2 <= ones[1] - ones[0] < 1.0  # re-requested after the 250 ms item timeout
    assert download(link) == S_PATH


def test_items_outside_the_count_and_a_count_too_large_are_refused(stack):
    link = stack.link
    assert upload(link, CIRCLE).error is None
    # An item the autopilot did not ask for (seq beyond the count) is answered with the request
    # for the one it needs; then a count beyond its capacity is refused with NO_SPACE.
    link.send([mavlink.MAVLink_mission_count_message(*TARGET, 2, 0)])
    wait_for(link, lambda m: m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0)
    link.send([item_int_message(TARGET, 5, S_PATH[0])])
    again = wait_for(link, _is("MISSION_REQUEST_INT"))
    assert again.seq == 0
    link.send([mavlink.MAVLink_mission_count_message(*TARGET, 50_000, 0)])
    ack = wait_for(link, _is("MISSION_ACK"))
    assert ack.type == mavlink.MAV_MISSION_NO_SPACE
    assert download(link) == CIRCLE  # the old mission is kept


def test_unsupported_command_is_rejected_and_the_old_mission_kept(stack):
    link = stack.link
    assert upload(link, CIRCLE).error is None
    takeoff = MissionItem(22, 49.1, 8.7, 50.0)  # MAV_CMD_NAV_TAKEOFF: a parafoil does not take off
    result = upload(link, [S_PATH[0], takeoff])
    assert result.error is not None and "MAV_MISSION_UNSUPPORTED" in result.error
    assert download(link) == CIRCLE
    said = "".join(link.statustexts)  # long texts arrive in 50-byte chunks
    assert "refused, previous mission kept" in said and "command 22 is not supported" in said


def test_count_zero_and_clear_all_clear_the_mission(stack):
    link = stack.link
    assert upload(link, S_PATH).error is None
    assert upload(link, []).error is None
    assert download(link) == []
    assert upload(link, S_PATH).error is None
    link.send([mavlink.MAVLink_mission_clear_all_message(*TARGET, 0)])
    assert wait_for(link, _is("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
    assert download(link) == []


def test_set_current_and_mission_current(stack):
    link = stack.link
    assert upload(link, S_PATH).error is None
    link.send(
        [
            mavlink.MAVLink_command_long_message(
                *TARGET, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 2, 0, 0, 0, 0, 0, 0
            )
        ]
    )
    ack = wait_for(link, _is("COMMAND_ACK"))
    assert ack.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and ack.result == mavlink.MAV_RESULT_ACCEPTED
    wait_for(link, lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 2 and m.total == len(S_PATH))
    link.send(
        [
            mavlink.MAVLink_command_long_message(
                *TARGET, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 9, 0, 0, 0, 0, 0, 0
            )
        ]
    )
    assert wait_for(link, _is("COMMAND_ACK")).result != mavlink.MAV_RESULT_ACCEPTED


def test_the_mission_and_parameters_survive_a_restart(tmp_path):
    with running_stack(tmp_path, ("--speedup", "1"), ("--wait-for-auto",)) as s:
        link = s.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        assert upload(link, S_PATH).error is None
        link.send(
            [mavlink.MAVLink_param_set_message(*TARGET, b"GUID_KE", 25.0, mavlink.MAV_PARAM_TYPE_REAL32)]
        )
        assert wait_for(link, _is("PARAM_VALUE")).param_value == 25.0
        link.close()
    with running_stack(tmp_path, ("--speedup", "1"), ("--wait-for-auto",), gcs_port=s.gcs_port) as s2:
        link = s2.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        assert download(link) == S_PATH
        link.send([mavlink.MAVLink_param_request_read_message(*TARGET, b"GUID_KE", -1)])
        assert wait_for(link, _is("PARAM_VALUE")).param_value == 25.0
        link.close()


def test_parameters_list_read_set_with_range_checks(stack):
    link = stack.link
    link.send([mavlink.MAVLink_param_request_list_message(*TARGET)])
    values = {}
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        msg = wait_for(link, _is("PARAM_VALUE"))
        values[msg.param_index] = msg
        if len(values) == msg.param_count:
            break
    count = next(iter(values.values())).param_count
    assert sorted(values) == list(range(count))
    assert {v.param_id for v in values.values()} >= {"CTRL_TYPE", "LAT_WO", "ALT_WO", "GUID_KE"}
    link.send([mavlink.MAVLink_param_set_message(*TARGET, b"LAT_WO", -5.0, mavlink.MAV_PARAM_TYPE_REAL32)])
    refused = wait_for(link, _is("PARAM_VALUE"))
    assert refused.param_id == "LAT_WO" and refused.param_value == pytest.approx(2.5)
    time.sleep(0.1)
    receive(link)
    assert any("LAT_WO" in t and "outside" in t for t in link.statustexts)
    link.send([mavlink.MAVLink_param_set_message(*TARGET, b"LAT_WO", 3.0, mavlink.MAV_PARAM_TYPE_REAL32)])
    assert wait_for(link, _is("PARAM_VALUE")).param_value == pytest.approx(3.0)
    link.send([mavlink.MAVLink_param_request_read_message(*TARGET, b"", values[0].param_index)])
    assert wait_for(link, _is("PARAM_VALUE")).param_id == values[0].param_id


def test_commands_are_acknowledged_and_autopilot_version_has_mission_int(stack):
    link = stack.link
    link.send(
        [
            mavlink.MAVLink_command_long_message(
                *TARGET, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
            )
        ]
    )
    version = wait_for(link, _is("AUTOPILOT_VERSION"))
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    link.send([mavlink.MAVLink_command_long_message(*TARGET, 31000, 0, 0, 0, 0, 0, 0, 0, 0)])  # unknown
    ack = wait_for(link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == 31000)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    # Starting without a mission is refused with a reason, not ignored.
    link.send(
        [mavlink.MAVLink_command_long_message(*TARGET, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)]
    )
    ack = wait_for(
        link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_MISSION_START
    )
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def test_malformed_frames_and_unknown_messages_do_not_stop_the_autopilot(stack):
    link = stack.link
    # The autopilot's address, as learnt from its heartbeats; send it garbage from our socket.
    sock, peer = link.conn.port, next(iter(link.conn.clients))
    garbage = [
        os.urandom(200),
        b"\xfd\x09\x00\x00\x07\x01\x01\x00\x00",  # a truncated MAVLink 2 header
        b"\xfd\x00\x00\x00\x08\xff\xbe\x50\xc3\x00\x12\x34",  # unknown msgid 50000, bad CRC
        bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(link.mav))[:-2]
        + b"\x00\x00",  # bad CRC
    ]
    for g in garbage:
        sock.sendto(g, peer)
    assert upload(link, S_PATH).error is None  # still serving, mission protocol intact
    assert stack.procs["autopilot"].poll() is None
