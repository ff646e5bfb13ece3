"""Real ground stations as their users drive them: MAVProxy's habits (mode names, ``arm throttle``,
``rtl``, ``loiter``, parameter fetch with its FTP attempt), the requests QGroundControl and
MAVSDK make on connect, and a QGroundControl plan with the items QGC writes by default
(NAV_TAKEOFF first, DO_CHANGE_SPEED) flown by ``ppf fly``. MAVSDK's own flow is in
test_mavsdk.py."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from fullstack import ack_of, from_vehicle, running_stack
from mavproxy_console import MavProxyConsole

from ppf.missions.examples import example_path
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink
from ppf.protocol.modes import CUSTOM_MODES, Mode
from ppf.stack.fly import FlyOptions, fly
from ppf.stack.launcher import ppf_command
from ppf.telemetry import read_log

DATA = Path(__file__).parent / "data"


def test_mavproxy_names_the_modes_and_its_habits_fly_the_vehicle(tmp_path):
    home = dict(os.environ, HOME=str(tmp_path))  # MAVProxy's HOME too (MavProxyConsole)
    subprocess.run(ppf_command("mavproxy-modes"), env=home, check=True, capture_output=True)
    written = json.loads((tmp_path / ".pymavlink" / "custom_mode_map.json").read_text())
    assert written[str(mavlink.MAV_TYPE_PARAFOIL)][str(CUSTOM_MODES[Mode.HOLD])] == "LOITER"
    mission = example_path("circle").with_suffix(".waypoints")
    with running_stack(tmp_path, ("--speedup", "2")) as s:
        mavproxy = MavProxyConsole(s.gcs_url, tmp_path, modules="")  # its default modules, FTP too
        try:
            mavproxy.wait_line("Detected vehicle 1:1")
            mavproxy.wait_line("Mode IDLE")  # the heartbeat's mode, by name
            # The parameter download: MAVProxy tries MAVLink FTP first; the NAK sends it to
            # PARAM_REQUEST_LIST at once, with no "FTP: request timed out".
            mavproxy.wait_line("Received 41 parameters")
            mavproxy.wait_line("GPS lock")
            mark = mavproxy.type(f"wp load {mission}")
            mavproxy.wait_line("AP: mission accepted", after=mark)
            mark = mavproxy.type("mode AUTO")  # disarmed: refused, saying why
            mavproxy.wait_line("disarmed, arm first", after=mark)
            mark = mavproxy.type("arm throttle")
            mavproxy.wait_line("AP: armed", after=mark)
            mark = mavproxy.type("mode AUTO")
            mavproxy.wait_line("AP: mission started", after=mark)
            mavproxy.wait_line("Mode AUTO", after=mark)
            for command, mode in (("loiter", "LOITER"), ("rtl", "RTL"), ("auto", "AUTO")):
                mark = mavproxy.type(command)
                mavproxy.wait_line(f"Mode {mode}", after=mark)
            mavproxy.type("param set GUID_KE 25")  # MAVProxy sets from a queue, silent on success
            assert _fetched(mavproxy, "GUID_KE", until="25.0") == "25.0"
            mark = mavproxy.type("param set GUID_KE 9999")
            mavproxy.wait_line("AP: parameter refused: GUID_KE: 9999 outside 1..500", after=mark)
            mavproxy.wait_line("Failed to set GUID_KE to 9999", after=mark)  # MAVProxy sees the refusal
            assert _fetched(mavproxy, "GUID_KE") == "25.0"  # the accepted value, kept
            said = "\n".join(mavproxy.lines)  # before "exit", which MAVProxy calls unknown
        finally:
            mavproxy.close()
    for failure in (
        "No mode mapping",
        "FTP: request timed out",
        "ERROR in command",
        "Unknown command",
        "Mode(",
    ):
        assert failure not in said, f"MAVProxy said {failure!r}"


def _fetched(mavproxy: MavProxyConsole, name: str, until: str | None = None, tries: int = 20) -> str:
    """``param fetch NAME``'s answer (as MAVProxy prints it, to one decimal); with ``until``,
    fetched again until it says that (a set MAVProxy has queued goes out on its next tick)."""
    for _ in range(tries):
        mark = mavproxy.type(f"param fetch {name}")
        value = f"{float(mavproxy.wait_line(f'{name} = ', after=mark).split('=')[1]):.1f}"
        if until is None or value == until:
            return value
    return value


def test_every_command_is_answered_and_refusals_name_it(tmp_path):
    """What ground stations send on connect, each answered with a COMMAND_ACK (REQUEST_MESSAGE
    of messages ppf does not send included); a command ppf does not know is named."""
    with running_stack(tmp_path, ("--speedup", "1")) as s, s.client() as gcs:
        gcs.connect()
        gcs.until(lambda: gcs.position_seen, 30.0, "a position")

        def command(number: int, *params: float):
            gcs.link.send(
                [mavlink.MAVLink_command_long_message(1, 1, number, 0, *params, *[0.0] * (7 - len(params)))]
            )
            return gcs.wait_for(ack_of(number), 10.0, f"the ACK of {number}")

        results = {}
        for msg_id in (300, 245, 147, 397, 99999):  # PROTOCOL_VERSION .. and no message at all
            results[msg_id] = command(mavlink.MAV_CMD_REQUEST_MESSAGE, float(msg_id)).result
        assert results[245] == mavlink.MAV_RESULT_ACCEPTED  # EXTENDED_SYS_STATE: sent with the ACK
        state = gcs.wait_for(from_vehicle("EXTENDED_SYS_STATE"), 5.0)
        assert state.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR  # the SITL starts at 230 m
        assert {results[i] for i in (300, 147, 397, 99999)} == {mavlink.MAV_RESULT_UNSUPPORTED}
        home = command(mavlink.MAV_CMD_GET_HOME_POSITION)
        assert home.result == mavlink.MAV_RESULT_ACCEPTED
        mark = len(gcs.texts)
        assert command(mavlink.MAV_CMD_DO_JUMP, 1.0, 3.0).result == mavlink.MAV_RESULT_UNSUPPORTED
        gcs.wait_text("DO_JUMP (177) is not supported", after=mark)
        # MAVLink FTP: a NAK ("no such file") for the request, addressed to the asker.
        request = bytearray(251)
        request[0:2], request[2], request[3] = (7).to_bytes(2, "little"), 3, 4  # seq 7, OpenFileRO
        gcs.link.send([mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, list(request))])
        nak = gcs.wait_for(from_vehicle("FILE_TRANSFER_PROTOCOL"), 5.0)
        payload = bytes(nak.payload)
        assert (int.from_bytes(payload[0:2], "little"), payload[2], payload[3], payload[5]) == (8, 3, 129, 4)
        # The legacy SET_MODE: honoured (disarmed, so refused with the reason), and acknowledged.
        mark = len(gcs.texts)
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        gcs.link.send([mavlink.MAVLink_set_mode_message(1, base, CUSTOM_MODES[Mode.HOLD])])
        refused = gcs.wait_for(ack_of(mavlink.MAVLINK_MSG_ID_SET_MODE), 5.0)
        assert refused.result == mavlink.MAV_RESULT_DENIED
        gcs.wait_text("SET_MODE refused: hold: disarmed, arm first", after=mark)
        gcs.arm()
        gcs.link.send([mavlink.MAVLink_set_mode_message(1, base, CUSTOM_MODES[Mode.HOLD])])
        assert (
            gcs.wait_for(ack_of(mavlink.MAVLINK_MSG_ID_SET_MODE), 5.0).result == mavlink.MAV_RESULT_ACCEPTED
        )
        gcs.wait_for(lambda m: from_vehicle("HEARTBEAT")(m) and m.custom_mode == CUSTOM_MODES[Mode.HOLD], 5.0)
        s.check()


def test_a_qgc_plan_with_takeoff_and_speed_items_flies(tmp_path):
    """QGroundControl's default first item is NAV_TAKEOFF, and a speed it writes as
    DO_CHANGE_SPEED: accepted, said once how they are flown, and the waypoints after them flown."""
    result = fly(FlyOptions(DATA / "qgc-takeoff-speed.plan", duration_s=60.0, out=tmp_path, quiet=True))
    autopilot_log = next(p for p in result.logs if p.endswith("autopilot.mcap"))
    records = read_log(autopilot_log).records
    said = [
        r.decoded["text"]
        for r in records
        if r.topic == topics.mavlink_topic(topics.GCS_LINK, "out", "STATUSTEXT")
    ]
    assert "mission accepted: 5 items" in said
    assert any("DO_CHANGE_SPEED ignored" in t for t in said) and any(
        "NAV_TAKEOFF flown as a climb" in t for t in said
    )
    assert "mission started at item 0" in said
    current = [
        r.decoded["seq"]
        for r in records
        if r.topic == topics.mavlink_topic(topics.GCS_LINK, "out", "MISSION_CURRENT")
    ]
    assert max(current) >= 3  # the first 300 m leg (item 2) flown and on to item 3 within 60 s
