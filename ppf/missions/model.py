"""The mission model: MAVLink mission items and their conversion into a line/arc :class:`Path`.

Supported items (the navigation subset a parafoil flies):
- MAV_CMD_NAV_WAYPOINT (16): a straight line from the previous point to this one.
- MAV_CMD_NAV_ARC_WAYPOINT (36): a circular arc from the previous point to this one; param1 is
  the arc angle in degrees, positive clockwise (MAVLink common.xml).
- MAV_CMD_NAV_LOITER_UNLIM (17), _TURNS (18, param1 turns), _TIME (19, param1 seconds): a circle
  about the item's position, radius |param3| (positive clockwise), entered at the point nearest
  the previous point (with a straight leg to it when that point is off the circle). Loiter time
  is converted to turns at ``NOMINAL_GROUND_SPEED_M_S``.
- MAV_CMD_NAV_TAKEOFF (22): the vehicle is already flying (a parafoil is launched by hand or by
  tow, not by its autopilot), so a takeoff item means "climb to this altitude": the next leg
  starts at it. Its latitude and longitude are not used.
- MAV_CMD_DO_CHANGE_SPEED (178): accepted and not flown. A parafoil's airspeed is set by its
  wing loading, not by its autopilot, so there is no speed to change (:data:`SPEED_NOTE`). It
  has no position, so its frame and coordinates are not checked (MAVSDK sends it in
  MAV_FRAME_MISSION with NaN altitude; QGC with nulls).
Frames: 0/5 (global, altitude AMSL), 3/6 (relative to home), 10 (terrain: flat ground at the
home altitude is assumed). Altitudes in the path are heights above home (h = −down).
Anything else is rejected with the MAV_MISSION_RESULT a mission server would send.

ArduPilot's convention puts home at seq 0, and MAVProxy uploads a WPL file's home line as
item 0 to any vehicle. A first item that is a waypoint *at* home and 0 m above it is that
placeholder (no parafoil flies to the ground at home), so it is kept in the mission (a
download returns it) but not flown: :func:`is_home_placeholder`.

What a vehicle refuses of a whole mission before it is sent (``ppf fly`` on reading the file,
``ppf gcs`` on each edit): :func:`check_upload`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20.common import enums as _mavlink_enums

from .geo import Home
from .geometry import Line, Path, arc_through, circle_entry

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_TAKEOFF = 22
NAV_ARC_WAYPOINT = 36
DO_CHANGE_SPEED = 178
SUPPORTED_COMMANDS = (
    NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_TAKEOFF, NAV_ARC_WAYPOINT,
    DO_CHANGE_SPEED,
)  # fmt: skip
LOITERS = (NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME)  # circles: param3 is the radius
NO_POSITION = (DO_CHANGE_SPEED,)  # items without coordinates: never flown to
NO_LEG = (NAV_TAKEOFF, DO_CHANGE_SPEED)  # items that make no leg of the path
SPEED_NOTE = "DO_CHANGE_SPEED ignored: a parafoil's airspeed is set by its wing, not its autopilot"

FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT = 0, 3, 5, 6
FRAME_GLOBAL_TERRAIN_ALT = 10
AMSL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT)

# MAV_MISSION_RESULT values (common.xml).
MISSION_ACCEPTED, MISSION_ERROR, MISSION_UNSUPPORTED_FRAME, MISSION_UNSUPPORTED = 0, 1, 2, 3
MISSION_NO_SPACE, MISSION_INVALID = 4, 5
MISSION_INVALID_PARAM1, MISSION_INVALID_PARAM3 = 6, 8
MISSION_INVALID_PARAM5_X, MISSION_INVALID_PARAM6_Y, MISSION_INVALID_PARAM7 = 10, 11, 12
MISSION_INVALID_SEQUENCE, MISSION_DENIED, MISSION_OPERATION_CANCELLED = 13, 14, 15
_MAV_CMD = _mavlink_enums["MAV_CMD"]  # the names only: the numbers above are the model's own

NOMINAL_GROUND_SPEED_M_S = 8.0
DEFAULT_LOITER_RADIUS_M = 60.0
MIN_LEG_M = 1.0  # legs shorter than this are skipped (e.g. a start already on the circle)
MIN_LOITER_RADIUS_M = 20.0  # the tightest loiter flown (HOLD_RADIUS's least); 0 means the default
MAX_HEIGHT_M = 10_000.0  # above home: twice a powered parafoil's ceiling; more is a typing slip
MAX_ITEMS = 1000  # the most a ppf vehicle's mission server stores (its uploads, and what a GCS edits)


def items_said(count: int) -> str:
    """A count of mission items in words: "1 item", "4 items"."""
    return f"{count} item" if count == 1 else f"{count} items"


def command_label(command: int) -> str:
    """A MAV_CMD as an operator reads it: ``"DO_JUMP (177)"`` (the number alone if MAVLink's
    common set has no such command)."""
    entry = _MAV_CMD.get(command)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return f"command {command}"
    return f"{entry.name.removeprefix('MAV_CMD_')} ({command})"


class MissionError(ValueError):
    """A mission item that cannot be flown; ``result`` is the MAV_MISSION_RESULT to report."""

    def __init__(self, message: str, result: int = MISSION_ERROR, seq: int | None = None) -> None:
        super().__init__(message if seq is None else f"item {seq}: {message}")
        self.result = result
        self.seq = seq


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT, in SI/degree units: x = latitude, y = longitude (deg), z altitude (m)."""

    command: int
    x: float
    y: float
    z: float
    frame: int = FRAME_GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    autocontinue: int = 1

    def validate(self, seq: int | None = None) -> None:
        if self.command not in SUPPORTED_COMMANDS:
            raise MissionError(f"{command_label(self.command)} is not supported", MISSION_UNSUPPORTED, seq)
        if self.command in NO_POSITION:
            return
        if self.frame not in AMSL_FRAMES + RELATIVE_FRAMES:
            raise MissionError(f"frame {self.frame} is not supported", MISSION_UNSUPPORTED_FRAME, seq)
        if self.command == NAV_TAKEOFF:  # climb where it is: only the altitude counts
            if not math.isfinite(self.z):
                raise MissionError(f"altitude {self.z!r} is invalid", MISSION_INVALID_PARAM7, seq)
            return
        if not (math.isfinite(self.x) and -90.0 <= self.x <= 90.0):
            raise MissionError(f"latitude {self.x!r} is invalid", MISSION_INVALID_PARAM5_X, seq)
        if not (math.isfinite(self.y) and -180.0 <= self.y <= 180.0):
            raise MissionError(f"longitude {self.y!r} is invalid", MISSION_INVALID_PARAM6_Y, seq)
        if not math.isfinite(self.z):
            raise MissionError(f"altitude {self.z!r} is invalid", MISSION_INVALID_PARAM7, seq)
        if self.command == NAV_ARC_WAYPOINT and not (
            math.isfinite(self.param1) and 0 < abs(self.param1) < 360
        ):
            raise MissionError(
                f"arc angle {self.param1!r}° must be non-zero and within ±360°", MISSION_INVALID_PARAM1, seq
            )
        if self.command in (NAV_LOITER_TURNS, NAV_LOITER_TIME) and not (
            math.isfinite(self.param1) and self.param1 > 0
        ):
            raise MissionError(f"loiter turns/time {self.param1!r} must be > 0", MISSION_INVALID_PARAM1, seq)
        if self.command in LOITERS and not math.isfinite(self.param3):
            raise MissionError(f"loiter radius {self.param3!r} is invalid", MISSION_INVALID_PARAM3, seq)

    def height_above_home_m(self, home: Home) -> float:
        return self.z - home.alt_m if self.frame in AMSL_FRAMES else self.z


