"""The Flight tab's map: the vehicle's heading arrow and home's H (shapes, not only colours), the
circle the vehicle holds and its way home in RTL as the vehicle reports them (the real
autopilot object and the session, every message packed by one side and decoded by the other),
a readable scale, and the trail cleared by its key in the running app (Textual's pilot against
the real stack, at 80 × 24 and 120 × 40)."""

from __future__ import annotations

import asyncio
import math

from fullstack import running_stack
from test_gcs import VEHICLE, _exchange, _wire
from test_gcs_app import _until

from ppf.autopilot.compiled import CompiledFlightComputer
from ppf.autopilot.core import Autopilot
from ppf.autopilot.flight import FlightComputer, Measurement, hold_path
from ppf.gcs.app import GcsApp
from ppf.gcs.canvas import BrailleCanvas
from ppf.gcs.session import GcsSession
from ppf.gcs.sources import LinkSource
from ppf.gcs.widgets.track import (
    ARROWS,
    HOME_GLYPH,
    LAYER_OWN,
    LAYER_VEHICLE,
    TRACK_STYLES,
    arrow,
    draw_track,
    own_path,
    render_track,
)
from ppf.missions.geo import DEFAULT_HOME
from ppf.protocol.modes import Mode
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.vehicle import SitlVehicle

WALL_US = 1_700_000_000_000_000


def _cell_ne(canvas: BrailleCanvas, col: int, row: int) -> tuple[float, float]:
    """The world point at the middle of a cell (the inverse of ``to_dot``)."""
    x, y = 2 * col + 1.0, 4 * row + 2.0
    return (
        canvas.origin_ne[0] - (y - canvas.height / 2) / canvas.scale,
        canvas.origin_ne[1] + (x - canvas.width / 2) / canvas.scale,
    )


def _flying(start_ne: tuple[float, float] = (0.0, 0.0)) -> tuple[Autopilot, GcsSession, SitlVehicle]:
    """An armed vehicle in the air (the SITL's paper start: 230 m up, 8 m/s north, here from
    ``start_ne`` metres about home) and a session that has heard it."""
    ap, session = Autopilot(), GcsSession()
    x0 = (*start_ne, *PAPER_INITIAL_STATE[2:])
    vehicle = SitlVehicle(default_params(), x0, DEFAULT_HOME)
    for m in vehicle.bundle():
        ap.on_vehicle(_wire(m, vehicle.mav))
    session.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 0.0)
    _exchange(session, ap, session.arm(0.0))
    assert ap.gcs.armed
    return ap, session, vehicle


def _streams(ap: Autopilot, session: GcsSession, now_s: float) -> None:
    """Every stream the vehicle sends at ``now_s`` to the session, and the session's replies
    (the HOLD_RADIUS it asks for) to the vehicle and back."""
    for m in ap.gcs.streams(now_s, WALL_US):
        session.handle(_wire(m, VEHICLE), now_s)
    _exchange(session, ap, session.poll(now_s), now_s)


def test_the_arrow_points_the_heading():
    headings = (0, 22.4, 22.6, 90, 180, 270, 337.4, 337.6, 359.9, -90)
    assert "".join(arrow(h) for h in headings) == "↑↑↗→↓←↖↑↑←"  # to the nearest 45°
    assert arrow(math.nan) not in ARROWS  # no heading yet: a dot, not an arrow pointing north


