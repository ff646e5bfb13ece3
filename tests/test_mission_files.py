"""Mission files: .plan and QGC WPL 110 round trips, the example missions, and bad files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppf.experiments.scenarios import REFERENCE_ALT_M, S_PATH_WAYPOINTS, circle, s_path
from ppf.missions.examples import EXAMPLES, example_path, quantise_deg, write_examples
from ppf.missions.formats import (
    MissionFileError,
    dump_plan,
    dump_wpl,
    load_mission,
    load_plan,
    load_wpl,
    save_mission,
)
from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.geometry import Arc, Line
from ppf.missions.model import (
    AMSL_FRAMES,
    MISSION_UNSUPPORTED,
    MISSION_UNSUPPORTED_FRAME,
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
    RELATIVE_FRAMES,
    SUPPORTED_COMMANDS,
    MissionItem,
    mission_to_path,
)

QUANTISATION_M = 0.01  # half a 1e-7° step is ≤ 0.56 cm at 49° N

# --------------------------------------------------------------------------- strategies

finite = st.floats(allow_nan=False, allow_infinity=False)
maybe_nan = st.floats(allow_infinity=False)  # NaN included: the files must carry it
lat_grid = st.integers(-900_000_000, 900_000_000).map(lambda k: k / 1e7)
lon_grid = st.integers(-1_800_000_000, 1_800_000_000).map(lambda k: k / 1e7)


@st.composite
def items(draw: st.DrawFn, nan: bool = True) -> MissionItem:
    free = maybe_nan if nan else finite
    command = draw(st.sampled_from(SUPPORTED_COMMANDS))
    if command == NAV_ARC_WAYPOINT:
        param1 = draw(st.floats(-359.999, 359.999).filter(lambda a: a != 0.0))
    elif command in (NAV_LOITER_TURNS, NAV_LOITER_TIME):
        param1 = draw(st.floats(min_value=1e-6, allow_infinity=False))
    else:
        param1 = draw(free)
    param3 = draw(finite if command in (NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME) else free)
    item = MissionItem(
        command,
        draw(lat_grid),
        draw(lon_grid),
        draw(finite),
        draw(st.sampled_from(AMSL_FRAMES + RELATIVE_FRAMES)),
        param1,
        draw(free),
        param3,
        draw(free),
        draw(st.sampled_from((0, 1))),
    )
    item.validate()
    return item


homes = st.one_of(
    st.none(),
    st.builds(Home, st.integers(-890_000_000, 890_000_000).map(lambda k: k / 1e7), lon_grid, finite).filter(
        lambda h: (h.lat_deg, h.lon_deg, h.alt_m) != (0.0, 0.0, 0.0)
    ),  # (0, 0, 0) means "no home"
)


def key(item: MissionItem) -> tuple:
    """The item's fields with NaN made comparable (NaN != NaN would fail every equality)."""
    values = (item.x, item.y, item.z, item.param1, item.param2, item.param3, item.param4)
    return (item.command, item.frame, item.autocontinue, *("nan" if math.isnan(v) else v for v in values))


# --------------------------------------------------------------------------- round trips


@settings(max_examples=300, deadline=None)
@given(mission=st.lists(items(), max_size=8), home=homes)
def test_plan_round_trip_is_exact(mission: list[MissionItem], home: Home | None) -> None:
    loaded, loaded_home = load_plan(dump_plan(mission, home))
    assert [key(i) for i in loaded] == [key(i) for i in mission]
    assert loaded_home == home


@settings(max_examples=300, deadline=None)
@given(mission=st.lists(items(), max_size=8), home=homes)
def test_wpl_round_trip_is_exact(mission: list[MissionItem], home: Home | None) -> None:
    loaded, loaded_home = load_wpl(dump_wpl(mission, home))
    assert [key(i) for i in loaded] == [key(i) for i in mission]
    assert loaded_home == home


@settings(max_examples=100, deadline=None)
@given(mission=st.lists(items(nan=False), min_size=1, max_size=5), home=homes)
def test_both_formats_read_back_equal_items(mission: list[MissionItem], home: Home | None) -> None:
    assert load_plan(dump_plan(mission, home))[0] == mission
    assert load_wpl(dump_wpl(mission, home))[0] == mission


