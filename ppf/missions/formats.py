"""Mission files: QGroundControl ``.plan`` JSON and the ``QGC WPL 110`` text format, read into and
written from :class:`MissionItem` lists plus an optional :class:`Home`.

Both readers refuse anything they cannot represent exactly (ComplexItems, geofences, rally
points, commands or frames the model rejects) with a :class:`MissionFileError` whose message is
one line naming the file, the place (JSON path, or line and item) and the field. Both writers
validate first, so a file this module writes always reads back to the same items.

Conventions shared by the two formats:
- Item indexes are MAVLink mission sequence numbers: list index 0 is the first real item. A
  ``.plan`` numbers items from 1 in ``doJumpId`` (QGC keeps seq 0 for home); a WPL file has the
  home position on its first data line (MAVProxy, Mission Planner) and item *i* on the next.
- An absent home is written as (0, 0, 0), and (0, 0, 0) reads back as no home.
- Floats are written with ``repr`` (shortest exact form) and NaN as ``null`` / ``nan``, so a
  round trip is exact.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .geo import Home
from .model import (
    AMSL_FRAMES,
    FRAME_GLOBAL,
    FRAME_GLOBAL_TERRAIN_ALT,
    MISSION_INVALID_PARAM1,
    MISSION_INVALID_PARAM3,
    MISSION_INVALID_PARAM5_X,
    MISSION_INVALID_PARAM6_Y,
    MISSION_INVALID_PARAM7,
    MISSION_UNSUPPORTED,
    MISSION_UNSUPPORTED_FRAME,
    NAV_WAYPOINT,
    NOMINAL_GROUND_SPEED_M_S,
    MissionError,
    MissionItem,
)

WPL_HEADER = "QGC WPL 110"
PLAN_SUFFIXES = (".plan",)
WPL_SUFFIXES = (".waypoints", ".txt")

# MAV_AUTOPILOT_GENERIC / MAV_TYPE_GENERIC: what QGC writes for a generic firmware and vehicle
# class; QGC maps our heartbeat's MAV_TYPE_PARAFOIL (28) to that class, so it writes 0 as well.
PLAN_FIRMWARE_TYPE = 0
PLAN_VEHICLE_TYPE = 0
# QGroundControlQmlGlobal::AltMode values.
_ALT_MODE_MIXED, _ALT_MODE_RELATIVE, _ALT_MODE_ABSOLUTE, _ALT_MODE_TERRAIN_FRAME = 0, 1, 2, 4

_PLAN_KEYS = ({"fileType", "version", "groundStation", "mission"}, {"geoFence", "rallyPoints"})
_MISSION_KEYS = (
    {"version", "firmwareType", "items", "plannedHomePosition"},
    {"vehicleType", "cruiseSpeed", "hoverSpeed", "globalPlanAltitudeMode"},
)
# QGC adds the three altitude keys to every item that has an altitude; they only drive its display.
_ITEM_KEYS = (
    {"type", "command", "frame", "params", "autoContinue"},
    {"doJumpId", "AltitudeMode", "Altitude", "AMSLAltAboveTerrain"},
)
_FENCE_KEYS = (set(), {"version", "circles", "polygons", "breachReturn"})
_RALLY_KEYS = (set(), {"version", "points"})

_WPL_COLUMNS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "latitude",
    "longitude",
    "altitude",
    "autocontinue",
)
_WPL_INT_COLUMNS = frozenset({0, 1, 2, 3, 11})
_INT_RE = re.compile(r"[+-]?\d+")
# Plain decimals only: float() alone would also take "1_000" or " 5".
_FLOAT_RE = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf|infinity)", re.IGNORECASE)

# Which field a MAV_MISSION_RESULT from MissionItem.validate points at, per format.
_RESULT_PLAN_FIELD = {
    MISSION_UNSUPPORTED: "command",
    MISSION_UNSUPPORTED_FRAME: "frame",
    MISSION_INVALID_PARAM1: "params[0]",
    MISSION_INVALID_PARAM3: "params[2]",
    MISSION_INVALID_PARAM5_X: "params[4]",
    MISSION_INVALID_PARAM6_Y: "params[5]",
    MISSION_INVALID_PARAM7: "params[6]",
}
_RESULT_WPL_FIELD = {
    MISSION_UNSUPPORTED: "command",
    MISSION_UNSUPPORTED_FRAME: "frame",
    MISSION_INVALID_PARAM1: "param1",
    MISSION_INVALID_PARAM3: "param3",
    MISSION_INVALID_PARAM5_X: "latitude",
    MISSION_INVALID_PARAM6_Y: "longitude",
    MISSION_INVALID_PARAM7: "altitude",
}


class MissionFileError(ValueError):
    """A mission file that cannot be read or written. ``str()`` is one line:
    ``<source>: <where>: <field>: <problem>``. ``result`` is the MAV_MISSION_RESULT a mission
    server would send when the problem is an item the model rejects, else None."""

    def __init__(
        self,
        problem: str,
        source: str | None = None,
        *,
        line: int | None = None,
        item: int | None = None,
        field: str | None = None,
        result: int | None = None,
    ) -> None:
        self.problem = problem
        self.source = source
        self.line = line
        self.item = item
        self.field = field
        self.result = result
        where = []
        if line is not None:
            where.append(f"line {line}" if item is None else f"line {line} (item {item})")
        elif item is not None:
            where.append(f"item {item}")
        parts = [p for p in (source, *where, field, problem) if p]
        # A value quoted into the message may carry a newline; the message must stay one line.
        super().__init__(": ".join(parts).replace("\r", "\\r").replace("\n", "\\n"))


# --------------------------------------------------------------------------- .plan (JSON)


def load_plan(text: str, source: str = "<plan>") -> tuple[list[MissionItem], Home | None]:
    """Items and planned home of a QGroundControl ``.plan`` file's text."""
    doc = _parse_json(text, source)
    _check_keys(doc, _PLAN_KEYS, "", source)
    if doc["fileType"] != "Plan":
        raise MissionFileError(f'must be "Plan", got {doc["fileType"]!r}', source, field="fileType")
    if _integer(doc["version"], "version", source) != 1:
        raise MissionFileError(
            f"version {doc['version']!r} is not supported (only 1)", source, field="version"
        )
    if not isinstance(doc["groundStation"], str):
        raise MissionFileError("must be a string", source, field="groundStation")
    for key, spec, lists in (
        ("geoFence", _FENCE_KEYS, ("circles", "polygons")),
        ("rallyPoints", _RALLY_KEYS, ("points",)),
    ):
        if key in doc:
            _check_empty_section(doc[key], key, spec, lists, source)

    mission = doc["mission"]
    _check_keys(mission, _MISSION_KEYS, "mission", source)
    if _integer(mission["version"], "mission.version", source) != 2:
        raise MissionFileError(
            f"version {mission['version']!r} is not supported (only 2)", source, field="mission.version"
        )
    for key in ("firmwareType", "vehicleType", "globalPlanAltitudeMode"):
        if key in mission:
            _integer(mission[key], f"mission.{key}", source)
    for key in ("cruiseSpeed", "hoverSpeed"):
        if key in mission:
            _number(mission[key], f"mission.{key}", source, null_ok=True)
    home = _plan_home(mission["plannedHomePosition"], source)

    raw_items = mission["items"]
    if not isinstance(raw_items, list):
        raise MissionFileError("must be a list", source, field="mission.items")
    items = [_plan_item(raw, seq, source) for seq, raw in enumerate(raw_items)]
    return items, home


