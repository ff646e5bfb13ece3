"""The Params tab at 80 × 24 and 120 × 40, driven by Textual's pilot: against a real ``ppf
autopilot`` (fetch, the schema's description, unit, range and default, the live filter, an edit
whose prompt gives the range and default, the modified mark), and against a vehicle that is not
ppf (its parameters with blanks for what ppf's schema does not know)."""

from __future__ import annotations

import asyncio
import time

from fullstack import running_stack
from textual.widgets import DataTable, Input, TabbedContent

from ppf.gcs.app import GcsApp
from ppf.gcs.sources import LinkSource
from ppf.protocol.dialect import mavlink
from ppf.protocol.parameters import SCHEMA
from ppf.transport import free_udp_port


async def _until(pilot, predicate, timeout_s: float = 20.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s  # a deadline only: the wait is on the condition
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or predicate}")
        await pilot.pause(0.05)


def _screen(app: GcsApp) -> list[str]:
    """The screen's text, one string per row, as the terminal shows it."""
    return [strip.text for strip in app.screen._compositor.render_strips()]


def _detail_lines(app: GcsApp) -> list[str]:
    """The rows of the screen the detail lines under the table take."""
    region = app.query_one("#param-detail").region
    return [row[region.x : region.right] for row in _screen(app)[region.y : region.bottom]]


def _words_whole(app: GcsApp) -> None:
    """The selected parameter's detail is on screen whole: every word, none cut at the edge."""
    row = app.params.selected
    shown = " ".join(" ".join(_detail_lines(app)).split())
    assert shown == " ".join(row.detail().split()), (shown, row.detail())


def _cells(app: GcsApp) -> dict[str, tuple]:
    table = app.query_one("#param-table", DataTable)
    return {
        str(r[0]): tuple(str(c) for c in r) for r in (table.get_row_at(i) for i in range(table.row_count))
    }


def test_params_tab_with_a_ppf_vehicle_at_80x24_and_120x40(tmp_path):
    with running_stack(tmp_path) as stack:

        async def run() -> None:
            app = GcsApp(LinkSource(f"udpin:127.0.0.1:{stack.gcs_port}"))
            async with app.run_test(size=(80, 24)) as pilot:
                model = app.source.session.model
                await _until(pilot, lambda: model.target is not None, what="the vehicle")
                await pilot.press("3", "r")
                await _until(pilot, lambda: model.param_count and len(model.params) == model.param_count)
                await _until(pilot, lambda: len(app.params.shown) == len(SCHEMA), 5.0, "the table")
                status = str(app.query_one("#params-status").content)
                assert f"{len(SCHEMA)} of {len(SCHEMA)} parameters · 0 modified" in status
                cells = _cells(app)
                assert cells["GUID_KE"] == ("GUID_KE", "20", "m", "")  # narrow: name, value, unit, mark
                assert cells["CTRL_TYPE"] == ("CTRL_TYPE", "0 smc", "", "")  # a choice is named
                # The longest details (those that wrap most; the others are shorter) fit 80
                # columns with no word cut.
                table = app.query_one("#param-table", DataTable)
                longest = sorted(app.params.shown, key=lambda r: -max(map(len, r.detail().splitlines())))
                for row in longest[:3]:
                    table.move_cursor(row=app.params.shown.index(row))
                    await pilot.pause()
                    assert app.params.selected == row
                    _words_whole(app)
                # The live filter: '/' goes to it, each key filters, Enter goes back to the table.
                await pilot.press("slash")
                assert isinstance(app.focused, Input)
                await pilot.press("g", "u", "i")
                assert [r.name for r in app.params.shown] == ["GUID_KE"]
                assert "filter 'gui': 1 shown" in str(app.query_one("#params-status").content)
                await pilot.press("enter")
                assert isinstance(app.focused, DataTable)
                await pilot.press("e")  # the prompt gives the range, unit and default
                await _until(pilot, lambda: app.screen.query("#prompt-input"), 5.0, "the prompt")
                assert "GUID_KE: 1..500 m; default 20:" in str(app.screen.query_one("Label").content)
                app.screen.query_one("#prompt-input", Input).value = "25"
                await pilot.press("enter")
                await _until(
                    pilot, lambda: model.params["GUID_KE"].value == 25.0, what="the vehicle's answer"
                )
                await _until(pilot, lambda: _cells(app)["GUID_KE"][-1] == "*", 5.0, "the mark")
                assert "default 20 · modified from its default" in app.params.selected.detail()
                _words_whole(app)
                assert "1 modified" in str(app.query_one("#params-status").content)
                # Escape leaves the filter too; emptied, every parameter is back.
                await pilot.press("slash", "backspace", "backspace", "backspace", "escape")
                assert isinstance(app.focused, DataTable) and len(app.params.shown) == len(SCHEMA)
                # A choice's name is a value the prompt takes.
                table.move_cursor(row=[r.name for r in app.params.shown].index("CTRL_TYPE"))
                await pilot.press("e")
                await _until(pilot, lambda: app.screen.query("#prompt-input"), 5.0, "the prompt")
                assert "CTRL_TYPE: 0 smc, 1 ladrc; default 0 smc:" in str(
                    app.screen.query_one("Label").content
                )
                app.screen.query_one("#prompt-input", Input).value = "ladrc"
                await pilot.press("enter")
                await _until(
                    pilot, lambda: model.params["CTRL_TYPE"].value == 1.0, what="the vehicle's answer"
                )
                # Another gain set: its gains are not compared with the first set's defaults.
                table.move_cursor(row=[r.name for r in app.params.shown].index("GAIN_SET"))
                await pilot.press("e")
                await _until(pilot, lambda: app.screen.query("#prompt-input"), 5.0, "the prompt")
                app.screen.query_one("#prompt-input", Input).value = "50hz-gps1hz"
                await pilot.press("enter")
                await _until(pilot, lambda: model.params["ALT_WO"].value == 5.0, what="the set's gains")
                await _until(pilot, lambda: _cells(app)["GAIN_SET"][-1] == "*", 5.0, "the mark")
                assert _cells(app)["ALT_WO"][-1] == ""
                alt_wo = next(r for r in app.params.shown if r.name == "ALT_WO")
                assert "default 20 with GAIN_SET 0; GAIN_SET 2 loads its own" in alt_wo.detail()
                assert "3 modified" in str(app.query_one("#params-status").content)
                # At 120 × 40 the table adds each parameter's range and default.
                await pilot.resize_terminal(120, 40)
                await _until(pilot, lambda: len(_cells(app)["GUID_KE"]) == 6, 5.0, "the wide table")
                cells = _cells(app)
                assert cells["GUID_KE"] == ("GUID_KE", "25", "m", "1..500", "20", "*")
                assert cells["CTRL_TYPE"] == ("CTRL_TYPE", "1 ladrc", "", "0..1", "0 smc", "*")
                assert cells["THR_MAX"][-1] == ""  # 272.7 arrives as a float32: still the default
                _words_whole(app)

        asyncio.run(run())