def test_plan_nan_is_null_and_null_is_nan() -> None:
    item = MissionItem(NAV_WAYPOINT, 49.1, 8.7, 50.0, param4=math.nan)
    doc = json.loads(dump_plan([item], DEFAULT_HOME))
    assert doc["mission"]["items"][0]["params"] == [0.0, 0.0, 0.0, None, 49.1, 8.7, 50.0]
    assert "NaN" not in dump_plan([item], DEFAULT_HOME)
    (loaded,), _ = load_plan(json.dumps(doc))
    assert math.isnan(loaded.param4)


def test_plan_fields_as_qgc_writes_them() -> None:
    doc = json.loads(dump_plan(EXAMPLES["s-path"], DEFAULT_HOME))
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "ppf")
    assert doc["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert doc["rallyPoints"] == {"points": [], "version": 2}
    mission = doc["mission"]
    assert (mission["version"], mission["firmwareType"], mission["vehicleType"]) == (2, 0, 0)
    assert mission["plannedHomePosition"] == [49.1, 8.7, 110.0]
    assert [i["doJumpId"] for i in mission["items"]] == [1, 2, 3, 4]
    first = mission["items"][0]
    assert (first["type"], first["command"], first["frame"], first["autoContinue"]) == (
        "SimpleItem",
        16,
        6,
        True,
    )
    # Relative altitude, so QGC shows 160 m above home and not 160 m AMSL for a frame-6 item.
    assert (first["AltitudeMode"], first["Altitude"], mission["globalPlanAltitudeMode"]) == (1, 160.0, 1)


def test_wpl_home_is_line_zero_and_items_follow() -> None:
    item = MissionItem(NAV_WAYPOINT, 49.2, 8.8, 160.0)
    lines = dump_wpl([item], DEFAULT_HOME).splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1].split("\t") == [
        "0",
        "1",
        "0",
        "16",
        "0.0",
        "0.0",
        "0.0",
        "0.0",
        "49.1",
        "8.7",
        "110.0",
        "1",
    ]
    assert lines[2].split("\t")[:4] == ["1", "0", "6", "16"]
    assert len(lines) == 3
    items_, home = load_wpl("\n".join(lines))
    assert home == DEFAULT_HOME and items_ == [item]


def test_wpl_as_mission_planner_and_mavproxy_write_it() -> None:
    # CRLF, a '#' comment and %f-formatted values (MAVProxy), a home line with command 16.
    text = (
        "QGC WPL 110\r\n"
        "0\t1\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t49.100000\t8.700000\t110.000000\t1\r\n"
        "# first leg\r\n"
        "1\t0\t3\t16\t0.000000\t0.000000\t0.000000\tnan\t49.102698\t8.700000\t160.000000\t1\r\n"
    )
    (item,), home = load_wpl(text)
    assert home == Home(49.1, 8.7, 110.0)
    assert (item.command, item.frame, item.x, item.y, item.z) == (16, 3, 49.102698, 8.7, 160.0)
    assert math.isnan(item.param4)


def test_no_home_is_written_as_zeros_and_read_as_none() -> None:
    item = MissionItem(NAV_WAYPOINT, 49.2, 8.8, 160.0)
    assert load_wpl(dump_wpl([item], None)) == ([item], None)
    assert json.loads(dump_plan([item], None))["mission"]["plannedHomePosition"] == [0.0, 0.0, 0.0]
    assert load_plan(dump_plan([item], None)) == ([item], None)


def test_save_and_load_pick_the_format(tmp_path: Path) -> None:
    mission = EXAMPLES["s-path"]
    for name in ("m.plan", "m.waypoints", "m.txt"):
        save_mission(tmp_path / name, mission, DEFAULT_HOME)
        assert load_mission(tmp_path / name) == (mission, DEFAULT_HOME)
    assert (tmp_path / "m.plan").read_text().startswith("{")
    assert (tmp_path / "m.txt").read_text().startswith("QGC WPL 110\n")
    # Detection is by content: a WPL file named .plan still reads.
    (tmp_path / "wpl.plan").write_text(dump_wpl(mission, DEFAULT_HOME))
    assert load_mission(tmp_path / "wpl.plan") == (mission, DEFAULT_HOME)


