"""What the operator types into the ground station's prompts, parsed: pure functions that give
the values or a one-line reason (a ValueError), so a slip of the finger is one message."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ppf.missions.model import (
    LOITERS,
    NAV_ARC_WAYPOINT,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
)
from ppf.telemetry.replay import StartAt, parse_start


def parse_number(name: str, text: str) -> float:
    """A parameter's new value."""
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{name}: {text!r} is not a number") from None


@dataclass(frozen=True)
class ItemFields:
    """What the operator typed for a mission item; None where the item keeps what it has.
    The position is either ``lat_lon`` (degrees) or ``offset_ne_m`` (metres north and east of
    the item before it)."""

    lat_lon: tuple[float, float] | None = None
    offset_ne_m: tuple[float, float] | None = None
    alt_m: float | None = None
    extra: float | None = None  # a loiter's radius (m) or an arc's angle (°)


#: The kinds of item an operator inserts or turns an item into: (command, param1 it takes).
KINDS = {
    "waypoint": (NAV_WAYPOINT, None),
    "arc": (NAV_ARC_WAYPOINT, "DEG"),
    "loiter": (NAV_LOITER_UNLIM, None),
    "turns": (NAV_LOITER_TURNS, "N"),
    "time": (NAV_LOITER_TIME, "S"),
}
_ALIASES = {"wp": "waypoint", "w": "waypoint", "a": "arc", "l": "loiter"}
KIND_HELP = "waypoint, arc DEG, loiter, turns N or time S"  # what an item becomes (the type key)
INSERT_KINDS = "waypoint, arc, loiter, turns or time"  # what is inserted (its value is the type key's)
_OFFSET = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+))([nsew])$", re.IGNORECASE)


_AXES = {"n": ("n", 1.0), "s": ("n", -1.0), "e": ("e", 1.0), "w": ("e", -1.0)}


def _tokens(text: str) -> list[str]:
    return text.replace(",", " ").split()


def _offset(tokens: list[str]) -> tuple[float, float] | None:
    """Two tokens like ``200n 50e`` (``s``/``w`` the other way, either order) as (north, east) m;
    None if they are not offsets; ValueError if they are half one (``200n 50``, ``200n 10s``)."""
    matches = [_OFFSET.match(t) for t in tokens[:2]]
    if not any(matches):
        return None
    if len(matches) < 2 or not all(matches):
        raise ValueError
    ne: dict[str, float] = {}
    for m in matches:
        axis, sign = _AXES[m.group(2).lower()]
        if axis in ne:
            raise ValueError
        ne[axis] = sign * float(m.group(1))
    return ne["n"], ne["e"]


def _fields(parts: list[str], extra: str | None) -> ItemFields:
    """The words after a kind (or all of an edit's) as fields; a bare ValueError if they are
    not ``ALT``, ``LAT LON ALT`` or ``100n 20e [ALT]``, each with ``extra`` after if given."""
    offset = _offset(parts)
    numbers = [float(t) for t in parts[2 if offset else 0 :]]
    if not all(math.isfinite(v) for v in numbers):
        raise ValueError
    most = 2 if extra else 1  # ALT [EXTRA]
    if offset is not None and len(numbers) <= most:
        return ItemFields(None, offset, *numbers)
    if offset is None and len(numbers) <= most:
        return ItemFields(None, None, *numbers)
    if offset is None and 3 <= len(numbers) <= most + 2:  # LAT LON ALT [EXTRA]
        return ItemFields((numbers[0], numbers[1]), None, *numbers[2:])
    raise ValueError


def _usage(extra: str | None) -> str:
    return f"expected ALT, LAT LON ALT or 100n 20e ALT{f', then {extra}' if extra else ''}"


def parse_item_edit(seq: int, text: str, extra: str | None = None) -> ItemFields | None:
    """An item's new fields: ``ALT``, ``LAT LON ALT`` or ``100n 20e [ALT]`` (metres north/east
    of the item before), each followed by ``extra`` (a loiter's RADIUS, an arc's DEG) when the
    item has one; commas allowed. None for a blank answer (nothing to do)."""
    parts = _tokens(text)
    if not parts:
        return None
    try:
        return _fields(parts, extra)
    except ValueError:
        raise ValueError(f"item {seq}: {text!r}: {_usage(extra)}") from None


def _kind(word: str) -> str | None:
    """A kind's name in :data:`KINDS` from what was typed (any case; wp/w, a, l), or None."""
    name = _ALIASES.get(word.lower(), word.lower())
    return name if name in KINDS else None


def kind_text(command: int, param1: float) -> str:
    """An item's kind as :func:`parse_item_kind` reads it (``arc 90``, ``turns 2``, ``loiter``)."""
    name = next(n for n, (c, _) in KINDS.items() if c == command)
    return name if KINDS[name][1] is None else f"{name} {param1:g}"


def parse_item_kind(seq: int, text: str) -> tuple[int, float | None] | None:
    """The kind an item becomes (``arc 90``, ``turns 2``, ``loiter``…): (command, param1 or None,
    to keep or default it); None for a blank answer."""
    parts = _tokens(text)
    if not parts:
        return None
    name = _kind(parts[0])
    takes = KINDS[name][1] if name is not None else None
    if name is None or len(parts) > (2 if takes else 1):
        raise ValueError(f"item {seq}: {text.strip()!r}: expected {KIND_HELP}")
    if len(parts) == 1:
        return KINDS[name][0], None
    try:
        value = float(parts[1])
        if not math.isfinite(value):
            raise ValueError
    except ValueError:
        raise ValueError(f"item {seq}: {parts[1]!r}: {name} takes {takes}, a number") from None
    return KINDS[name][0], value


def extra_of(command: int) -> str | None:
    """The number after an item's altitude: a loiter's RADIUS, an arc's DEG, else none."""
    if command == NAV_ARC_WAYPOINT:
        return "DEG"
    return "RADIUS" if command in LOITERS else None


def parse_item_insert(after: int, text: str) -> tuple[int, ItemFields] | None:
    """A new item: ``KIND`` and then, as :func:`parse_item_edit`, its place (``waypoint 49.1
    8.7 160``, ``loiter 200n 0e``); nothing after the kind: the place offered. The kind's own
    value (an arc's angle…) is the type key's. None for a blank answer."""
    parts = _tokens(text)
    if not parts:
        return None
    what = f"insert after item {after}" if after >= 0 else "insert"
    name = _kind(parts[0])
    if name is None:
        raise ValueError(f"{what}: {parts[0]!r}: expected {INSERT_KINDS}")
    command = KINDS[name][0]
    try:
        return command, _fields(parts[1:], extra_of(command))
    except ValueError:
        usage = _usage(extra_of(command)).removeprefix("expected ")
        raise ValueError(f"{what}: {text.strip()!r}: expected KIND, then {usage}") from None


def parse_goto(text: str, start_s: float, duration_s: float) -> float:
    """A replay position: log seconds (``120``, ``120s``) or a percentage (``50%``), as log time."""
    try:
        start: StartAt = parse_start(text.removesuffix("s"))
    except ValueError as exc:
        raise ValueError(str(exc).replace("--start", "go to")) from None
    return start_s + duration_s * start.value / 100.0 if start.percent else start.value


__all__ = [
    "INSERT_KINDS",
    "KINDS",
    "ItemFields",
    "extra_of",
    "kind_text",
    "parse_goto",
    "parse_item_edit",
    "parse_item_insert",
    "parse_item_kind",
    "parse_number",
]
