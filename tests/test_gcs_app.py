"""``ppf gcs`` driven by Textual's pilot against the real stack (``ppf sitl`` + ``ppf autopilot``
processes on loopback UDP): open, upload (checked with MAVSDK), start, watch, edit a parameter
(read back with pymavlink); an upload whose vehicle is killed mid-transfer. How quickly keys
answer with telemetry at 50 Hz is a benchmark (``ppf bench``: ``gcs.key_latency_max_ms``)."""

from __future__ import annotations

import asyncio
import math
import re
import signal
import threading
import time

import pytest
from fullstack import running_stack
from textual.widgets import Input, RichLog, TabbedContent

from ppf.benchmarks.gcs import telemetry_at_50_hz
from ppf.gcs.app import GcsApp
from ppf.gcs.paramfile import read_params
from ppf.gcs.sources import LinkSource
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission, save_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.missions.model import MissionItem
from ppf.protocol.dialect import mavlink
from ppf.transport import free_udp_port

SIZE = (100, 30)


async def _until(pilot, predicate, timeout_s: float = 20.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or predicate}")
        await pilot.pause(0.05)


async def _answer_prompt(pilot, app: GcsApp, text: str) -> None:
    await _until(pilot, lambda: bool(app.screen.query("#prompt-input")), 5.0, "the prompt")
    app.screen.query_one("#prompt-input", Input).value = text
    await pilot.press("enter")


async def _download_with_mavsdk(gcs_port: int) -> list:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None
        return await MissionRawAsync(system).download_mission()


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_every_key_of_every_tab_shows_in_the_key_bar_in_words(size):
    """Each tab's key bar holds every key that works there (the app's and the tab's, tab keys
    included), each whole on screen, in two rows at most; the words are an operator's."""
    from textual.widgets._footer import FooterKey

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=size) as pilot:
            for key, tab in (("1", "flight"), ("2", "mission"), ("3", "params"), ("4", "messages")):
                await pilot.press(key)
                await pilot.pause()
                shown = {k.description: k.region for k in app.query(FooterKey)}
                works = {
                    b.description
                    for b in app.BINDINGS
                    if b.show and app.check_action(b.action.split("(")[0], ()) is not False
                }
                assert works <= set(shown), (tab, works - set(shown))
                assert {"tabs", "start", "hold", "rtl", "open", "quit"} <= works
                assert all(r.width > 0 and r.right <= size[0] for r in shown.values()), (tab, shown)
                assert len({r.y for r in shown.values()}) <= 2, (tab, shown)
                if tab == "mission":
                    assert {"upload", "download"} <= set(shown)

    asyncio.run(run())


def test_open_upload_start_watch_and_tune_from_the_gcs(tmp_path):
    pytest.importorskip("mavsdk.asyncio")
    s_path, _ = load_mission(example_path("s-path"))
    with running_stack(tmp_path, sitl_args=("--speedup", "10")) as stack:
        url = f"udpin:127.0.0.1:{stack.gcs_port}"

        async def upload() -> None:
            app = GcsApp(LinkSource(url))
            async with app.run_test(size=SIZE) as pilot:
                session = lambda: app.source.session  # noqa: E731 - the live session, read in place
                await _until(pilot, lambda: session().model.target is not None, what="the vehicle")
                await pilot.press("o")
                await _answer_prompt(pilot, app, str(example_path("s-path")))
                await _until(pilot, lambda: len(session().items) == 4, what="the opened mission")
                await pilot.press("u")
                await _until(pilot, lambda: session().status == "uploaded 4 items", what="the upload")
                assert app.query_one(TabbedContent).active == "mission"

        asyncio.run(upload())
        downloaded = asyncio.run(_download_with_mavsdk(stack.gcs_port))
        assert [(i.command, i.x, i.y, i.z) for i in downloaded] == [
            (i.command, round(i.x * 1e7), round(i.y * 1e7), i.z) for i in s_path
        ]

        async def fly_and_tune() -> None:
            app = GcsApp(LinkSource(url))
            async with app.run_test(size=SIZE) as pilot:
                model = app.source.session.model
                await _until(pilot, lambda: model.mode == "idle", what="idle")
                await pilot.press("s")
                await _until(pilot, lambda: model.mode == "auto", what="auto")
                await _until(pilot, lambda: model.mission_current >= 2, 30.0, "the second leg")
                assert math.isfinite(model.alt_rel_m) and len(model.trail) > 10
                await pilot.press("3", "r")  # the Params tab, and fetch
                await _until(pilot, lambda: model.param_count and len(model.params) == model.param_count)
                await pilot.press("slash")  # the live filter, on the tab
                filt = app.query_one("#param-filter", Input)
                await _until(pilot, lambda: filt.has_focus, 5.0, "the filter")
                await pilot.press(*"GUID_KE", "enter")
                row = lambda: app.params.selected  # noqa: E731
                await _until(pilot, lambda: row() is not None and row().name == "GUID_KE", 5.0, "GUID_KE")
                await pilot.press("e")
                await _answer_prompt(pilot, app, "25")
                await _until(pilot, lambda: any(m.text == "GUID_KE = 25" for m in model.messages))
                await pilot.press("w")  # on the Params tab: the parameters to a QGC file
                await _answer_prompt(pilot, app, str(tmp_path / "tuned.params"))
                await _until(pilot, lambda: (tmp_path / "tuned.params").exists(), what="the saved file")
                assert read_params(tmp_path / "tuned.params")["GUID_KE"] == 25.0
                await pilot.press("h")  # return to launch: the vehicle's heartbeat says rtl
                await _until(pilot, lambda: model.mode == "rtl", what="rtl")
                # Armed: q asks first, and anything but yes keeps the ground station open.
                await pilot.press("q")
                await _answer_prompt(pilot, app, "y")
                await _until(pilot, lambda: any(m.text.startswith("quit: not quit") for m in model.messages))
                assert app.is_running
                await pilot.press("q")
                await _answer_prompt(pilot, app, "yes")
                await _until(pilot, lambda: not app.is_running, what="the app to quit")

        asyncio.run(fly_and_tune())
        with stack.client() as gcs:  # read back by another ground station
            gcs.connect()
            gcs.link.send([mavlink.MAVLink_param_request_read_message(1, 1, b"GUID_KE", -1)])
            reply = gcs.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "GUID_KE")
            assert reply.param_value == 25.0