# --------------------------------------------------------------------------- the examples


def test_committed_examples_are_what_write_examples_produces(tmp_path: Path) -> None:
    written = write_examples(tmp_path)
    assert sorted(p.name for p in written) == sorted(
        f"{name}{suffix}" for name in EXAMPLES for suffix in (".plan", ".waypoints")
    )
    for path in written:
        name, suffix = path.stem, path.suffix
        committed = example_path(name, suffix)
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} is stale: python -m ppf.missions.examples"
        )


def test_examples_lie_on_the_wire_grid() -> None:
    for mission in EXAMPLES.values():
        for item in mission:
            assert item.x == quantise_deg(item.x) and item.y == quantise_deg(item.y)
            assert (item.frame, item.z) == (6, REFERENCE_ALT_M)


@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
def test_circle_file_is_the_papers_circle(suffix: str) -> None:
    mission, home = load_mission(example_path("circle", suffix))
    assert home == DEFAULT_HOME
    assert [(i.command, i.frame, i.param3) for i in mission] == [(NAV_LOITER_UNLIM, 6, 120.0)]
    (arc,) = mission_to_path(mission, home, start_ne=(0.0, 0.0)).segments
    (paper,) = circle().path.segments
    assert isinstance(arc, Arc) and isinstance(paper, Arc)
    assert math.dist(arc.center_ne, paper.center_ne) <= QUANTISATION_M
    assert math.dist(arc.start_ne, paper.start_ne) <= QUANTISATION_M
    assert math.dist(arc.start_ne, (0.0, 0.0)) <= QUANTISATION_M  # entered from home
    assert arc.radius_m == paper.radius_m == 120.0
    assert arc.clockwise and paper.clockwise and arc.sweep_rad == paper.sweep_rad == math.inf
    assert arc.start_alt_m == arc.end_alt_m == paper.start_alt_m == 160.0


@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
def test_s_path_file_is_the_papers_s_path(suffix: str) -> None:
    mission, home = load_mission(example_path("s-path", suffix))
    assert home == DEFAULT_HOME
    assert [(i.command, i.frame) for i in mission] == [(NAV_WAYPOINT, 6)] * 4
    ours = mission_to_path(mission, home, start_ne=(0.0, 0.0)).segments
    paper = s_path().path.segments
    assert len(ours) == len(paper) == len(S_PATH_WAYPOINTS) - 1
    for a, b in zip(ours, paper, strict=True):
        assert isinstance(a, Line) and isinstance(b, Line)
        assert math.dist(a.start_ne, b.start_ne) <= QUANTISATION_M
        assert math.dist(a.end_ne, b.end_ne) <= QUANTISATION_M
        assert a.start_alt_m == a.end_alt_m == b.start_alt_m == 160.0


def test_example_path_rejects_unknown_names() -> None:
    with pytest.raises(ValueError, match="unknown name"):
        example_path("figure-eight")
    with pytest.raises(ValueError, match="unknown suffix"):
        example_path("circle", ".kml")


# --------------------------------------------------------------------------- bad files


DELETE = object()


def plan_text(**changes: object) -> str:
    """The s-path .plan with keys changed; ``a__b__0`` is ``doc["a"]["b"][0]``, DELETE removes it."""
    doc = json.loads(dump_plan(EXAMPLES["s-path"], DEFAULT_HOME))
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        target = doc
        for p in parents:
            target = target[int(p)] if p.isdigit() else target[p]
        if value is DELETE:
            del target[leaf]
        else:
            target[int(leaf) if leaf.isdigit() else leaf] = value
    return json.dumps(doc)


WPL_GOOD = dump_wpl(EXAMPLES["s-path"], DEFAULT_HOME)
WPL_ITEM1 = WPL_GOOD.splitlines()[2]

