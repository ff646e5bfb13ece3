"""Path geometry, the WGS84 frame and mission conversion."""

from __future__ import annotations

import itertools
import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf.autopilot.guidance import Guidance
from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.geometry import Arc, Line, Path, arc_through, circle_entry, wrap_pi
from ppf.missions.model import (
    NAV_ARC_WAYPOINT,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
    MissionError,
    MissionItem,
    mission_path,
    mission_to_path,
)

coord = st.floats(-2000.0, 2000.0)
angle = st.floats(-math.pi, math.pi)


@settings(max_examples=200, deadline=None)
@given(n0=coord, e0=coord, heading=angle, length=st.floats(10.0, 1000.0), s=st.floats(0.0, 1.0),
       offset=st.floats(-100.0, 100.0))  # fmt: skip
def test_line_cross_track_sign_and_magnitude(n0, e0, heading, length, s, offset):
    end = (n0 + length * math.cos(heading), e0 + length * math.sin(heading))
    line = Line((n0, e0), end, 100.0, 100.0)
    # A point `offset` metres to the LEFT of the path (left = heading − 90°).
    pn = n0 + s * length * math.cos(heading) + offset * math.cos(heading - math.pi / 2)
    pe = e0 + s * length * math.sin(heading) + offset * math.sin(heading - math.pi / 2)
    pr = line.project(pn, pe)
    assert pr.cross_track_m == pytest.approx(offset, abs=1e-6)
    assert pr.along_m == pytest.approx(s * length, abs=1e-6)
    assert abs(wrap_pi(pr.course_rad - heading)) < 1e-9
    # The guidance turns toward the path: left of it means a course command to the right.
    psi_d = wrap_pi(pr.course_rad + math.atan(pr.cross_track_m / 20.0))
    assert math.copysign(1.0, wrap_pi(psi_d - heading)) == math.copysign(1.0, offset) or abs(offset) < 1e-9


@settings(max_examples=200, deadline=None)
@given(radius=st.floats(20.0, 500.0), bearing=angle, dr=st.floats(-15.0, 15.0), cw=st.booleans())
def test_arc_cross_track_sign_and_course(radius, bearing, dr, cw):
    arc = Arc((50.0, -30.0), radius, 0.0, math.inf if cw else -math.inf, 160.0, 160.0)
    p = (50.0 + (radius + dr) * math.cos(bearing), -30.0 + (radius + dr) * math.sin(bearing))
    pr = arc.project(*p)
    # Clockwise: the centre is on the right, outside is left (positive); counter-clockwise mirrors.
    assert pr.cross_track_m == pytest.approx(dr if cw else -dr, abs=1e-6)
    tangent = bearing + (math.pi / 2 if cw else -math.pi / 2)
    assert abs(wrap_pi(pr.course_rad - tangent)) < 1e-9
    assert pr.curvature_per_m == pytest.approx((1 if cw else -1) / radius)