def test_an_upload_to_a_vehicle_killed_mid_transfer_fails_clearly(tmp_path):
    # A long mission, so the transfer lasts long enough to kill the autopilot in the middle of it.
    items = [
        MissionItem(
            16, DEFAULT_HOME.lat_deg + 0.001 * (k % 20), DEFAULT_HOME.lon_deg + 0.001 * (k // 20), 150.0
        )
        for k in range(900)
    ]
    plan = tmp_path / "long.waypoints"
    save_mission(plan, items, DEFAULT_HOME)
    with running_stack(tmp_path, sitl_args=("--speedup", "1")) as stack:

        async def run() -> None:
            app = GcsApp(LinkSource(f"udpin:127.0.0.1:{stack.gcs_port}"))
            async with app.run_test(size=SIZE) as pilot:
                session = app.source.session
                await _until(pilot, lambda: session.model.target is not None, what="the vehicle")
                app.source.submit(lambda s, now: s.open_mission(plan, now))
                await _until(pilot, lambda: len(session.items) >= 900, what="the opened mission")
                killed = threading.Event()

                def kill_mid_transfer() -> None:  # watches the transfer as closely as a thread can
                    deadline = time.monotonic() + 10.0
                    while time.monotonic() < deadline:
                        up = session.upload
                        if up is not None and len(up.sent) >= 50:
                            stack.procs["autopilot"].send_signal(signal.SIGKILL)
                            killed.set()
                            return
                        time.sleep(0.0001)

                watcher = threading.Thread(target=kill_mid_transfer, daemon=True)
                watcher.start()
                await pilot.press("2", "u")  # upload is the mission tab's key
                await _until(pilot, killed.is_set, 10.0, "the kill")
                watcher.join()
                await _until(pilot, lambda: session.transfer_progress is None, 10.0, "the upload to give up")
                assert session.status.startswith("upload failed: no answer from the vehicle")
                await pilot.press("4")  # the UI still answers
                assert app.query_one(TabbedContent).active == "messages"
                await pilot.pause(0.3)
                log = app.query_one("#log", RichLog)
                assert any("upload failed" in line.text for line in log.lines)

        asyncio.run(run())


def test_keys_switch_tabs_with_telemetry_at_50_hz():
    """Under a busy vehicle's telemetry every tab key is obeyed (how fast is ``ppf bench``'s)."""
    port = free_udp_port()
    stop = threading.Event()

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{port}"))
        async with app.run_test(size=(120, 40)) as pilot:
            model = app.source.session.model
            await _until(pilot, lambda: len(model.trail) > 50, 10.0, "telemetry")
            tabs = app.query_one(TabbedContent)
            for key, tab in [("2", "mission"), ("3", "params"), ("4", "messages"), ("1", "flight")] * 2:
                await pilot.press(key)
                await _until(pilot, lambda t=tab: tabs.active == t, 5.0, f"the {tab} tab")
            assert model.link.received > 500

    sender = threading.Thread(target=telemetry_at_50_hz, args=(port, stop), daemon=True)
    sender.start()
    try:
        asyncio.run(run())
    finally:
        stop.set()
        sender.join(timeout=5)


def test_replay_keys_and_bad_input_in_prompts():
    """The replay's keys (play/pause, seek, go to) and what a slip of the finger does: nothing
    but one line in the messages."""
    from test_gcs_snapshots import _replay_app

    async def run() -> None:
        app = _replay_app(50.0)
        r = app.source.replay
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("space")
            assert not r.paused
            await pilot.press("space")
            assert r.paused
            t = r.t_s
            await pilot.press("right_square_bracket")
            assert abs(r.t_s - (t + 10.0)) < 1e-6
            await pilot.press("g")
            await _answer_prompt(pilot, app, "nan%")
            await pilot.press("g")
            await _answer_prompt(pilot, app, "1e300")  # finite, but 1e309 ns: clamped to the end
            assert r.t_s == r.end_s
            await pilot.press("g")
            await _answer_prompt(pilot, app, "25%")
            assert abs(r.percent - 25.0) < 1e-6
            assert app.check_action("upload", ()) is False  # a replay offers nothing that sends
            await pilot.press("2", "e")  # edit the first item, then answer with blanks
            await _answer_prompt(pilot, app, " , ")
            await pilot.pause(0.3)
            texts = [m.text for m in app.source.session.model.messages]
            assert any("go to: must be 0..100 %" in t for t in texts)
            assert app.is_running

    asyncio.run(run())


def test_a_lost_link_marks_every_reading_as_the_last_heard():
    """Link lost: GPS is not green and the readings are dimmed and said to be the last heard,
    not shown as live; with the link back they are live again."""
    vehicle = mavlink.MAVLink(None, 1, 1)

    def wire(msg):
        return mavlink.MAVLink(None, 0, 0).decode(bytearray(msg.pack(vehicle)))

    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, 1, 1 << 16, mavlink.MAV_STATE_STANDBY, 3
    )
    gps = mavlink.MAVLink_gps_raw_int_message(0, 3, 491000000, 87000000, 200000, 0, 0, 800, 0, 12)

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=(80, 24)) as pilot:
            source = app.source
            with source.lock:
                t = source.now()
                for msg in (heartbeat, gps):
                    source.session.model.handle(wire(msg), t - 10.0)  # heard 10 s ago, not since
            app.refresh_views()
            await pilot.pause()
            status = app.query_one("#status").content
            telemetry = app.query_one("#telemetry").content
            assert "GPS 3D · 12 sats (last heard)" in status.plain
            assert not [s for s in status.spans if "green" in str(s.style)]
            assert "(last heard)" in telemetry.plain and str(telemetry.style) == "dim"
            with source.lock:
                for msg in (heartbeat, gps):
                    source.session.model.handle(wire(msg), source.now())
            app.refresh_views()
            await pilot.pause()
            status = app.query_one("#status").content
            assert "last heard" not in status.plain and [s for s in status.spans if "green" in str(s.style)]

    asyncio.run(run())