BAD_PLANS = {
    "bad json": ('{"fileType": "Plan",', "invalid JSON"),
    "nan literal": ('{"fileType": NaN}', "NaN is not a JSON value"),
    "not an object": ("[1, 2]", "must be a JSON object"),
    "wrong fileType": (plan_text(fileType="Mission"), "fileType"),
    "wrong version": (plan_text(version=2), "version 2 is not supported"),
    "missing mission": (plan_text(mission=DELETE), "mission: missing"),
    "unknown key": (plan_text(extra=1), "extra: unknown key"),
    "complex item": (
        plan_text(mission__items__1={"type": "ComplexItem", "complexItemType": "survey", "version": 4}),
        "ComplexItem (survey) is not supported",
    ),
    "missing field": (plan_text(mission__items__0__frame=DELETE), "mission.items[0].frame: missing"),
    "wrong type": (
        plan_text(mission__items__0__command="16"),
        "mission.items[0].command: must be an integer",
    ),
    "bool command": (plan_text(mission__items__0__command=True), "command: must be an integer"),
    "params not 7": (plan_text(mission__items__0__params=[0, 0, 0]), "params: must be a list of 7"),
    "param string": (
        plan_text(mission__items__2__params__4="49.1"),
        "mission.items[2].params[4]: must be a number",
    ),
    "autoContinue": (plan_text(mission__items__0__autoContinue=1), "autoContinue: must be true or false"),
    "unsupported command": (plan_text(mission__items__3__command=177), "DO_JUMP (177) is not supported"),
    "unsupported frame": (
        plan_text(mission__items__0__frame=1),
        "mission.items[0].frame: frame 1 is not supported",
    ),
    "latitude out of range": (
        plan_text(mission__items__0__params__4=91.0),
        "params[4]: latitude 91.0 is invalid",
    ),
    "null altitude": (plan_text(mission__items__0__params__6=None), "params[6]: altitude nan is invalid"),
    "home": (plan_text(mission__plannedHomePosition=[49.1, 8.7]), "plannedHomePosition: must be [latitude"),
    "geofence": (plan_text(geoFence={"circles": [], "polygons": [{}], "version": 2}), "geoFence.polygons"),
    "rally points": (plan_text(rallyPoints={"points": [[49.1, 8.7, 0]], "version": 2}), "rallyPoints.points"),
}

BAD_WPLS = {
    "bad header": ("QGC WPL\n", "'QGC WPL' is not supported"),
    "other version": ("QGC WPL 120\n" + WPL_ITEM1 + "\n", "'QGC WPL 120' is not supported"),
    "not wpl": ("waypoints\n", "the first line must be 'QGC WPL 110'"),
    "column count": (
        WPL_GOOD + "5\t0\t6\t16\t0\t0\t0\n",
        "line 7 (item 4): expected 12 tab-separated columns, got 7",
    ),
    "non-numeric": (
        WPL_GOOD.replace("49.1026975", "49,1026975", 1),
        "line 4 (item 1): latitude: must be a number",
    ),
    "float frame": (WPL_GOOD.replace("\t0\t6\t16\t", "\t0\t6.5\t16\t", 1), "frame: must be an integer"),
    "underscores": (WPL_GOOD.replace("160.0", "1_60.0", 1), "altitude: must be a number"),
    "unsupported command": (
        WPL_GOOD + "5\t0\t6\t177\t1\t0\t0\t0\t0\t0\t0\t1\n",
        "command: DO_JUMP (177) is not supported",
    ),
    "unsupported frame": (
        WPL_GOOD.replace("\t0\t6\t16\t", "\t0\t2\t16\t", 1),
        "line 3 (item 0): frame: frame 2",
    ),
    "autocontinue": (WPL_GOOD.replace("160.0\t1", "160.0\t2", 1), "autocontinue: must be 0 or 1"),
    "bad home": (WPL_GOOD.replace("49.1\t8.7\t110.0", "95.0\t8.7\t110.0", 1), "line 2: home: home latitude"),
}


def assert_one_line(exc: MissionFileError, *needles: str) -> None:
    message = str(exc)
    assert "\n" not in message and "\r" not in message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"


