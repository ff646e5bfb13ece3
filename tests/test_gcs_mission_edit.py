"""Editing the mission on screen in ``ppf gcs``: insert, delete, move, change type and edit an
item's place, each checked as a ppf vehicle checks an upload. The session against the real
autopilot object (what the screen refuses, the vehicle refuses too; what it keeps, the vehicle
takes); the app by its keys at 80 × 24 and 120 × 40 on a mission opened from a file; and
against the real stack, a download that asks before it replaces edits not uploaded."""

from __future__ import annotations

import asyncio
from dataclasses import replace

import pytest
from fullstack import running_stack
from test_gcs import VEHICLE, _exchange, _wire
from test_gcs_app import _answer_prompt, _until
from textual.widgets import Input, Label

from ppf.autopilot.core import Autopilot
from ppf.gcs.app import GcsApp
from ppf.gcs.inputs import ItemFields, kind_text, parse_item_edit, parse_item_insert, parse_item_kind
from ppf.gcs.session import GcsSession
from ppf.gcs.sources import LinkSource
from ppf.missions.examples import example_path
from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.model import (
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
    MissionItem,
)
from ppf.protocol.dialect import mavlink
from ppf.transport import free_udp_port

SIZES = pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])


def _vehicle_session() -> tuple[Autopilot, GcsSession]:
    ap, session = Autopilot(), GcsSession()
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)  # a ppf vehicle: its rules
    assert session.open_mission(example_path("s-path"), 0.0) and not session.edited
    return ap, session


def test_edits_renumber_and_the_vehicle_takes_what_the_screen_keeps():
    ap, session = _vehicle_session()
    s_path = list(session.items)  # four waypoints, 160 m above home
    # A loiter of two turns 200 m north of item 1, after it: the items after it move up one.
    assert session.insert_item(1, NAV_LOITER_TURNS, ItemFields(offset_ne_m=(200.0, 0.0)))
    assert session.status == "item 2 inserted, not uploaded" and session.edited
    loiter = session.items[2]
    n, e, _ = Home(s_path[1].x, s_path[1].y).to_local(loiter.x, loiter.y, 0.0)
    assert abs(n - 200.0) < 0.02 and abs(e) < 0.02  # placed to 1e-7° (1.1 cm), as the wire carries it
    assert (loiter.z, loiter.frame, loiter.param1, loiter.param3) == (160.0, s_path[1].frame, 1.0, 60.0)
    assert session.set_item_kind(3, NAV_ARC_WAYPOINT, -120.0)  # the old item 2, as an arc
    assert session.move_item(3, -1) and session.status == "item 3 moved to 2, not uploaded"
    assert session.delete_item(4) and session.edit_item(0, ItemFields(lat_lon=(49.0995, 8.6995)))
    assert [i.command for i in session.items] == [NAV_WAYPOINT, NAV_WAYPOINT, NAV_ARC_WAYPOINT, 18]
    assert session.items[2].param1 == -120.0 and (session.items[0].x, session.items[0].y) == (49.0995, 8.6995)
    kept = list(session.items)
    # Edits the vehicle would refuse: one line each, the mission on screen as it was; and the
    # vehicle does refuse each of them when uploaded anyway (its mission server's checks).
    refused = {
        "arc angle 400": (lambda: session.set_item_kind(2, NAV_ARC_WAYPOINT, 400.0), "within ±360°"),
        "0 turns": (lambda: session.set_item_kind(3, NAV_LOITER_TURNS, 0.0), "must be > 0"),
        "too high": (lambda: session.edit_item(1, ItemFields(alt_m=10_200.0)), "at most 10000"),
        "an arc onto its start": (
            lambda: session.edit_item(2, ItemFields(lat_lon=(kept[1].x, kept[1].y))),
            "item 2",
        ),
    }
    candidates = {
        "arc angle 400": replace(kept[2], param1=400.0),
        "0 turns": replace(kept[3], param1=0.0),
        "too high": replace(kept[1], z=10_200.0),
        "an arc onto its start": replace(kept[2], x=kept[1].x, y=kept[1].y),
    }
    seqs = {"arc angle 400": 2, "0 turns": 3, "too high": 1, "an arc onto its start": 2}
    for k, (what, (edit, said)) in enumerate(refused.items()):
        assert not edit(), what
        assert session.status.startswith("refused: item") and said in session.status, (what, session.status)
        assert session.items == kept, what
        seq = seqs[what]
        session.items = [*kept[:seq], candidates[what], *kept[seq + 1 :]]
        _exchange(session, ap, session.start_upload(1.0 + k))
        assert session.status.startswith("upload failed"), (what, session.status)
        session.items = kept
    # What the screen kept, the vehicle takes; uploaded, it is no longer marked as edited.
    _exchange(session, ap, session.start_upload(10.0))
    assert session.status == "uploaded 4 items" and ap.missions.items == kept and not session.edited