def test_quit_asks_for_a_vehicle_lost_while_armed():
    """A vehicle last heard armed, its link lost since: most likely still flying, so q asks
    first (saying when it was heard) and anything but yes keeps the ground station open."""
    vehicle = mavlink.MAVLink(None, 1, 1)
    armed = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_PARAFOIL,
        mavlink.MAV_AUTOPILOT_GENERIC,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        3 << 16,
        mavlink.MAV_STATE_ACTIVE,
        3,
    )

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=(80, 24)) as pilot:
            source = app.source
            with source.lock:
                frame = mavlink.MAVLink(None, 0, 0).decode(bytearray(armed.pack(vehicle)))
                source.session.model.handle(frame, source.now() - 10.0)  # heard 10 s ago, not since
            model = source.session.model
            assert model.armed and not model.connected(source.now())
            await pilot.press("q")
            await _until(pilot, lambda: bool(app.screen.query("#prompt-input")), 5.0, "the prompt")
            said = re.search(r"ARMED when last heard, (\d+) s ago", app.screen.question)
            assert said and int(said[1]) >= 10  # 10 s, and the time the pilot took since
            await _answer_prompt(pilot, app, "no")
            await _until(pilot, lambda: any(m.text.startswith("quit: not quit") for m in model.messages))
            assert app.is_running

    asyncio.run(run())
