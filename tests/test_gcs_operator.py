"""What an operator in the field sees on ``ppf gcs`` at 80 × 24 and 120 × 40: the Flight tab's
alert line (held until acknowledged) and HUD, the sparklines' names and units, the Messages tab
after it has been hidden, whole prompts, and the critical alert when the autopilot restarts in
flight (the real ``ppf sitl`` + ``ppf autopilot`` processes, the autopilot killed and started
again). The screens are read as the terminal shows them (the compositor's rows), so a line cut at
the box's edge fails a test."""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from fullstack import running_stack
from test_gcs_app import _answer_prompt, _until
from test_gcs_snapshots import _replay_app

from ppf.gcs.app import GcsApp
from ppf.gcs.session import GcsSession
from ppf.gcs.sources import LinkSource
from ppf.gcs.widgets.flight import SERIES, clock, now_and_peak
from ppf.gcs.widgets.messages import MessageLog
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.protocol.dialect import mavlink
from ppf.protocol.modes import Mode, custom_mode
from ppf.protocol.severity import CRITICAL, INFO, WARNING
from ppf.transport import free_udp_port

SIZES = pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])


def screen_rows(app: GcsApp) -> list[str]:
    """The terminal's rows as the operator sees them."""
    return [strip.text for strip in app.screen._compositor.render_strips()]


def shown_whole(app: GcsApp, selector: str) -> None:
    """Every line of a Static fits its box: none is cut at the right edge."""
    widget = app.query_one(selector)
    width = widget.content_region.width
    for line in widget.content.plain.split("\n"):
        assert len(line) <= width, (selector, line, width)


@SIZES
def test_the_alert_line_holds_the_worst_until_acknowledged_and_the_hud_reads_true(size):
    """At 100 s the recorded flight has warned that its GCS link was lost; the alert line says
    so, on the Flight tab, until ``a``. The HUD's figures are the model's, each line whole."""

    async def run() -> None:
        app = _replay_app(100.0)
        async with app.run_test(size=size) as pilot:
            app.refresh_views()
            await pilot.pause()
            session, now = app.source.session, app.source.now()
            m = session.model
            alert = app.query_one("#alert").content.plain
            assert alert.startswith(" WARNING ") and "GCS link lost" in alert and "a acknowledge" in alert
            assert any("GCS link lost" in row for row in screen_rows(app))  # on screen, not cut away
            hud = app.query_one("#telemetry").content.plain
            distance, bearing, _ = session.to_home()
            assert f"roll {m.roll_deg:+.1f}°  pitch {m.pitch_deg:+.1f}°  hdg {m.heading_deg:03.0f}°" in hud
            assert f"climb {m.climb_m_s:+.2f} m/s" in hud and f"gs {m.ground_speed_m_s:.1f} m/s" in hud
            assert f"height {m.alt_rel_m:.1f} m" in hud
            assert f"home {distance:.0f} m {bearing:03.0f}°" in hud
            assert m.armed and f"flight {clock(m.flight_time_s(now))}" in hud
            assert 0.0 < m.flight_time_s(now) <= now  # armed in the log, and not before it began
            assert f"→ item {m.mission_current} " in hud  # flying the mission: the way to its item
            shown_whole(app, "#status")
            shown_whole(app, "#telemetry")
            rows = " ".join(" ".join(screen_rows(app)).split())  # the alert wraps onto a second row
            assert " ".join(alert.split()) in rows  # whole, to its last words
            for name, (_, factor) in SERIES.items():  # names an operator reads, with units
                values = [v * factor for v in m.history[name]]
                figures = app.query_one(f"#value-{name}").content
                assert str(figures) == now_and_peak(m.internals[name] * factor, values), name
                column = app.query_one(f"#value-{name}")
                assert len(str(figures)) <= column.content_region.width, name  # the figures not cut
            assert "hdg err°" in {str(lbl.content) for lbl in app.query(".series Label")}
            await pilot.press("a")
            await pilot.pause()
            app.refresh_views()
            assert app.query_one("#alert").content.plain == "no alerts"

    asyncio.run(run())


def test_the_sparkline_figures_fit_their_column_at_any_magnitude():
    """Now and peak, with the decimals the peak needs, in 13 characters or fewer (the column's
    width less its padding), from nothing at all to thousands."""
    cases = [(0.0, [0.0, 0.0]), (-0.004, [0.009, -0.0001]), (-123.4, [-999.9, 5.0]), (-12345.0, [99999.0])]
    texts = [now_and_peak(now, values) for now, values in cases]
    assert texts[:3] == ["+0 ±0", "-0.004 ±0.009", "-123 ±1000"]
    assert all(len(t) <= 13 for t in texts) and now_and_peak(math.nan, [1.0]) == "—"


