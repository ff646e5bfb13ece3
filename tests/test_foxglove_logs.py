"""The logs as Foxglove opens them: Unix-epoch log times, a schema on every channel, the
autopilot's STATUSTEXT as foxglove.Log, its mission as foxglove.GeoJSON.

One real stack (``ppf sitl`` + ``ppf autopilot`` over UDP) flies for a few sim seconds with a
mission uploaded, cleared and replaced, then the autopilot is restarted on the same state
directory with a log of its own; the files are read with the standard ``mcap`` reader, CRCs
checked. The rest are the writer's and the GeoJSON's own cases, in-process.
"""

from __future__ import annotations

import io
import json
import math
import time
from pathlib import Path

import pytest
from fullstack import CIRCLE, S_PATH, TARGET, is_, running_stack
from mcap.reader import make_reader

from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.geojson import mission_geojson
from ppf.missions.model import (
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TURNS,
    NAV_WAYPOINT,
    MissionItem,
)
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import SYSID
from ppf.protocol.modes import Mode
from ppf.telemetry import LogFile, TelemetryLog, read_log
from ppf.telemetry.schemas import LOG_LEVELS, foxglove_level

DAY_S = 86_400.0
# What Foxglove's JSON-schema reader accepts (its parseJsonSchema): an object with properties;
# fields of one type each, arrays of one item type, oneOf only of numeric constants.
_SCALARS = {"boolean", "string", "number", "integer"}


def foxglove_reads(schema: dict, where: str = "schema") -> None:
    """Fails unless Foxglove's JSON-schema reader would take ``schema`` (an object's)."""
    assert schema.get("type") == "object" and isinstance(schema.get("properties"), dict), where
    for name, field in schema["properties"].items():
        at = f"{where}.{name}"
        if "oneOf" in field:
            assert all(isinstance(alt.get("const"), int) for alt in field["oneOf"]), at
        elif field.get("type") == "object":
            foxglove_reads(field, at)
        elif field.get("type") == "array":
            items = field["items"]
            if items.get("type") == "object":
                foxglove_reads(items, at)
            else:
                assert items.get("type") in _SCALARS, at
        else:
            assert field.get("type") in _SCALARS, at