def test_a_mission_with_a_fault_can_still_be_mended_and_an_empty_one_filled():
    session = GcsSession()  # no vehicle yet: the mission is made for a ppf one
    session.items = [
        MissionItem(NAV_WAYPOINT, 49.101, 8.7, 150.0),
        MissionItem(NAV_LOITER_UNLIM, 49.102, 8.7, 150.0, param3=5.0),  # under the 20 m least
    ]
    session.file_home = DEFAULT_HOME
    assert session.edit_item(0, ItemFields(alt_m=140.0))  # the fault was there already
    assert "the vehicle would refuse it: item 1: loiter radius 5 m" in session.status
    assert session.edit_item(1, ItemFields(extra=80.0)) and session.status == "item 1 edited, not uploaded"
    assert not session.edit_item(1, ItemFields(extra=5.0)) and session.items[1].param3 == 80.0
    # Emptied, then the first item again: at home, or where the operator says.
    assert session.delete_item(1) and session.delete_item(0) and session.items == []
    assert session.insert_place(-1) == (DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg)
    assert not session.insert_item(-1, NAV_WAYPOINT) and "give its altitude" in session.status
    assert session.insert_item(-1, NAV_WAYPOINT, ItemFields(offset_ne_m=(0.0, 300.0), alt_m=120.0))
    assert session.status == "item 0 inserted, not uploaded"
    n, e, _ = DEFAULT_HOME.to_local(session.items[0].x, session.items[0].y, DEFAULT_HOME.alt_m)
    assert abs(n) < 0.02 and abs(e - 300.0) < 0.02  # metres east of home, as typed (to 1e-7°: 1.1 cm)
    nowhere = GcsSession()  # no home, no vehicle: there is no place to offer
    assert not nowhere.insert_item(-1, NAV_WAYPOINT) and "give LAT LON ALT" in nowhere.status
    assert nowhere.insert_item(-1, NAV_WAYPOINT, ItemFields(lat_lon=(49.1, 8.7), alt_m=100.0))
    assert not nowhere.move_item(0, 1) and nowhere.status == "item 0 is already last"


def test_another_autopilots_commands_do_not_block_edits():
    """ArduPilot keeps commands ppf does not fly (DO_JUMP): their items are its business, so an
    edit elsewhere is checked field by field only."""
    session = GcsSession()
    plane = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 10, mavlink.MAV_STATE_ACTIVE, 3
    )
    session.model.handle(_wire(plane, VEHICLE), 0.0)
    session.items = [MissionItem(NAV_WAYPOINT, 49.1, 8.7, 100.0), MissionItem(177, 0.0, 0.0, 0.0, param1=1)]
    assert session.edit_item(0, ItemFields(alt_m=120.0)) and "would refuse" not in session.status
    assert not session.edit_item(0, ItemFields(lat_lon=(91.0, 8.7))) and "latitude 91" in session.status
    assert (
        not session.set_item_kind(1, NAV_WAYPOINT) and "DO_JUMP (177) does not change type" in session.status
    )