def test_the_alert_is_the_worst_since_acknowledged_and_a_new_one_comes_back():
    session = GcsSession()
    m = session.model
    assert session.alert() is None
    m.event(1.0, "vehicle lost: no heartbeat for 3 s", CRITICAL)
    m.event(2.0, "upload refused", WARNING)
    m.event(3.0, "mission accepted", INFO)  # not an alert
    msg, count = session.alert()
    assert msg.text.startswith("vehicle lost") and count == 2  # the critical one, not the newest
    session.acknowledge()
    assert session.alert() is None
    m.event(4.0, "GPS lost", WARNING)
    msg, count = session.alert()
    assert msg.text == "GPS lost" and count == 1


@SIZES
def test_messages_written_while_hidden_are_full_width_and_followed(size):
    """The tab viewed once, then hidden while 60 lines arrive: shown again, each is one row at
    the tab's width (not wrapped at 20 columns), the newest in view; the keys scroll."""

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=size) as pilot:
            await pilot.press("4")
            await pilot.pause()
            await pilot.press("1")
            source = app.source
            text = "parameter upload from a file: setting GUID_KE"  # 46 characters, one row at 80
            with source.lock:
                for k in range(60):
                    source.session.model.event(source.now(), f"{text} #{k}", INFO)
            app.refresh_views()
            await pilot.press("4")
            log = app.query_one(MessageLog)
            await _until(pilot, lambda: any(f"{text} #59" in row.text for row in log.lines), 5.0, "the lines")
            rows = [row.text for row in log.lines]
            assert sum(text in row for row in rows) == 60  # one row each: none wrapped
            await _until(pilot, lambda: any("#59" in row for row in screen_rows(app)), 5.0, "the newest")
            assert log.has_focus and log.is_vertical_scroll_end
            await pilot.press("pageup")
            await pilot.pause()
            assert not log.is_vertical_scroll_end  # scrolled back: the newest out of view
            with source.lock:
                source.session.model.event(source.now(), "one more", INFO)
            app.refresh_views()
            await pilot.pause()
            assert not log.is_vertical_scroll_end  # a new line does not pull the operator down
            await pilot.press("end")
            await pilot.pause()
            assert log.is_vertical_scroll_end and any("one more" in row for row in screen_rows(app))

    asyncio.run(run())


@SIZES
def test_the_clear_prompt_is_whole_and_a_y_is_answered(size):
    """The question says to type yes, on screen; ``y`` is not taken for yes, and said so."""
    vehicle = mavlink.MAVLink(None, 1, 1)
    heartbeat = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC, 1, 1 << 16, mavlink.MAV_STATE_STANDBY, 3
    )

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=size) as pilot:
            source = app.source
            with source.lock:
                wire = mavlink.MAVLink(None, 0, 0).decode(bytearray(heartbeat.pack(vehicle)))
                source.session.model.handle(wire, source.now())  # a vehicle heard just now
            await pilot.press("2", "x")
            asked = lambda: any("Type yes to clear:" in r for r in screen_rows(app))  # noqa: E731
            await _until(pilot, asked, 5.0, "the prompt")
            assert any("Clear the vehicle's mission?" in r for r in screen_rows(app))
            await _answer_prompt(pilot, app, "y")
            status = "clear: not cleared ('y' is not yes: type yes in full)"
            await _until(pilot, lambda: source.session.status == status, 5.0, "the answer")
            app.refresh_views()
            await pilot.pause()
            assert "type yes in full" in " ".join(" ".join(screen_rows(app)).split())  # wrapped, not cut

    asyncio.run(run())


def test_an_autopilot_restarted_in_flight_is_a_critical_alert(tmp_path):
    """Armed and flying, the autopilot is killed and started again: it comes back idle and
    disarmed in the air (motor off, gliding down). The GCS reconnects by itself and the alert
    line says it as CRITICAL, on the Flight tab, until acknowledged."""
    with running_stack(tmp_path, sitl_args=("--speedup", "4")) as stack:

        async def run() -> None:
            app = GcsApp(LinkSource(stack.gcs_url))
            async with app.run_test(size=(80, 24)) as pilot:
                session = app.source.session
                m = session.model
                await _until(pilot, lambda: m.mode == "idle", what="the vehicle")
                await pilot.press("o")
                await _answer_prompt(pilot, app, str(example_path("s-path")))
                await _until(pilot, lambda: len(session.items) == 4, what="the opened mission")
                await pilot.press("u")
                await _until(pilot, lambda: session.status == "uploaded 4 items", what="the upload")
                await pilot.press("1", "s")
                await _until(pilot, lambda: m.armed and m.mode == "auto", what="armed, in auto")
                await _until(pilot, lambda: m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR, what="in air")
                assert session.alert() is None or session.alert()[0].severity > CRITICAL
                stack.kill("autopilot")
                stack.start("autopilot", stack.autopilot_command())
                deadline = time.monotonic() + 30.0  # the restart, and its first heartbeat
                while not any("in the air" in x.text for x in m.messages):
                    assert time.monotonic() < deadline, "\n".join(f"{x.t_s:.1f} {x.text}" for x in m.messages)
                    await pilot.pause(0.05)
                app.refresh_views()
                await pilot.pause()
                alert = app.query_one("#alert").content.plain  # the newest CRITICAL (after "lost", if said)
                assert alert.startswith(" CRITICAL ") and "disarmed in the air (was auto, armed)" in alert
                assert any("CRITICAL" in row for row in screen_rows(app))
                assert not m.armed and m.mode == "idle" and math.isfinite(m.alt_rel_m)
                await pilot.press("a")
                await pilot.pause()
                app.refresh_views()
                assert app.query_one("#alert").content.plain == "no alerts"

        asyncio.run(run())