@given(a=st.floats(-100.0, 100.0))
def test_wrap_pi_range(a):
    w = wrap_pi(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(
        math.sin(w), math.sin(a), abs_tol=1e-9
    )


def test_arc_waypoint_geometry():
    quarter = arc_through((0.0, 0.0), (100.0, 100.0), math.radians(90.0), 100.0, 120.0)
    assert quarter.radius_m == pytest.approx(100.0)
    assert quarter.center_ne[0] == pytest.approx(0.0, abs=1e-9) and quarter.center_ne[1] == pytest.approx(
        100.0
    )
    assert quarter.end_ne[0] == pytest.approx(100.0) and quarter.end_ne[1] == pytest.approx(100.0)
    ccw = arc_through((0.0, 0.0), (100.0, -100.0), math.radians(-90.0), 100.0, 100.0)
    assert ccw.center_ne[1] == pytest.approx(-100.0)
    with pytest.raises(ValueError):
        arc_through((0.0, 0.0), (0.0, 0.0), 1.0, 0.0, 0.0)


def test_segment_switching_on_the_s_path():
    path = Path((Line((0, 0), (300, 0), 160, 160), Line((300, 0), (300, 300), 160, 160),
                 Line((300, 300), (600, 300), 160, 160)))  # fmt: skip
    g = Guidance(path, 20.0)
    assert g.step(299.0, 0.0, 8.0, 0.0).segment == 0
    out = g.step(300.5, 0.0, 8.0, 0.0)
    assert out.switched and out.segment == 1 and out.cross_track_m == pytest.approx(0.5)
    assert out.path_course_rad == pytest.approx(math.pi / 2)
    out = g.step(700.0, 300.0, 8.0, 0.0)
    assert out.segment == 2 and out.finished


def test_loiter_counts_turns_without_switching():
    circle = circle_entry((0.0, 120.0), 120.0, True, 160.0, from_ne=(0.0, 0.0))
    g = Guidance(Path((circle,)), 20.0)
    along = []
    for k in range(400):  # three laps, clockwise
        b = -math.pi / 2 + k * 3 * 2 * math.pi / 400  # from the start point (0, 0), west of centre
        along.append(g.step(120.0 * math.cos(b), 120.0 + 120.0 * math.sin(b), 0.0, 8.0).along_m)
    assert all(b > a for a, b in itertools.pairwise(along))
    assert along[-1] == pytest.approx(3 * 2 * math.pi * 120.0 * 399 / 400, rel=1e-6)


@given(n=st.floats(-5000, 5000), e=st.floats(-5000, 5000), d=st.floats(-500, 100))
def test_wgs84_local_round_trip(n, e, d):
    lat, lon, alt = DEFAULT_HOME.to_global(n, e, d)
    back = DEFAULT_HOME.to_local(lat, lon, alt)
    assert back == pytest.approx((n, e, d), abs=1e-6)


def test_local_frame_scale():
    home = Home(0.0, 0.0, 0.0)
    n, e, _ = home.to_local(1.0, 1.0, 0.0)
    assert n == pytest.approx(110574.4, rel=1e-5) and e == pytest.approx(111319.5, rel=1e-5)


def _item(cmd, n, e, alt=160.0, **kw):
    lat, lon, _ = DEFAULT_HOME.to_global(n, e, 0.0)
    return MissionItem(cmd, lat, lon, alt, **kw)


def test_mission_to_path_lines_circles_arcs():
    legs = [_item(NAV_WAYPOINT, 300, 0), _item(NAV_WAYPOINT, 300, 300), _item(NAV_WAYPOINT, 600, 300)]
    s_path = mission_to_path(legs, DEFAULT_HOME)
    assert len(s_path) == 3 and s_path.segments[1].start_ne == pytest.approx((300, 0), abs=1e-6)
    circle = mission_to_path([_item(NAV_LOITER_UNLIM, 0, 120, param3=120.0)], DEFAULT_HOME)
    assert len(circle) == 1 and isinstance(circle.segments[0], Arc) and circle.segments[0].clockwise
    arc = mission_to_path(
        [_item(NAV_WAYPOINT, 100, 0), _item(NAV_ARC_WAYPOINT, 200, 100, param1=90.0)], DEFAULT_HOME
    )
    assert isinstance(arc.segments[1], Arc) and arc.segments[1].radius_m == pytest.approx(100.0, rel=1e-6)


@pytest.mark.parametrize(
    ("item", "result"),
    [
        (MissionItem(177, 49.1, 8.7, 100.0), 3),  # DO_JUMP: unsupported command
        (MissionItem(16, 49.1, 8.7, 100.0, frame=1), 2),  # local frame: unsupported
        (MissionItem(16, 95.0, 8.7, 100.0), 10),  # MAV_MISSION_INVALID_PARAM5_X
        (MissionItem(36, 49.101, 8.7, 100.0, param1=0.0), 6),  # MAV_MISSION_INVALID_PARAM1
        (MissionItem(16, 49.1, 8.7, math.nan), 12),  # MAV_MISSION_INVALID_PARAM7
    ],
)
def test_bad_items_are_rejected_with_the_mission_result(item, result):
    with pytest.raises(MissionError) as info:
        mission_to_path([item], DEFAULT_HOME)
    assert info.value.result == result


def test_zero_length_leg_is_skipped_but_an_empty_path_is_an_error():
    with pytest.raises(MissionError, match="no leg"):
        mission_to_path([_item(NAV_WAYPOINT, 0, 0)], DEFAULT_HOME)


def test_ardupilot_home_at_item_0_is_kept_but_not_flown():
    """MAVProxy uploads a WPL file's home line as item 0 (ArduPilot's convention)."""
    from ppf.missions.model import mission_path

    home_item = MissionItem(
        NAV_WAYPOINT, DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_m, frame=0
    )
    legs = [_item(NAV_WAYPOINT, 300, 0), _item(NAV_WAYPOINT, 300, 300)]
    path, owners = mission_path([home_item, *legs], DEFAULT_HOME)
    assert len(path) == 2 and owners == (1, 2)
    assert path.segments[0].start_alt_m == pytest.approx(160.0)  # not 0 m: the placeholder is skipped
    # A real first waypoint over home, at flying height, is flown (here: a zero-length start leg).
    over_home = MissionItem(NAV_WAYPOINT, DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, 160.0)
    assert mission_path([over_home, *legs], DEFAULT_HOME, start_ne=(-50.0, 0.0))[1] == (0, 1, 2)


def test_a_mission_below_home_too_high_or_with_a_loiter_too_tight_is_refused():
    """The vehicle refuses what it cannot fly with the MAV_MISSION_RESULT naming the field, as
    for a bad latitude; a WPL home placeholder at 0 m and MAVLink's radius 0 still pass."""
    from ppf.missions.model import MISSION_INVALID_PARAM3, MISSION_INVALID_PARAM7

    here = (DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg)
    north = (DEFAULT_HOME.lat_deg + 0.003, DEFAULT_HOME.lon_deg)
    cases = [
        (MissionItem(NAV_WAYPOINT, *north, -50.0), MISSION_INVALID_PARAM7, "50 m below home"),
        (MissionItem(NAV_WAYPOINT, *north, 1e6), MISSION_INVALID_PARAM7, "above home (at most 10000)"),
        (MissionItem(NAV_LOITER_UNLIM, *north, 100.0, param3=-5.0), MISSION_INVALID_PARAM3, "under the 20 m"),
    ]
    for item, result, text in cases:
        with pytest.raises(MissionError, match=re.escape(text)) as err:
            mission_path([item], DEFAULT_HOME)
        assert err.value.result == result and err.value.seq == 0
    placeholder = MissionItem(NAV_WAYPOINT, *here, 0.0)
    path, owners = mission_path([placeholder, MissionItem(NAV_LOITER_UNLIM, *north, 100.0)], DEFAULT_HOME)
    assert owners[-1] == 1 and path.segments[-1].radius_m == 60.0  # radius 0: the default