def dump_plan(items: Sequence[MissionItem], home: Home | None) -> str:
    """The ``.plan`` text for ``items`` (keys sorted and 4-space indented, as QGC writes them)."""
    json_items = []
    modes = set()
    for seq, item in enumerate(items):
        _check_writable(item, seq)
        mode = _altitude_mode(item.frame)
        modes.add(mode)
        params = [item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z]
        json_items.append(
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": item.z,
                "AltitudeMode": mode,
                "autoContinue": bool(item.autocontinue),
                "command": item.command,
                "doJumpId": seq + 1,
                "frame": item.frame,
                "params": [_json_param(p, seq, i) for i, p in enumerate(params)],
                "type": "SimpleItem",
            }
        )
    global_mode = modes.pop() if len(modes) == 1 else (_ALT_MODE_RELATIVE if not modes else _ALT_MODE_MIXED)
    home_position = [0.0, 0.0, 0.0] if home is None else [home.lat_deg, home.lon_deg, home.alt_m]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "ppf",
        "mission": {
            "cruiseSpeed": NOMINAL_GROUND_SPEED_M_S,
            "firmwareType": PLAN_FIRMWARE_TYPE,
            "globalPlanAltitudeMode": global_mode,
            # A parafoil cannot hover; QGC only uses this for multirotors, so keep its estimate equal.
            "hoverSpeed": NOMINAL_GROUND_SPEED_M_S,
            "items": json_items,
            "plannedHomePosition": home_position,
            "vehicleType": PLAN_VEHICLE_TYPE,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"


def _parse_json(text: str, source: str) -> dict[str, Any]:
    def no_constants(name: str) -> None:
        raise MissionFileError(f"invalid JSON: {name} is not a JSON value (write null)", source)

    def no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        obj: dict[str, Any] = {}
        for key, value in pairs:
            if key in obj:
                raise MissionFileError(f"invalid JSON: duplicate key {key!r}", source)
            obj[key] = value
        return obj

    try:
        doc = json.loads(text, parse_constant=no_constants, object_pairs_hook=no_duplicates)
    except json.JSONDecodeError as exc:
        raise MissionFileError(
            f"column {exc.colno}: invalid JSON: {exc.msg}", source, line=exc.lineno
        ) from None
    except RecursionError:
        raise MissionFileError("invalid JSON: nested too deeply", source) from None
    if not isinstance(doc, dict):
        raise MissionFileError(f"the top level must be a JSON object, got {_json_type(doc)}", source)
    return doc


def _check_keys(
    obj: Any, spec: tuple[set[str], set[str]], path: str, source: str, seq: int | None = None
) -> None:
    required, optional = spec
    if not isinstance(obj, dict):
        raise MissionFileError(
            f"must be an object, got {_json_type(obj)}", source, item=seq, field=path or None
        )
    prefix = f"{path}." if path else ""
    missing = sorted(required - obj.keys())
    if missing:
        raise MissionFileError("missing", source, item=seq, field=prefix + missing[0])
    unknown = sorted(obj.keys() - required - optional)
    if unknown:
        raise MissionFileError("unknown key", source, item=seq, field=prefix + unknown[0])


def _check_empty_section(
    obj: Any, key: str, spec: tuple[set[str], set[str]], lists: tuple[str, ...], source: str
) -> None:
    _check_keys(obj, spec, key, source)
    for name in lists:
        value = obj.get(name, [])
        if not isinstance(value, list):
            raise MissionFileError("must be a list", source, field=f"{key}.{name}")
        if value:
            # Dropping them silently would let a pilot believe a fence or rally point is active.
            raise MissionFileError("is not supported (it must be empty)", source, field=f"{key}.{name}")


def _plan_home(value: Any, source: str) -> Home | None:
    field = "mission.plannedHomePosition"
    if not isinstance(value, list) or len(value) != 3:
        raise MissionFileError("must be [latitude, longitude, altitude AMSL]", source, field=field)
    lat, lon, alt = (_number(v, f"{field}[{i}]", source) for i, v in enumerate(value))
    if lat == 0.0 and lon == 0.0 and alt == 0.0:
        return None
    try:
        return Home(lat, lon, alt)
    except ValueError as exc:
        raise MissionFileError(str(exc), source, field=field) from None


def _plan_item(raw: Any, seq: int, source: str) -> MissionItem:
    path = f"mission.items[{seq}]"
    if isinstance(raw, dict) and raw.get("type") == "ComplexItem":
        kind = raw.get("complexItemType", "?")
        raise MissionFileError(
            f"ComplexItem ({kind}) is not supported: only SimpleItem", source, item=seq, field=f"{path}.type"
        )
    _check_keys(raw, _ITEM_KEYS, path, source, seq)
    if raw["type"] != "SimpleItem":
        raise MissionFileError(f"unknown item type {raw['type']!r}", source, item=seq, field=f"{path}.type")
    command = _integer(raw["command"], f"{path}.command", source, seq)
    frame = _integer(raw["frame"], f"{path}.frame", source, seq)
    if not isinstance(raw["autoContinue"], bool):
        raise MissionFileError(
            f"must be true or false, got {_json_type(raw['autoContinue'])}",
            source,
            item=seq,
            field=f"{path}.autoContinue",
        )
    if "doJumpId" in raw and _integer(raw["doJumpId"], f"{path}.doJumpId", source, seq) < 1:
        raise MissionFileError("must be >= 1", source, item=seq, field=f"{path}.doJumpId")
    if "AltitudeMode" in raw:
        _integer(raw["AltitudeMode"], f"{path}.AltitudeMode", source, seq)
    for key in ("Altitude", "AMSLAltAboveTerrain"):
        if key in raw:
            _number(raw[key], f"{path}.{key}", source, seq, null_ok=True)
    params = raw["params"]
    if not isinstance(params, list) or len(params) != 7:
        raise MissionFileError(
            "must be a list of 7 numbers or nulls", source, item=seq, field=f"{path}.params"
        )
    p = [_number(v, f"{path}.params[{i}]", source, seq, null_ok=True) for i, v in enumerate(params)]
    item = MissionItem(command, p[4], p[5], p[6], frame, p[0], p[1], p[2], p[3], int(raw["autoContinue"]))
    _validate(item, seq, source, lambda result: f"{path}.{_RESULT_PLAN_FIELD.get(result, 'params')}")
    return item


def _altitude_mode(frame: int) -> int:
    if frame in AMSL_FRAMES:
        return _ALT_MODE_ABSOLUTE
    if frame == FRAME_GLOBAL_TERRAIN_ALT:
        return _ALT_MODE_TERRAIN_FRAME
    return _ALT_MODE_RELATIVE


def _json_param(value: float, seq: int, index: int) -> float | None:
    if math.isnan(value):
        return None
    if math.isinf(value):
        raise MissionFileError(
            f"{value!r} cannot be written to a .plan file", item=seq, field=f"params[{index}]"
        )
    return value


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    return "a list" if isinstance(value, list) else "an object"


def _integer(value: Any, field: str, source: str, seq: int | None = None) -> int:
    # JSON has one number type: 16.0 is the integer 16, but true is not 1.
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    raise MissionFileError(f"must be an integer, got {_json_type(value)}", source, item=seq, field=field)


def _number(value: Any, field: str, source: str, seq: int | None = None, null_ok: bool = False) -> float:
    if value is None and null_ok:
        return math.nan
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    expected = "a number or null" if null_ok else "a number"
    raise MissionFileError(f"must be {expected}, got {_json_type(value)}", source, item=seq, field=field)


# --------------------------------------------------------------------------- QGC WPL 110


def load_wpl(text: str, source: str = "<wpl>") -> tuple[list[MissionItem], Home | None]:
    """Items and home of a ``QGC WPL 110`` file's text: home on the first data line, then the
    items. Blank lines and ``#`` comment lines (MAVProxy writes them) are skipped."""
    lines = text.lstrip("\ufeff").splitlines()
    header = lines[0].strip() if lines else ""
    if header != WPL_HEADER:
        if header.startswith("QGC WPL"):
            problem = f"{header!r} is not supported (only {WPL_HEADER!r})"
        else:
            problem = f"the first line must be {WPL_HEADER!r}, got {header[:40]!r}"
        raise MissionFileError(problem, source, line=1, field="header")
    home: Home | None = None
    items: list[MissionItem] = []
    data_lines = 0
    for line_no, line in enumerate(lines[1:], start=2):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        seq = None if data_lines == 0 else data_lines - 1
        row = _wpl_row(stripped, line_no, seq, source)
        if data_lines == 0:
            home = _wpl_home(row, line_no, source)
        else:
            item = MissionItem(
                row[3], row[8], row[9], row[10], row[2], row[4], row[5], row[6], row[7], row[11]
            )
            _validate(item, seq, source, lambda result: _RESULT_WPL_FIELD.get(result, "param"), line_no)
            items.append(item)
        data_lines += 1
    return items, home


def dump_wpl(items: Sequence[MissionItem], home: Home | None) -> str:
    """The ``QGC WPL 110`` text: home (or 0, 0, 0) on line 0 marked current, then the items."""
    lat, lon, alt = (0.0, 0.0, 0.0) if home is None else (home.lat_deg, home.lon_deg, home.alt_m)
    rows = [WPL_HEADER, _wpl_line(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0, lat, lon, alt), 1)]
    for seq, item in enumerate(items):
        _check_writable(item, seq)
        values = (item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z)
        rows.append(_wpl_line(seq + 1, 0, item.frame, item.command, values, item.autocontinue))
    return "\n".join(rows) + "\n"


