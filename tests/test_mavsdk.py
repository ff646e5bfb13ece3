"""MAVSDK 4 (the real native library) flies ppf: connect, MissionRaw upload/download/start,
telemetry, and Action's return to launch."""

from __future__ import annotations

import asyncio
import math

import pytest
from fullstack import running_stack

from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission

mavsdk = pytest.importorskip("mavsdk.asyncio")


async def _fly_with_mavsdk(gcs_port: int, items) -> dict:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK found no autopilot"
        mission = MissionRawAsync(system)
        telemetry = TelemetryAsync(system)
        uploaded = [
            MissionItem(seq, i.frame, i.command, int(seq == 0), i.autocontinue, i.param1, i.param2, i.param3,
                        i.param4, round(i.x * 1e7), round(i.y * 1e7), i.z, 0)
            for seq, i in enumerate(items)
        ]  # fmt: skip
        await mission.upload_mission(uploaded)
        downloaded = await mission.download_mission()
        async for _ in telemetry.subscribe_position():  # as a pilot would: wait for a position
            break
        await ActionAsync(system).arm()  # ARMING_REQUIRE 1: auto only when armed
        await mission.start_mission()
        positions = []
        async for p in telemetry.subscribe_position():
            positions.append((p.latitude_deg, p.longitude_deg, p.relative_altitude_m))
            if len(positions) >= 5:
                break
        progress = await mission.mission_progress()
        await ActionAsync(system).return_to_launch()  # MAV_CMD_NAV_RETURN_TO_LAUNCH, acknowledged
        async for mode in telemetry.subscribe_flight_mode():  # PX4's AUTO.RTL custom mode, decoded
            if mode.name == "RETURN_TO_LAUNCH":
                break
        return {
            "uploaded": uploaded,
            "downloaded": downloaded,
            "positions": positions,
            "progress": progress,
            "rtl_mode": mode.name,
        }


def _fields(item) -> tuple:
    return (item.seq, item.frame, item.command, item.autocontinue, item.param1, item.param2, item.param3,
            item.param4, item.x, item.y, item.z)  # fmt: skip


def test_mavsdk_uploads_downloads_starts_reads_position_and_returns_to_launch(tmp_path):
    items, _ = load_mission(example_path("s-path"))
    with running_stack(tmp_path, sitl_args=("--speedup", "4")) as stack:
        result = asyncio.run(asyncio.wait_for(_fly_with_mavsdk(stack.gcs_port, items), timeout=90))
        assert stack.procs["autopilot"].poll() is None
    down = result["downloaded"]
    assert [_fields(i) for i in down] == [_fields(i) for i in result["uploaded"]]
    assert len(result["positions"]) == 5
    lat, lon, alt = result["positions"][-1]
    assert math.isfinite(lat) and abs(lat - 49.1) < 0.01 and abs(lon - 8.7) < 0.01
    assert 100.0 < alt < 240.0  # the paper's start at 230 m, descending toward 160 m
    assert result["progress"].total == len(items)
    assert result["rtl_mode"] == "RETURN_TO_LAUNCH"


async def _mavsdk_as_its_user(gcs_port: int) -> dict:
    """MAVSDK's own example flow, as its documentation writes it: wait for health, arm, upload a
    Mission-plugin mission with a speed (MAVSDK adds DO_CHANGE_SPEED items), start, pause,
    return to launch; a parameter out of range is refused, not timed out."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan
    from mavsdk.plugins.param import ParamError
    from mavsdk.plugins.telemetry import LandedState

    async def first(stream, done=bool):
        async for value in stream:
            if done(value):
                return value
        raise AssertionError("the stream ended")

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        mission, param = MissionAsync(system), ParamAsync(system)
        out["health_all_ok"] = await first(telemetry.subscribe_health_all_ok())
        health = await first(telemetry.subscribe_health(), lambda h: h.is_armable)
        out["is_armable"] = health.is_armable
        out["armed_before"] = await first(telemetry.subscribe_armed(), lambda a: True)
        await action.arm()
        out["armed"] = await first(telemetry.subscribe_armed())
        lat, lon = 49.1, 8.7  # the SITL's home: legs of about 300 m from it
        items = [
            MissionItem(lat + dlat, lon + dlon, 200.0, speed_m_s=8.0, is_fly_through=True)
            for dlat, dlon in ((0.0027, 0.0), (0.0027, 0.0041), (0.0, 0.0041))
        ]
        await mission.upload_mission(MissionPlan(items))
        await mission.start_mission()
        out["in_air"] = await first(telemetry.subscribe_in_air())
        out["landed_state"] = await first(
            telemetry.subscribe_landed_state(), lambda s: s != LandedState.UNKNOWN
        )
        out["auto_mode"] = (
            await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "MISSION")
        ).name
        await mission.pause_mission()
        out["paused_mode"] = (await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "HOLD")).name
        await action.return_to_launch()
        rtl = await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH")
        out["rtl_mode"] = rtl.name
        try:
            await param.set_param_float("GUID_KE", 9999.0)  # the schema allows 1..500 m
            out["param_result"] = "SUCCESS"
        except ParamError as exc:
            out["param_result"] = exc.result.name
        out["guid_ke"] = await param.get_param_float("GUID_KE")
    return out


def test_mavsdk_goes_green_arms_and_flies_its_own_example_mission(tmp_path):
    with running_stack(tmp_path, sitl_args=("--speedup", "4")) as stack:
        result = asyncio.run(asyncio.wait_for(_mavsdk_as_its_user(stack.gcs_port), timeout=120))
        assert stack.procs["autopilot"].poll() is None
    assert result["health_all_ok"] is True and result["is_armable"] is True
    assert result["armed_before"] is False and result["armed"] is True
    assert result["in_air"] is True and result["landed_state"].name == "IN_AIR"
    assert (result["auto_mode"], result["paused_mode"], result["rtl_mode"]) == (
        "MISSION",
        "HOLD",
        "RETURN_TO_LAUNCH",
    )
    assert result["param_result"] == "VALUE_OUT_OF_RANGE"  # a refusal, said at once: not TIMEOUT
    assert result["guid_ke"] == 20.0  # the default, still in force