def test_params_tab_with_a_vehicle_that_is_not_ppf():
    """ArduPilot's names and values, with blanks where ppf's schema has nothing to say."""
    vehicle = mavlink.MAVLink(None, 1, 1)

    def wire(msg):
        return mavlink.MAVLink(None, 0, 0).decode(bytearray(msg.pack(vehicle)))

    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, mavlink.MAV_STATE_STANDBY, 3
    )
    names = ("WPNAV_SPEED", "GUID_KE")  # GUID_KE: a ppf name, but this vehicle's own parameter
    values = [
        mavlink.MAVLink_param_value_message(n.encode(), v, mavlink.MAV_PARAM_TYPE_REAL32, len(names), i)
        for i, (n, v) in enumerate(zip(names, (500.0, 7.0), strict=True))
    ]

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=(80, 24)) as pilot:
            source = app.source
            with source.lock:
                for msg in (heartbeat, *values):
                    source.session.model.handle(wire(msg), source.now())
            await pilot.press("3")
            await _until(pilot, lambda: len(app.params.shown) == 2, 5.0, "the table")
            assert _cells(app) == {
                "GUID_KE": ("GUID_KE", "7", "", ""),
                "WPNAV_SPEED": ("WPNAV_SPEED", "500", "", ""),
            }
            assert app.params.selected.detail().startswith("GUID_KE = 7: not a ppf parameter")
            _words_whole(app)
            status = str(app.query_one("#params-status").content)
            assert "2 of 2 parameters" in status and "modified" not in status
            await pilot.press("e")
            await _until(pilot, lambda: app.screen.query("#prompt-input"), 5.0, "the prompt")
            assert "GUID_KE (no range known for this vehicle):" in str(app.screen.query_one("Label").content)
            await pilot.press("escape")
            # A click enters the filter too; once left, the keys are the app's again.
            await pilot.click("#param-filter")
            assert isinstance(app.focused, Input)
            await pilot.press("w", "p", "enter")
            assert [r.name for r in app.params.shown] == ["WPNAV_SPEED"]
            await pilot.press("2", "3", "4")
            assert app.query_one(TabbedContent).active == "messages"
            await pilot.press("3", "slash", "backspace", "backspace", "enter")
            await pilot.resize_terminal(120, 40)
            await _until(pilot, lambda: len(_cells(app)["GUID_KE"]) == 6, 5.0, "the wide table")
            assert _cells(app)["WPNAV_SPEED"] == ("WPNAV_SPEED", "500", "", "", "", "")

    asyncio.run(run())