def _wpl_line(
    seq: int, current: int, frame: int, command: int, values: Sequence[float], autocontinue: int
) -> str:
    # repr is the shortest text that parses back to the same double: exact, and short for ×1e7 grids.
    floats = "\t".join(repr(float(v)) for v in values)
    return f"{seq}\t{current}\t{frame}\t{command}\t{floats}\t{autocontinue}"


def _wpl_row(line: str, line_no: int, seq: int | None, source: str) -> list[Any]:
    # Split on any whitespace, as pymavlink does: some writers pad with spaces, none put spaces in a value.
    fields = line.split()
    if len(fields) != len(_WPL_COLUMNS):
        raise MissionFileError(
            f"expected {len(_WPL_COLUMNS)} tab-separated columns, got {len(fields)}",
            source,
            line=line_no,
            item=seq,
        )
    row: list[Any] = []
    for i, text in enumerate(fields):
        is_int = i in _WPL_INT_COLUMNS
        if not (_INT_RE if is_int else _FLOAT_RE).fullmatch(text):
            kind = "an integer" if is_int else "a number"
            raise MissionFileError(
                f"must be {kind}, got {text[:40]!r}", source, line=line_no, item=seq, field=_WPL_COLUMNS[i]
            )
        row.append(int(text) if is_int else float(text))
    if row[11] not in (0, 1):
        raise MissionFileError("must be 0 or 1", source, line=line_no, item=seq, field="autocontinue")
    return row