def standard_read(path: Path) -> tuple[dict, list]:
    """(the ppf metadata, every (schema, channel, message)) as python-mcap reads the file, CRCs
    checked; and that every channel has a schema the summary holds."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.channels
        for channel in summary.channels.values():
            assert channel.schema_id != 0 and channel.schema_id in summary.schemas, channel.topic
        for schema in summary.schemas.values():
            if schema.encoding == "jsonschema":
                foxglove_reads(json.loads(schema.data), schema.name)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}["ppf"]
        return metadata, list(reader.iter_messages(log_time_order=False))


def of_schema(messages: list, name: str) -> list[tuple[object, dict]]:
    """(message, its JSON) of every message on a channel of schema ``name``."""
    return [(m, json.loads(m.data)) for s, _, m in messages if s.name == name]


def geojson_points(collection: dict) -> list[list[float]]:
    return [f["geometry"]["coordinates"] for f in collection["features"] if f["geometry"]["type"] == "Point"]


def item_points(items) -> list[list[float]]:
    return [[item.y, item.x] for item in items]  # GeoJSON: longitude first


def distance_m(home: Home, a: list[float], b: list[float]) -> float:
    na, ea, _ = home.to_local(a[1], a[0], home.alt_m)
    nb, eb, _ = home.to_local(b[1], b[0], home.alt_m)
    return math.hypot(na - nb, ea - eb)


def test_a_flight_s_logs_open_in_foxglove_with_epoch_times_schemas_texts_and_the_mission(tmp_path):
    second_log = tmp_path / "restarted.mcap"
    opened_ns = time.time_ns()
    with running_stack(tmp_path, ("--speedup", "0"), ("--wait-for-auto",)) as stack, stack.client() as gcs:
        gcs.connect()
        gcs.until(lambda: gcs.position_seen, 30.0, "the vehicle's first position")
        gcs.upload(S_PATH)
        gcs.link.send([mavlink.MAVLink_mission_clear_all_message(*TARGET, 0)])
        assert gcs.wait_for(is_("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
        gcs.upload(CIRCLE)
        gcs.set_mode(Mode.AUTO)
        gcs.wait_sim_time(3.0)  # a few seconds flown
        epoch = stack.log_epoch_ns
        stack.stop("autopilot")  # SIGTERM: its log is closed
        stack.start("autopilot", stack.autopilot_command("--log", str(second_log)))
        gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == SYSID, 30.0)

    # Log time is Unix time: the flight's start (the same for both processes) plus sim time.
    meta, messages = standard_read(stack.autopilot_log)
    sitl_meta, sitl_messages = standard_read(stack.sitl_log)
    assert int(meta["start_epoch_ns"]) == int(sitl_meta["start_epoch_ns"]) == epoch
    assert abs(epoch - opened_ns) / 1e9 < DAY_S  # the stack's own start: within seconds, surely a day
    for log_messages in (messages, sitl_messages):
        first = min(m.log_time for _, _, m in log_messages)
        assert abs(first / 1e9 - time.time()) < DAY_S and first >= epoch
        assert all(m.log_time == m.publish_time for _, _, m in log_messages)
    # The readers give sim time back: the SITL's last truth tick is a few seconds of flight.
    truth = LogFile(stack.sitl_log).columns(topics.SITL_TRUTH, ("t_s",))
    assert truth.t_s[-1] >= 3.0 and truth.t_s[-1] == pytest.approx(truth["t_s"][-1])

    # STATUSTEXT, each also a foxglove.Log: its text, its level from the severity, the log time.
    statustexts = {
        r.decoded["text"]: r.decoded["severity"]
        for r in read_log(stack.autopilot_log, ["/mavlink/gcs/out/STATUSTEXT"]).records
    }
    lines = of_schema(messages, "foxglove.Log")
    assert lines and {c.topic for s, c, _ in messages if s.name == "foxglove.Log"} == {topics.AUTOPILOT_LOG}
    for message, line in lines:
        assert line["name"] == "ppf autopilot" and line["level"] in range(len(LOG_LEVELS))
        assert line["timestamp"] == {"sec": message.log_time // 10**9, "nsec": message.log_time % 10**9}
        if line["message"] in statustexts:
            assert line["level"] == foxglove_level(statustexts[line["message"]])
    said = {line["message"] for _, line in lines} & set(statustexts)
    assert {f"mission accepted: {len(S_PATH)} items", "mission accepted: 1 item"} <= said

    # The mission as GeoJSON: none at start, the S path, cleared, the circle.
    missions = [json.loads(record["geojson"]) for _, record in of_schema(messages, "foxglove.GeoJSON")]
    shown = [geojson_points(c) for c in missions]
    distinct = [p for k, p in enumerate(shown) if k == 0 or p != shown[k - 1]]
    assert distinct == [[], item_points(S_PATH), [], item_points(CIRCLE)]
    s_path = missions[shown.index(item_points(S_PATH))]
    points = [f for f in s_path["features"] if f["geometry"]["type"] == "Point"]
    assert [(p["properties"]["seq"], p["properties"]["command"]) for p in points] == [
        (k, "MAV_CMD_NAV_WAYPOINT") for k in range(len(S_PATH))
    ]
    assert [p["properties"]["altitude_m"] for p in points] == [item.z for item in S_PATH]
    legs = [f for f in s_path["features"] if f["geometry"]["type"] == "LineString"]
    # Each leg from one item to the next (the first item's leg starts where the vehicle is: not
    # drawn); the points went through the home's local frame and back: 1e-9° is ~0.1 mm.
    assert [leg["properties"]["seq"] for leg in legs] == list(range(1, len(S_PATH)))
    for leg in legs:
        seq = leg["properties"]["seq"]
        ends = leg["geometry"]["coordinates"]
        expected = item_points(S_PATH[seq - 1 : seq + 1])
        assert len(ends) == 2 and all(
            math.isclose(a, b, abs_tol=1e-9)
            for p, q in zip(ends, expected, strict=True)
            for a, b in zip(p, q, strict=True)
        )
    circle = missions[-1]
    (loiter,) = [f for f in circle["features"] if f["geometry"]["type"] == "LineString"]
    centre = item_points(CIRCLE)[0]
    # A full circle of the loiter's radius (1 mm: the local frame's round trip is far finer).
    ring = loiter["geometry"]["coordinates"]
    assert len(ring) >= 72 and all(
        abs(distance_m(DEFAULT_HOME, p, centre) - abs(CIRCLE[0].param3)) < 1e-3 for p in ring
    )

    # Restarted on the same state directory: the stored mission, logged at its start.
    _, restarted = standard_read(second_log)
    first_mission = json.loads(of_schema(restarted, "foxglove.GeoJSON")[0][1]["geojson"])
    assert geojson_points(first_mission) == item_points(CIRCLE)

    # The SITL's events are foxglove.Log lines too.
    sitl_lines = [line for _, line in of_schema(sitl_messages, "foxglove.Log")]
    assert any(line["message"].startswith("autopilot: sysid") for line in sitl_lines)
    assert {line["name"] for line in sitl_lines} == {"ppf sitl"}


# ---- the writer's records, in-process ---------------------------------------------------------------


def test_text_and_geojson_are_foxglove_s_types_and_refuse_what_they_are_not():
    buf = io.BytesIO()
    before = time.time_ns()
    with TelemetryLog(buf, source="ppf test") as log:
        after = time.time_ns()
        assert before <= log.start_epoch_ns <= after  # by default: when the log opened
        log.text("/log", 5, "over the fence", foxglove_level(mavlink.MAV_SEVERITY_WARNING))
        log.text("/log", 6, "from elsewhere", name="other")
        log.geojson("/shapes", 7, {"type": "FeatureCollection", "features": []})
        for bad in ({"level": 6}, {"level": True}, {"name": 3}):
            with pytest.raises(ValueError, match=next(iter(bad))):
                log.text("/log", 8, "x", **bad)
        with pytest.raises(ValueError, match="message"):
            log.text("/log", 8, b"bytes")
        with pytest.raises(ValueError, match="geojson"):
            log.geojson("/shapes", 8, ["not", "an", "object"])
        with pytest.raises(ValueError, match="already"):
            log.geojson("/log", 8, {"type": "FeatureCollection", "features": []})
    epoch = log.start_epoch_ns
    reader = make_reader(io.BytesIO(buf.getvalue()), validate_crcs=True)
    got = [(s, c, m) for s, c, m in reader.iter_messages()]
    assert [(c.topic, m.log_time - epoch) for _, c, m in got] == [("/log", 5), ("/log", 6), ("/shapes", 7)]
    schema = got[0][0]
    assert (schema.name, schema.encoding) == ("foxglove.Log", "jsonschema")
    fields = json.loads(schema.data)["properties"]
    assert set(fields) == {"timestamp", "level", "message", "name", "file", "line"}
    assert [alt["title"] for alt in fields["level"]["oneOf"]] == list(LOG_LEVELS)
    first, second = (json.loads(m.data) for _, _, m in got[:2])
    t = epoch + 5
    assert first == {
        "timestamp": {"sec": t // 10**9, "nsec": t % 10**9},
        "level": 3,  # WARNING
        "message": "over the fence",
        "name": "ppf test",
    }
    assert second["name"] == "other" and second["level"] == 2  # INFO by default
    shapes_schema, _, shapes = got[2]
    assert shapes_schema.name == "foxglove.GeoJSON"
    assert json.loads(json.loads(shapes.data)["geojson"]) == {"type": "FeatureCollection", "features": []}


@pytest.mark.parametrize("epoch", [-1, 2**63, 1.5, True, "1"])
def test_a_start_epoch_that_is_no_unix_time_in_ns_is_refused(epoch):
    with pytest.raises(ValueError, match="start_epoch_ns"):
        TelemetryLog(io.BytesIO(), source="x", start_epoch_ns=epoch)


def test_a_sim_time_past_what_the_epoch_leaves_of_a_u64_is_refused():
    with TelemetryLog(io.BytesIO(), source="x", start_epoch_ns=2**63 - 1) as log:
        log.json("/x", 2**63, {"a": 1})  # the last stamp that fits: 2**64 - 1
        with pytest.raises(ValueError, match="t_ns"):
            log.json("/x", 2**63 + 1, {"a": 1})


def test_severities_map_to_foxglove_levels():
    levels = [foxglove_level(s) for s in range(8)]  # MAV_SEVERITY emergency .. debug
    assert [LOG_LEVELS[v] for v in levels] == [
        "FATAL", "FATAL", "FATAL", "ERROR", "WARNING", "INFO", "INFO", "DEBUG",
    ]  # fmt: skip
    assert foxglove_level(8) == foxglove_level(-1) == 0  # UNKNOWN


# ---- the mission as GeoJSON --------------------------------------------------------------------------

HOME = Home(47.0, 8.0, 400.0)


def _at(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = HOME.to_global(north_m, east_m, 0.0)
    return lat, lon


def test_arcs_and_loiters_are_drawn_as_their_circles_and_the_home_entry_as_a_point():
    home_entry = MissionItem(NAV_WAYPOINT, HOME.lat_deg, HOME.lon_deg, 0.0)  # ArduPilot's seq 0
    items = [
        home_entry,
        MissionItem(NAV_WAYPOINT, *_at(300.0, 0.0), 100.0),
        MissionItem(NAV_ARC_WAYPOINT, *_at(300.0, 200.0), 100.0, param1=90.0),  # a quarter circle
        MissionItem(NAV_LOITER_TURNS, *_at(0.0, 200.0), 120.0, param1=3.0, param3=-80.0),
    ]
    collection = mission_geojson(items, HOME)
    assert collection["type"] == "FeatureCollection" and "properties" not in collection
    assert geojson_points(collection) == item_points(items)
    names = [f["properties"]["name"] for f in collection["features"] if f["geometry"]["type"] == "Point"]
    assert names == ["0 WAYPOINT", "1 WAYPOINT", "2 ARC_WAYPOINT", "3 LOITER_TURNS"]
    lines = {
        f["properties"]["seq"]: f for f in collection["features"] if f["geometry"]["type"] == "LineString"
    }
    # Item 1 is the first flown (0 is the home entry): its leg starts at the vehicle, not drawn.
    assert sorted(lines) == [2, 3] and lines[2]["properties"]["segment"] == "arc"
    arc = lines[2]["geometry"]["coordinates"]
    # The 90° arc from item 1 to item 2: chord 200 m, radius 200/√2 m about (200, 100) local
    # (south of the eastward chord: clockwise), sampled every 5°; 1 mm for the local frame's
    # round trip.
    centre = [_at(200.0, 100.0)[1], _at(200.0, 100.0)[0]]
    assert len(arc) == 1 + 90 // 5
    assert all(abs(distance_m(HOME, p, centre) - 200.0 / math.sqrt(2.0)) < 1e-3 for p in arc)
    assert distance_m(HOME, arc[0], item_points(items)[1]) < 1e-3
    assert distance_m(HOME, arc[-1], item_points(items)[2]) < 1e-3
    # The loiter's three turns: one circle (its entry leg is a line of its own), radius 80 m.
    loiter = [
        f
        for f in collection["features"]
        if f["properties"].get("seq") == 3 and f["geometry"]["type"] != "Point"
    ]
    ring = next(f for f in loiter if f["properties"]["segment"] == "arc")["geometry"]["coordinates"]
    assert len(ring) == 1 + 360 // 5
    assert all(abs(distance_m(HOME, p, item_points(items)[3]) - 80.0) < 1e-3 for p in ring)


def test_a_mission_that_makes_no_path_is_its_points_and_the_reason():
    below = MissionItem(NAV_WAYPOINT, *_at(100.0, 0.0), -50.0)  # under home: the autopilot refuses it
    collection = mission_geojson([below], HOME)
    assert geojson_points(collection) == item_points([below])
    assert "below home" in collection["properties"]["error"]
    assert mission_geojson([], HOME) == {"type": "FeatureCollection", "features": []}
