"""A mission as GeoJSON (RFC 7946): what the autopilot's log shows on Foxglove's Map panel.

Owns :func:`mission_geojson`: a FeatureCollection in WGS84, positions ``[longitude,
latitude]``, of

- each mission item a Point at its own coordinates, with ``seq``, ``command`` (the MAV_CMD
  name), ``frame``, ``altitude_m`` (the item's altitude in its frame), ``height_m`` (above home),
  ``param1``..``param4`` (as uploaded: the item can be rebuilt from its Point, as
  ``ppf replay --plot`` does) and a ``name`` Foxglove shows on hover;
- the path the autopilot flies (:func:`~ppf.missions.model.mission_path`), one LineString per
  segment: a straight leg as its two ends, an arc or a loiter circle sampled every
  ``ARC_STEP_DEG`` (a loiter of several turns, or unlimited, drawn as one circle), with
  ``seq`` (the item it belongs to) and ``segment`` (``"line"`` or ``"arc"``).

The leg to the first item the vehicle flies is not drawn: it starts wherever the vehicle is
when the mission starts. (A first loiter's circle is drawn; only where the vehicle joins it
depends on that.) A mission that does not make a path (the autopilot refuses to fly it) is
drawn as its Points, with the reason in the collection's ``properties.error``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from .geo import Home
from .geometry import TWO_PI, Arc, Line, segment_points
from .model import (
    LOITERS,
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
    MissionError,
    MissionItem,
    is_home_placeholder,
    mission_path,
)

ARC_STEP_DEG = 5.0
COMMAND_NAMES = {
    NAV_WAYPOINT: "MAV_CMD_NAV_WAYPOINT",
    NAV_LOITER_UNLIM: "MAV_CMD_NAV_LOITER_UNLIM",
    NAV_LOITER_TURNS: "MAV_CMD_NAV_LOITER_TURNS",
    NAV_LOITER_TIME: "MAV_CMD_NAV_LOITER_TIME",
    NAV_ARC_WAYPOINT: "MAV_CMD_NAV_ARC_WAYPOINT",
}


def _position(home: Home, north_m: float, east_m: float) -> list[float]:
    lat, lon, _ = home.to_global(north_m, east_m, 0.0)
    return [lon, lat]


def _line_coordinates(seg: Line | Arc, home: Home) -> list[list[float]]:
    if isinstance(seg, Arc):
        sweep = seg.sweep_rad if math.isfinite(seg.sweep_rad) else math.copysign(TWO_PI, seg.sweep_rad)
        sweep = math.copysign(min(abs(sweep), TWO_PI), sweep)  # a loiter of turns: one circle
        points = segment_points(
            replace(seg, sweep_rad=sweep), 1 + math.ceil(math.degrees(abs(sweep)) / ARC_STEP_DEG)
        )
    else:
        points = segment_points(seg)
    return [_position(home, n, e) for n, e in points]


def _item_feature(seq: int, item: MissionItem, home: Home) -> dict[str, Any]:
    command = COMMAND_NAMES.get(item.command, str(item.command))
    properties = {
        "seq": seq,
        "command": command,
        "frame": item.frame,
        "altitude_m": item.z,
        "height_m": item.height_above_home_m(home),
        **{f"param{k}": getattr(item, f"param{k}") for k in range(1, 5)},
        "name": f"{seq} {command.removeprefix('MAV_CMD_NAV_')}",
    }
    if item.command in LOITERS:
        properties["radius_m"] = abs(item.param3)
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [item.y, item.x]},
        "properties": properties,
    }


def mission_geojson(items: Sequence[MissionItem], home: Home) -> dict[str, Any]:
    """The mission ``items`` (flown about ``home``) as a GeoJSON FeatureCollection; an empty
    collection for no mission."""
    features = [_item_feature(seq, item, home) for seq, item in enumerate(items)]
    collection: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if not items:
        return collection
    try:
        path, owners = mission_path(items, home)
    except MissionError as exc:
        collection["properties"] = {"error": str(exc)}
        return collection
    first = 1 if len(items) > 1 and is_home_placeholder(items[0], home) else 0
    for seg, seq in zip(path.segments, owners, strict=True):
        if seq == first and not (isinstance(seg, Arc) and items[seq].command in LOITERS):
            continue  # from wherever the vehicle is when the mission starts
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": _line_coordinates(seg, home)},
                "properties": {"seq": seq, "segment": "arc" if isinstance(seg, Arc) else "line"},
            }
        )
    return collection