def _wpl_home(row: list[Any], line_no: int, source: str) -> Home | None:
    lat, lon, alt = row[8], row[9], row[10]
    if lat == 0.0 and lon == 0.0 and alt == 0.0:
        return None
    try:
        return Home(lat, lon, alt)
    except ValueError as exc:
        raise MissionFileError(str(exc), source, line=line_no, field="home") from None


# --------------------------------------------------------------------------- files


def load_mission(path: str | Path) -> tuple[list[MissionItem], Home | None]:
    """Read a ``.plan`` or ``QGC WPL 110`` file, recognised by its content, not its name."""
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MissionFileError(f"cannot read: {exc.strerror or exc}", source) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"not UTF-8 text (byte {exc.start})", source) from None
    stripped = text.strip()
    if not stripped:
        raise MissionFileError("the file is empty", source)
    if stripped[0] in "{[":
        return load_plan(text, source)
    if stripped.splitlines()[0].strip().startswith("QGC WPL"):
        return load_wpl(text, source)
    raise MissionFileError(f"not a QGroundControl .plan (JSON) or {WPL_HEADER} file", source)


def save_mission(path: str | Path, items: Sequence[MissionItem], home: Home | None) -> None:
    """Write ``items`` in the format the suffix names: ``.plan``, or ``.waypoints`` / ``.txt`` (WPL)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in PLAN_SUFFIXES:
        dump = dump_plan
    elif suffix in WPL_SUFFIXES:
        dump = dump_wpl
    else:
        known = ", ".join(PLAN_SUFFIXES + WPL_SUFFIXES)
        raise MissionFileError(f"unknown mission file suffix {path.suffix!r} (use {known})", str(path))
    try:
        text = dump(items, home)
    except MissionFileError as exc:
        raise MissionFileError(
            exc.problem, str(path), item=exc.item, field=exc.field, result=exc.result
        ) from None
    try:
        path.write_text(text, encoding="utf-8", newline="\n")
    except OSError as exc:
        raise MissionFileError(f"cannot write: {exc.strerror or exc}", str(path)) from None


# --------------------------------------------------------------------------- shared


def _validate(
    item: MissionItem, seq: int, source: str, field_of: Callable[[int], str], line: int | None = None
) -> None:
    try:
        item.validate()
    except MissionError as exc:
        raise MissionFileError(
            str(exc), source, line=line, item=seq, field=field_of(exc.result), result=exc.result
        ) from None


def _check_writable(item: MissionItem, seq: int) -> None:
    try:
        item.validate()
    except MissionError as exc:
        field = _RESULT_WPL_FIELD.get(exc.result)
        raise MissionFileError(str(exc), item=seq, field=field, result=exc.result) from None
    # Both formats store autocontinue as a flag; anything else would not read back the same.
    if item.autocontinue not in (0, 1):
        raise MissionFileError(f"must be 0 or 1, got {item.autocontinue!r}", item=seq, field="autocontinue")