@pytest.mark.parametrize("case", BAD_PLANS)
def test_bad_plan_files_raise_one_line_errors(case: str) -> None:
    text, needle = BAD_PLANS[case]
    with pytest.raises(MissionFileError) as info:
        load_plan(text, "bad.plan")
    assert_one_line(info.value, "bad.plan", needle)


@pytest.mark.parametrize("case", BAD_WPLS)
def test_bad_wpl_files_raise_one_line_errors(case: str) -> None:
    text, needle = BAD_WPLS[case]
    with pytest.raises(MissionFileError) as info:
        load_wpl(text, "bad.waypoints")
    assert_one_line(info.value, "bad.waypoints", needle)


def test_rejected_items_keep_the_mission_result() -> None:
    with pytest.raises(MissionFileError) as info:
        load_plan(plan_text(mission__items__1__command=177))
    assert (info.value.result, info.value.item, info.value.field) == (
        MISSION_UNSUPPORTED,
        1,
        "mission.items[1].command",
    )
    with pytest.raises(MissionFileError) as info:
        load_wpl(WPL_GOOD.replace("\t0\t6\t16\t", "\t0\t2\t16\t", 1))
    assert (info.value.result, info.value.item, info.value.line) == (MISSION_UNSUPPORTED_FRAME, 0, 3)
    with pytest.raises(MissionFileError) as info:
        load_plan("{")
    assert info.value.result is None


def test_values_quoted_into_a_message_keep_it_one_line() -> None:
    assert_one_line(MissionFileError("got 'a\nb\r'", "x.plan", field="f"), "x.plan: f: got 'a\\nb\\r'")
    with pytest.raises(MissionFileError) as info:
        load_plan(plan_text(fileType="Plan\nB"), "x.plan")
    assert_one_line(info.value, "x.plan", "fileType", "Plan\\nB")


def test_unreadable_empty_and_unknown_files(tmp_path: Path) -> None:
    cases = {
        tmp_path / "missing.plan": "cannot read",
        tmp_path: "cannot read",  # a directory
        tmp_path / "empty.plan": "the file is empty",
        tmp_path / "blank.waypoints": "the file is empty",
        tmp_path / "route.kml": "not a QGroundControl .plan (JSON) or QGC WPL 110 file",
        tmp_path / "latin1.plan": "not UTF-8",
    }
    (tmp_path / "empty.plan").write_text("")
    (tmp_path / "blank.waypoints").write_text("\n  \n")
    (tmp_path / "route.kml").write_text("<kml/>\n")
    (tmp_path / "latin1.plan").write_bytes(b'{"groundStation": "M\xfcnchen"}')
    for path, needle in cases.items():
        with pytest.raises(MissionFileError) as info:
            load_mission(path)
        assert_one_line(info.value, str(path), needle)


def test_writers_refuse_what_would_not_read_back(tmp_path: Path) -> None:
    good = MissionItem(NAV_WAYPOINT, 49.1, 8.7, 160.0)
    cases = [
        ([good, MissionItem(177, 49.1, 8.7, 160.0)], "item 1: command: DO_JUMP (177) is not supported"),
        ([MissionItem(NAV_WAYPOINT, 49.1, 8.7, 160.0, autocontinue=2)], "autocontinue: must be 0 or 1"),
    ]
    for mission, needle in cases:
        for dump in (dump_plan, dump_wpl):
            with pytest.raises(MissionFileError) as info:
                dump(mission, DEFAULT_HOME)
            assert_one_line(info.value, needle)
    with pytest.raises(MissionFileError) as info:
        dump_plan([MissionItem(NAV_WAYPOINT, 49.1, 8.7, 160.0, param2=math.inf)], None)
    assert_one_line(info.value, "params[1]: inf cannot be written")
    with pytest.raises(MissionFileError) as info:
        save_mission(tmp_path / "m.kml", [good], None)
    assert_one_line(info.value, "m.kml", "unknown mission file suffix '.kml'")
    with pytest.raises(MissionFileError) as info:
        save_mission(tmp_path / "m.plan", [MissionItem(177, 49.1, 8.7, 160.0)], None)
    assert_one_line(info.value, "m.plan: item 0: command")
    assert not (tmp_path / "m.plan").exists()