@SIZES
def test_what_the_vehicle_says_reads_right_on_screen(size):
    """Items 1, 3, 5 and 8 as the operator sees them, the vehicle's messages packed by a MAVLink
    peer: an upload in flight says first where the vehicle goes on; RTL shows the way home and
    hold no item; a message the vehicle has not got yet is information, not an alert; with the
    link silent every reading is the last heard."""
    vehicle = mavlink.MAVLink(None, 1, 1)

    def wire(msg):
        return mavlink.MAVLink(None, 0, 0).decode(bytearray(msg.pack(vehicle)))

    def heartbeat(mode: Mode):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        kind, ap = mavlink.MAV_TYPE_PARAFOIL, mavlink.MAV_AUTOPILOT_GENERIC
        return mavlink.MAVLink_heartbeat_message(
            kind, ap, base, custom_mode(mode), mavlink.MAV_STATE_ACTIVE, 3
        )

    _, home = load_mission(example_path("s-path"))
    lat, lon, _ = home.to_global(300.0, 400.0, 0.0)  # 500 m from home, bearing 233° to it
    position = mavlink.MAVLink_global_position_int_message(
        0, round(lat * 1e7), round(lon * 1e7), round((home.alt_m + 150.0) * 1e3), 150_000, 800, 0, 0, 0
    )

    async def run() -> None:
        app = GcsApp(LinkSource(f"udpin:127.0.0.1:{free_udp_port()}"))
        async with app.run_test(size=size) as pilot:
            source = app.source

            def hear(*msgs, ago_s: float = 0.0) -> None:
                with source.lock:
                    for msg in msgs:
                        source.session.handle(wire(msg), source.now() - ago_s)
                app.refresh_views()

            source.submit(lambda s, now: s.open_mission(example_path("s-path"), now))
            hear(heartbeat(Mode.AUTO), mavlink.MAVLink_mission_current_message(2), position)
            await pilot.press("2", "u")  # 1: said before anything is sent
            said = lambda: "the vehicle continues at item 2" in " ".join(" ".join(screen_rows(app)).split())  # noqa: E731
            await _until(pilot, said, 5.0, "the rule, on the Mission tab")
            distance, bearing, _ = source.session.to_home()
            hear(heartbeat(Mode.RTL), position)  # 3: the way home in RTL, no item in hold
            await pilot.press("1")
            await pilot.pause()
            hud = app.query_one("#telemetry").content.plain
            assert f"→ home {distance:.0f} m" in hud and f"home {distance:.0f} m {bearing:03.0f}°" in hud
            assert "→ item" not in hud
            hear(heartbeat(Mode.HOLD), position)
            await pilot.pause()
            assert "→ — (hold)" in app.query_one("#telemetry").content.plain
            await pilot.press("q")  # 10: armed, so quitting asks, and "no" keeps the station
            asked = lambda: any("Type yes to quit:" in r for r in screen_rows(app))  # noqa: E731
            await _until(pilot, asked, 5.0, "the quit question")
            await _answer_prompt(pilot, app, "no")
            await _until(pilot, lambda: source.session.status.startswith("quit: not quit"), 5.0, "kept")
            assert app.is_running
            with source.lock:  # 8: HOME_POSITION asked for before the vehicle has a home
                source.session.requested_messages.append(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
                source.session.acknowledge()
            ack = mavlink.MAVLink_command_ack_message(
                mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_DENIED
            )
            hear(ack)
            await pilot.pause()
            texts = [(m.severity, m.text) for m in source.session.model.messages]
            assert (
                INFO,
                "HOME_POSITION not available yet (DENIED): it comes when the vehicle has it",
            ) in texts
            assert app.query_one("#alert").content.plain == "no alerts"  # information, not an alert
            hear(heartbeat(Mode.HOLD), position, ago_s=10.0)  # 5: nothing heard for 10 s
            with source.lock:
                source.session.model.last_heartbeat_s = source.now() - 10.0
                source.session.model.position_time_s = source.now() - 10.0
            app.refresh_views()
            await pilot.pause()
            assert "(last heard)" in app.query_one("#status").content.plain
            assert "(last heard)" in app.query_one("#telemetry").content.plain
            shown_whole(app, "#status")
            shown_whole(app, "#telemetry")

    asyncio.run(run())