def test_what_the_operator_types_for_an_item():
    assert parse_item_edit(2, "49.1 8.7 160") == ItemFields(lat_lon=(49.1, 8.7), alt_m=160.0)
    assert parse_item_edit(2, "49.1, 8.7, 160, -80", "RADIUS") == ItemFields((49.1, 8.7), None, 160.0, -80.0)
    assert parse_item_edit(2, "20W 100n 150") == ItemFields(offset_ne_m=(100.0, -20.0), alt_m=150.0)
    assert parse_item_edit(2, "100s 0e") == ItemFields(offset_ne_m=(-100.0, 0.0))
    for bad in ("100n", "100n 20s", "100n 20e 1 2", "49.1 8.7", "1 2 3 4", "nan", "x"):
        with pytest.raises(ValueError, match=r"^item 2: .*: expected ALT, LAT LON ALT or 100n 20e ALT$"):
            parse_item_edit(2, bad)
    assert parse_item_insert(3, "loiter 200n 0e") == (NAV_LOITER_UNLIM, ItemFields(offset_ne_m=(200.0, 0.0)))
    assert parse_item_insert(3, "wp") == (NAV_WAYPOINT, ItemFields())  # the place offered
    assert parse_item_insert(3, "  ") is None
    with pytest.raises(
        ValueError, match=r"^insert after item 3: 'jump': expected waypoint, arc, loiter, turns or time$"
    ):
        parse_item_insert(3, "jump 4")
    with pytest.raises(ValueError, match=r"expected KIND, then ALT, LAT LON ALT or 100n 20e ALT, then DEG$"):
        parse_item_insert(3, "arc 1 2 3 4 5")
    assert parse_item_kind(1, "Arc -90") == (NAV_ARC_WAYPOINT, -90.0) and parse_item_kind(1, "l") == (
        17,
        None,
    )
    assert kind_text(NAV_LOITER_TURNS, 2.0) == "turns 2" and kind_text(NAV_WAYPOINT, 0.0) == "waypoint"
    with pytest.raises(ValueError, match=r"^item 1: 'x': turns takes N, a number$"):
        parse_item_kind(1, "turns x")
    with pytest.raises(ValueError, match=r"^item 1: 'waypoint 3': expected waypoint, arc DEG"):
        parse_item_kind(1, "waypoint 3")


def _status_lines(app: GcsApp) -> list[str]:
    """The Mission tab's status line as the screen shows it, row by row."""
    status = app.query_one("#mission-status")
    return [status.render_line(y).text.strip() for y in range(status.size.height)]


@SIZES
def test_the_keys_insert_delete_move_retype_and_edit(size: tuple[int, int]):
    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))  # no vehicle: nothing is sent
        async with app.run_test(size=size) as pilot:
            session = app.source.session
            table = app.query_one("#items")
            await pilot.press("o")
            await _answer_prompt(pilot, app, str(example_path("s-path")))
            await _until(pilot, lambda: len(session.items) == 4, what="the opened mission")
            s_path = list(session.items)
            await pilot.press("down", "i")  # after item 1: the prompt offers a waypoint half way to item 2
            await _until(pilot, lambda: bool(app.screen.query("#prompt-input")), 5.0, "the prompt")
            await pilot.pause()
            label = app.screen.query_one(Label)  # the question, read to its end at 80 columns too
            shown = " ".join(label.render_line(y).text.strip() for y in range(label.size.height))
            assert shown.endswith("then LAT LON ALT, or 100n 20e (m from item 1):"), shown
            offered = app.screen.query_one("#prompt-input", Input).value.split()
            assert offered[0] == "waypoint" and float(offered[3]) == s_path[1].z
            assert abs(float(offered[2]) - (s_path[1].y + s_path[2].y) / 2) < 1e-7  # printed to 1e-7°
            await _answer_prompt(pilot, app, "loiter 200n 0e")
            await _until(pilot, lambda: len(session.items) == 5, what="the insert")
            assert session.items[2].command == NAV_LOITER_UNLIM and table.cursor_row == 2
            await pilot.press("t")
            await _answer_prompt(pilot, app, "turns 2")
            await pilot.pause()
            assert (session.items[2].command, session.items[2].param1) == (NAV_LOITER_TURNS, 2.0)
            await pilot.press("shift+up")  # the loiter before item 1; the cursor goes with it
            await pilot.pause()
            assert session.items[1].command == NAV_LOITER_TURNS and table.cursor_row == 1
            await pilot.press("shift+down", "delete")  # back down, then gone: four waypoints again
            await pilot.pause()
            assert session.items == s_path and session.edited and table.cursor_row == 2
            await pilot.press("e")
            await _answer_prompt(pilot, app, "49.1031 8.7021 170")
            await pilot.pause()
            assert (session.items[2].x, session.items[2].y, session.items[2].z) == (49.1031, 8.7021, 170.0)
            lines = _status_lines(app)
            assert lines[0].startswith("4 items, edited: not uploaded") and "item 2 edited" in " ".join(lines)
            # Refused: one line, read in full on the tab (and in the messages); nothing changed.
            edited = list(session.items)
            await pilot.press("e")
            await _answer_prompt(pilot, app, "49.1031 8.7021 12000")
            await pilot.pause(0.3)
            assert session.items == edited
            shown = " ".join(_status_lines(app))
            assert "refused: item 2: altitude 12000 m is 12000 m above home (at most 10000)" in shown, shown
            assert any("at most 10000" in m.text for m in session.model.messages)
            await pilot.press("e")
            await _answer_prompt(pilot, app, "north")  # a slip of the finger: one line
            await pilot.pause()
            assert session.items == edited and app.is_running

    asyncio.run(run())


