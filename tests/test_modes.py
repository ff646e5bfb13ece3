"""Flying a mission through the autopilot: progress reports, the end of the mission, hold and
resume — over real UDP against real processes, driven as a GCS would."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from fullstack import receive, running_stack, wait_for
from pymavlink.dialects.v20 import common as mavlink
from test_mission_protocol import TARGET, upload

from ppf.autopilot.core import MODE_ENCODING, set_mode_params
from ppf.autopilot.flight import Mode
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission


def _set_mode(link, mode: Mode):
    cmd = mavlink.MAVLink_command_long_message(
        *TARGET, mavlink.MAV_CMD_DO_SET_MODE, 0, *set_mode_params(mode), 0, 0, 0, 0
    )
    link.send([cmd])
    ack = wait_for(link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_SET_MODE)
    return ack.result


def test_s_path_progress_end_of_mission_hold_and_resume(tmp_path):
    items, _ = load_mission(example_path("s-path"))
    with running_stack(tmp_path, sitl_args=("--speedup", "0"), autopilot_args=("--wait-for-auto",)) as stack:
        link = stack.gcs_link()
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        assert upload(link, items).error is None
        deadline = time.monotonic() + 20
        while _set_mode(link, Mode.AUTO) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:  # no position yet
            assert time.monotonic() < deadline
            time.sleep(0.2)
        current, reached, modes = [], [], []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and "mission complete: holding" not in "".join(link.statustexts):
            for m in receive(link):
                kind = m.get_type()
                if kind == "MISSION_CURRENT":
                    current.append(m.seq)
                elif kind == "MISSION_ITEM_REACHED":
                    reached.append(m.seq)
                elif kind == "HEARTBEAT" and m.get_srcSystem() == 1:
                    modes.append(m.custom_mode)
            time.sleep(0.01)
        assert "mission complete: holding" in "".join(link.statustexts)
        assert sorted(set(reached)) == [0, 1, 2, 3]  # every item, the last one when the path ends
        assert current == sorted(current) and {1, 2, 3} <= set(current)
        hb = wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1)
        assert hb.custom_mode == MODE_ENCODING[Mode.HOLD]  # the flight computer holds at the end
        assert MODE_ENCODING[Mode.AUTO] in modes
        # Pause (hold) and resume from the current item, as MAVSDK's pause/start do.
        assert _set_mode(link, Mode.AUTO) == mavlink.MAV_RESULT_ACCEPTED
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == MODE_ENCODING[Mode.AUTO])
        assert _set_mode(link, Mode.HOLD) == mavlink.MAV_RESULT_ACCEPTED
        wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == MODE_ENCODING[Mode.HOLD])
        # An unknown PX4 mode is refused with DENIED, and the mode stays.
        link.send(
            [
                mavlink.MAVLink_command_long_message(
                    *TARGET, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0
                )
            ]
        )
        ack = wait_for(
            link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_SET_MODE
        )
        assert ack.result == mavlink.MAV_RESULT_DENIED
        link.close()