def test_glyphs_win_over_labels_and_the_scale_is_a_readable_figure():
    canvas = BrailleCanvas(40, 12)
    assert canvas.fit([(5.0, 5.0)], min_span_m=100.0)  # a lone point: 100 m across, not 1 mm
    canvas.round_scale()
    assert canvas.metres_per_column == 5.0  # 100 m over 90 % of 48 dots is 4.63 m a column: 5
    canvas.fit([(0.0, 0.0), (0.0, 730.0)])  # 730 m over 72 dots: 20.3 m a column
    canvas.round_scale()
    assert canvas.metres_per_column == 25.0
    canvas.fit([(0.0, 0.0), (0.0, 730.0)])
    canvas.round_scale(slack=0.05)  # 5 % into the margin: 19.3 m a column
    assert canvas.metres_per_column == 20.0
    assert max(canvas.to_dot(0.0, e)[0] for e in (0.0, 730.0)) < canvas.width  # still inside
    canvas.glyph(0.0, 0.0, HOME_GLYPH, 5)
    col, row = (v // k for v, k in zip(canvas.to_dot(0.0, 0.0), (2, 4), strict=True))
    canvas.label(0.0, -canvas.metres_per_column, "3", 1, yield_to=5)  # a number drawn later, there
    canvas.polyline([(0.0, 0.0), (0.0, 730.0)], 1)
    line = canvas.render({}).plain.split("\n")[row]
    assert line[col] == "H" and line[col + 1] != " "  # H over the number and the line
    assert BrailleCanvas(10, 4).fit([]) is False


def test_nothing_to_draw_says_so_and_a_lone_vehicle_has_a_scale():
    session = GcsSession()
    assert render_track(session, 40, 12) == (render_track(session, 40, 12)[0], "track")
    assert "no position" in render_track(session, 40, 12)[0].plain
    ap, session, _ = _flying()
    _streams(ap, session, 0.0)
    text, title = render_track(session, 40, 12)
    assert title == "N ↑ · 5 m/column"  # the vehicle next to home: the least span, not "0 m"
    assert arrow(session.model.heading_deg) in text.plain  # at home, over its H
    session.model.trail.append((150.0, 80.0))  # flown away: home's H shows, the arrow with it
    text, title = render_track(session, 40, 12)
    # 150 m north over 90 % of 48 dots: 6.9 m a column, 6.6 with the slack, shown as 8
    assert title == "N ↑ · 8 m/column" and HOME_GLYPH in text.plain
    assert text.plain.count(arrow(session.model.heading_deg)) == 1


def test_the_hold_circle_is_the_vehicles():
    """Hold: the vehicle reports its circle's centre (POSITION_TARGET_GLOBAL_INT), the session
    asks its radius (HOLD_RADIUS); the map draws that circle, where the vehicle flies it."""
    ap, session, _ = _flying()
    _exchange(session, ap, session.pause(0.0))
    assert ap.mode is Mode.HOLD
    _streams(ap, session, 0.0)
    _streams(ap, session, 1.0)  # the heartbeat says hold, the session asks HOLD_RADIUS
    m, loiter = session.model, ap.fc.own_loiter()
    assert m.mode == "hold" and m.params["HOLD_RADIUS"].value == loiter.radius_m == 60.0
    n, e, _ = m.home.to_local(*m.loiter_centre, m.home.alt_m)
    # 1e-7° on the wire is 1.1 cm north, 0.8 cm east here: within 2 cm.
    assert math.hypot(n - loiter.center_ne[0], e - loiter.center_ne[1]) < 0.02
    circle, line = own_path(session)
    assert line == [] and len(circle) > 50
    assert all(abs(math.hypot(p[0] - n, p[1] - e) - 60.0) < 1e-9 for p in circle)
    canvas = draw_track(session, 60, 20)
    own = [cell for cell, (_, layer) in canvas.cells.items() if layer == LAYER_OWN]
    per_column = canvas.metres_per_column
    for col, row in own:  # each drawn cell is on the circle, to within a cell (4 dots tall)
        cn, ce = _cell_ne(canvas, col, row)
        assert abs(math.hypot(cn - n, ce - e) - 60.0) < 1.5 * per_column, (col, row)
    quadrants = {(_cell_ne(canvas, c, r)[0] > n, _cell_ne(canvas, c, r)[1] > e) for c, r in own}
    assert len(quadrants) == 4 and len(own) > 20
    here = m.position_ne_m
    col, row = (v // k for v, k in zip(canvas.to_dot(*here), (2, 4), strict=True))
    assert canvas.labels[(col, row)][:2] == (arrow(m.heading_deg), LAYER_VEHICLE)
    # Another mode forgets the circle: a new hold's comes with its own target.
    _exchange(session, ap, session.return_to_launch(2.0), 2.0)
    session.model.handle(_wire(ap.gcs.heartbeat(), VEHICLE), 2.0)
    assert session.model.mode == "rtl" and session.model.loiter_centre is None


def test_rtl_draws_the_way_to_the_circle_about_home():
    ap, session, _ = _flying(start_ne=(300.0, -400.0))
    _exchange(session, ap, session.return_to_launch(0.0))
    assert ap.mode is Mode.RTL
    for msg in ap.gcs.streams(0.0, WALL_US):
        session.handle(_wire(msg, VEHICLE), 0.0)
    m = session.model
    n, e, _ = m.home.to_local(*m.loiter_centre, m.home.alt_m)
    assert m.mode == "rtl" and math.hypot(n, e) < 0.02  # about home (to the wire's 1e-7°)
    circle, line = own_path(session)  # before its radius comes: straight to the centre
    assert circle == [] and line[0] == m.position_ne_m and math.hypot(*line[1]) < 0.02
    assert abs(math.hypot(*m.position_ne_m) - 500.0) < 1.0  # 500 m out (a tick of flight since)
    _streams(ap, session, 1.0)  # the session asks HOLD_RADIUS
    circle, line = own_path(session)
    here, entry = line
    assert here == m.position_ne_m and abs(math.hypot(*entry) - 60.0) < 0.05
    # The nearest point of the circle: on the line from home through the vehicle.
    cross = here[0] * entry[1] - here[1] * entry[0]
    assert abs(cross) / math.hypot(*here) < 0.05 and here[0] * entry[0] + here[1] * entry[1] > 0
    assert all(abs(math.hypot(*p) - 60.0) < 0.05 for p in circle)


def test_the_compiled_flight_computer_reports_the_references_hold_circle():
    measurement = Measurement(10.0, (100.0, -50.0, -300.0), (6.0, 5.0, 1.0), (0.0, 0.0, 0.7))
    expected = hold_path(measurement.position_ned_m, measurement.velocity_ned_m_s, 60.0, 300.0).segments[0]
    for fc in (FlightComputer(), CompiledFlightComputer()):
        assert fc.own_loiter() is None  # idle: no circle
        fc.set_mode(Mode.HOLD, measurement)
        assert fc.own_loiter() == expected, type(fc).__name__
        fc.set_mode(Mode.RTL, measurement)
        assert fc.own_loiter().center_ne == (0.0, 0.0)


def _own_cells(track) -> int:
    """How many of the map's cells show the hold circle or the way home (their colour)."""
    text = track.content
    return sum(s.end - s.start for s in text.spans if str(s.style) == TRACK_STYLES[LAYER_OWN])


async def _clear_trail(pilot, app: GcsApp) -> None:
    """``k``: the trail goes but where the vehicle is; the vehicle stays drawn."""
    model, track = app.source.session.model, app.query_one("#track")
    first = model.trail[0]
    assert len(model.trail) > 20
    await pilot.press("k")
    # At 10 positions a second, a few come between the key and this line: not the old trail.
    assert len(model.trail) < 10 and model.trail[0] != first
    await pilot.pause(0.3)  # a redraw (5 Hz)
    assert any(a in track.content.plain for a in ARROWS)


def test_the_map_shows_heading_hold_circle_rtl_and_a_cleared_trail(tmp_path):
    """The running app against the real stack at 80 × 24 and then 120 × 40: the vehicle's arrow
    and home's H; the hold circle once the vehicle holds; in RTL the way home and the circle
    there; ``k`` clears the trail but the vehicle's mark."""
    with running_stack(tmp_path, sitl_args=("--speedup", "4")) as stack:
        url = f"udpin:127.0.0.1:{stack.gcs_port}"

        async def hold() -> None:
            app = GcsApp(LinkSource(url))
            async with app.run_test(size=(80, 24)) as pilot:
                session, track = app.source.session, app.query_one("#track")
                model = session.model
                await _until(pilot, lambda: len(model.trail) > 20, what="a trail")
                app.source.submit(lambda s, now: s.arm(now))
                await _until(pilot, lambda: model.armed, what="armed")
                await pilot.press("p")
                await _until(pilot, lambda: model.mode == "hold", what="hold")
                await _until(pilot, lambda: own_path(session)[0] != [], what="the hold circle")
                await pilot.pause(0.3)  # a redraw (5 Hz)
                assert _own_cells(track) > 10, track.content.plain  # a circle of 60 m, not a dot
                assert any(a in track.content.plain for a in ARROWS) and HOME_GLYPH in track.content.plain
                assert track.border_title.endswith(" m/column") and " 0 m/column" not in track.border_title
                await _clear_trail(pilot, app)

        async def rtl() -> None:
            app = GcsApp(LinkSource(url))
            async with app.run_test(size=(120, 40)) as pilot:
                session, track = app.source.session, app.query_one("#track")
                model = session.model
                await _until(pilot, lambda: model.mode == "hold" and len(model.trail) > 20, what="hold")
                await pilot.press("h")
                await _until(pilot, lambda: model.mode == "rtl", what="rtl")
                await _until(pilot, lambda: len(own_path(session)[1]) == 2, what="the way home")
                await _until(pilot, lambda: own_path(session)[0] != [], what="the circle at home")
                await pilot.pause(0.3)
                assert _own_cells(track) > 10, track.content.plain
                assert any(a in track.content.plain for a in ARROWS)
                await _clear_trail(pilot, app)

        asyncio.run(hold())
        asyncio.run(rtl())