HOME_PLACEHOLDER_TOLERANCE_M = 1.0


def is_home_placeholder(item: MissionItem, home: Home) -> bool:
    """Whether ``item`` (as seq 0) is ArduPilot's home entry rather than a place to fly to."""
    if item.command != NAV_WAYPOINT:
        return False
    n, e, _ = home.to_local(item.x, item.y, home.alt_m)
    tol = HOME_PLACEHOLDER_TOLERANCE_M
    return math.hypot(n, e) <= tol and abs(item.height_above_home_m(home)) <= tol


def mission_to_path(
    items: Sequence[MissionItem],
    home: Home,
    start_ne: tuple[float, float] = (0.0, 0.0),
    start_alt_m: float | None = None,
) -> Path:
    """The path the mission describes, flown from ``start_ne`` (local metres from home)."""
    return mission_path(items, home, start_ne, start_alt_m)[0]


def mission_path(
    items: Sequence[MissionItem],
    home: Home,
    start_ne: tuple[float, float] = (0.0, 0.0),
    start_alt_m: float | None = None,
) -> tuple[Path, tuple[int, ...]]:
    """(path, the mission item index of each path segment): a loiter's entry leg belongs to
    the loiter item, so MISSION_CURRENT can report items while guidance flies segments."""
    if not items:
        raise MissionError("the mission is empty", MISSION_ERROR)
    segments = []
    owners: list[int] = []
    prev = start_ne
    skip_home = len(items) > 1 and is_home_placeholder(items[0], home)
    flown = [i for i in items[int(skip_home) :] if i.command not in NO_POSITION]
    prev_alt = start_alt_m
    if prev_alt is None:
        prev_alt = flown[0].height_above_home_m(home) if flown else 0.0
    for seq, item in enumerate(items):
        item.validate(seq)
        if (seq == 0 and skip_home) or item.command in NO_POSITION:
            continue
        alt = item.height_above_home_m(home)
        if not 0.0 <= alt <= MAX_HEIGHT_M:
            where = (
                f"{-alt:g} m below home" if alt < 0 else f"{alt:g} m above home (at most {MAX_HEIGHT_M:g})"
            )
            raise MissionError(f"altitude {item.z:g} m is {where}", MISSION_INVALID_PARAM7, seq)
        if item.command == NAV_TAKEOFF:  # already flying: the next leg starts at this altitude
            prev_alt = alt
            continue
        n, e, _ = home.to_local(item.x, item.y, home.alt_m)
        if item.command == NAV_WAYPOINT:
            if math.hypot(n - prev[0], e - prev[1]) >= MIN_LEG_M:
                segments.append(Line(prev, (n, e), prev_alt, alt))
                owners.append(seq)
            prev = (n, e)
        elif item.command == NAV_ARC_WAYPOINT:
            try:
                segments.append(arc_through(prev, (n, e), math.radians(item.param1), prev_alt, alt))
                owners.append(seq)
            except ValueError as exc:
                raise MissionError(str(exc), MISSION_INVALID_PARAM1, seq) from None
            prev = (n, e)
        else:
            radius = abs(item.param3) or DEFAULT_LOITER_RADIUS_M
            if radius < MIN_LOITER_RADIUS_M:
                raise MissionError(
                    f"loiter radius {radius:g} m is under the {MIN_LOITER_RADIUS_M:g} m least",
                    MISSION_INVALID_PARAM3,
                    seq,
                )
            if item.command == NAV_LOITER_UNLIM:
                turns = math.inf
            elif item.command == NAV_LOITER_TURNS:
                turns = item.param1
            else:
                turns = item.param1 * NOMINAL_GROUND_SPEED_M_S / (2 * math.pi * radius)
            circle = circle_entry((n, e), radius, item.param3 >= 0, alt, turns, from_ne=prev)
            entry = circle.start_ne
            if math.hypot(entry[0] - prev[0], entry[1] - prev[1]) >= MIN_LEG_M:
                segments.append(Line(prev, entry, prev_alt, alt))
                owners.append(seq)
            segments.append(circle)
            owners.append(seq)
            prev = circle.end_ne
        prev_alt = alt
    if not segments:
        raise MissionError("the mission has no leg to fly (every point is where the vehicle starts)")
    return Path(tuple(segments)), tuple(owners)


def check_upload(items: Sequence[MissionItem], home: Home | None, ppf_rules: bool = True) -> None:
    """MissionError for a mission a vehicle would refuse as an upload: an item's fields, more
    than MAX_ITEMS items, then (``ppf_rules``: the vehicle is ppf) the whole mission as a path
    about ``home`` (:func:`mission_path`; skipped while the home is not known). With another
    autopilot's rules the commands and frames ppf does not fly are its business, and no path is
    checked."""
    for seq, item in enumerate(items):
        try:
            item.validate(seq)
        except MissionError as exc:
            if ppf_rules or exc.result not in (MISSION_UNSUPPORTED, MISSION_UNSUPPORTED_FRAME):
                raise
    if len(items) > MAX_ITEMS:
        raise MissionError(f"{len(items)} items, and the vehicle stores at most {MAX_ITEMS}")
    if ppf_rules and home is not None:
        mission_path(items, home)