def test_download_asks_before_it_replaces_edits_not_uploaded(tmp_path):
    with running_stack(tmp_path, sitl_args=("--speedup", "1")) as stack:

        async def run() -> None:
            app = GcsApp(LinkSource(f"udpin:127.0.0.1:{stack.gcs_port}"))
            async with app.run_test(size=(80, 24)) as pilot:
                session = app.source.session
                await _until(pilot, lambda: session.model.target is not None, what="the vehicle")
                await pilot.press("o")
                await _answer_prompt(pilot, app, str(example_path("s-path")))
                await _until(pilot, lambda: len(session.items) == 4, what="the opened mission")
                await pilot.press("u")
                await _until(pilot, lambda: session.status == "uploaded 4 items", what="the upload")
                await pilot.press("d")  # nothing edited: no question
                assert not app.screen.query("#prompt-input")
                await _until(pilot, lambda: session.status == "downloaded 4 items", what="the download")
                await pilot.press("down", "delete")
                assert len(session.items) == 3 and session.edited
                await pilot.press("d")
                await _until(pilot, lambda: bool(app.screen.query("#prompt-input")), 5.0, "the question")
                question = str(app.screen.query_one(Label).content)
                assert question == "Replace your 3 edited items with the vehicle's mission? Type yes:"
                await _answer_prompt(pilot, app, "y")  # not yes: the edits stay
                kept = "download: cancelled, your edits are kept ('y' is not yes: type yes in full)"
                await _until(pilot, lambda: session.status == kept)
                assert len(session.items) == 3 and session.edited
                await pilot.press("c")  # the rows are not the vehicle's items until the upload
                edited = "set current: the mission on screen is edited; upload it first"
                await _until(pilot, lambda: session.status == edited, 5.0, "set current refused")
                await pilot.press("o")  # a file would replace the edits: asked first, Escape keeps them
                await _until(pilot, lambda: bool(app.screen.query("#prompt-input")), 5.0, "the question")
                asked = str(app.screen.query_one(Label).content)
                assert asked == "Open a file in place of your 3 edited items (not uploaded)? Type yes:"
                await pilot.press("escape")
                await _until(pilot, lambda: session.status == "open: cancelled, your edits are kept", 5.0)
                assert len(session.items) == 3 and session.edited
                await pilot.press("d")
                await _answer_prompt(pilot, app, "yes")
                await _until(pilot, lambda: session.status == "downloaded 4 items", what="the download")
                assert not session.edited
                await pilot.press("delete", "u")  # an edit uploaded is the vehicle's: d asks nothing
                await _until(pilot, lambda: session.status == "uploaded 3 items", what="the upload")
                assert not session.edited
                await pilot.press("d")
                assert not app.screen.query("#prompt-input")
                await _until(pilot, lambda: session.status == "downloaded 3 items", what="the download")

        asyncio.run(run())
