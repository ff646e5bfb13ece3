"""Flying a mission through the autopilot: progress reports, the end of the mission, hold and
resume — over real UDP against real processes, driven as a GCS would."""

from __future__ import annotations

import pytest
from fullstack import S_PATH, from_vehicle, running_stack

from ppf.protocol.dialect import mavlink
from ppf.protocol.modes import Mode, custom_mode
from ppf.stack.client import CommandRefused


def test_s_path_progress_end_of_mission_hold_and_resume(tmp_path):
    with (
        running_stack(tmp_path, sitl_args=("--speedup", "0"), autopilot_args=("--wait-for-auto",)) as stack,
        stack.client() as gcs,
    ):
        gcs.connect()
        gcs.upload(S_PATH)
        gcs.set_mode(Mode.AUTO)  # asked again while the autopilot has no position yet
        current, reached, modes = [], [], []

        def watch(m) -> bool:
            kind = m.get_type()
            if kind == "MISSION_CURRENT":
                current.append(m.seq)
            elif kind == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
            elif kind == "HEARTBEAT" and m.get_srcSystem() == 1:
                modes.append(m.custom_mode)
            return 3 in reached and "mission complete: holding" in "".join(gcs.texts)

        gcs.wait_for(watch, timeout_s=180)
        assert sorted(set(reached)) == [0, 1, 2, 3]  # every item, the last one when the path ends
        assert current == sorted(current) and {1, 2, 3} <= set(current)
        hb = gcs.wait_for(from_vehicle("HEARTBEAT"))
        assert hb.custom_mode == custom_mode(Mode.HOLD)  # the flight computer holds at the end
        assert custom_mode(Mode.AUTO) in modes
        # Pause (hold) and resume from the current item, as MAVSDK's pause/start do.
        gcs.set_mode(Mode.AUTO)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == custom_mode(Mode.AUTO))
        gcs.set_mode(Mode.HOLD)
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == custom_mode(Mode.HOLD))
        # An unknown PX4 mode (main mode 6, OFFBOARD) is refused with DENIED, and the mode stays.
        with pytest.raises(CommandRefused) as refused:
            gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        assert refused.value.result == mavlink.MAV_RESULT_DENIED
        hb = gcs.wait_for(from_vehicle("HEARTBEAT"))
        assert hb.custom_mode == custom_mode(Mode.HOLD)


def test_a_mission_replaced_in_flight_goes_on_at_the_item_being_flown(tmp_path):
    """An operator edits item 3's altitude and uploads in flight: the vehicle keeps flying
    toward the item it was flying (PX4's rule), it does not turn back to item 0."""
    from dataclasses import replace

    with (
        running_stack(tmp_path, sitl_args=("--speedup", "0"), autopilot_args=("--wait-for-auto",)) as stack,
        stack.client() as gcs,
    ):
        gcs.connect()
        gcs.upload(S_PATH)
        gcs.set_mode(Mode.AUTO)
        gcs.until(lambda: gcs.session.model.mission_current == 2, 120.0, "item 2 being flown")
        edited = [*S_PATH[:3], replace(S_PATH[3], z=S_PATH[3].z + 20.0)]
        mark = len(gcs.texts)
        gcs.upload(edited)  # flat out, the vehicle may be on to item 3 by the time it lands
        said = gcs.wait_text("new mission in flight: continuing at item", after=mark)
        item = int(said.rsplit(" ", 1)[1])
        assert item >= 2 and gcs.wait_for(from_vehicle("MISSION_CURRENT")).seq >= item
        assert not [t for t in gcs.texts[mark:] if "mission started at item 0" in t]
        # Item 2 on: nothing but the new item 3 ahead. A mission shorter than the item flown
        # starts again from its first item.
        mark = len(gcs.texts)
        gcs.upload(S_PATH[:2])
        gcs.wait_text("new mission in flight: continuing at item 0", after=mark)
