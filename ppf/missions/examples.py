"""The example missions shipped with ppf: the paper's circle and S-path (§4) as MAVLink items about
:data:`DEFAULT_HOME`, and the ``.plan`` / ``.waypoints`` files in this package built from them.

:func:`random_mission` makes long, valid line/arc missions from a seeded generator, for the
transfer tests and benchmarks (a mission of any length that a vehicle accepts).

The geometry repeats :mod:`experiments.scenarios` on purpose: this package stays free of the
simulator, and a test checks that both describe the same paths. Latitudes and longitudes are
rounded to the 1e-7° grid of MISSION_ITEM_INT, so a file holds exactly what goes over the wire.

``python -m ppf.missions.examples [DIRECTORY]`` rewrites the files (default: this package).
"""

from __future__ import annotations

import argparse
import math
import random
from collections.abc import Sequence
from pathlib import Path

from .formats import dump_plan, dump_wpl
from .geo import DEFAULT_HOME, Home
from .model import (
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    NAV_ARC_WAYPOINT,
    NAV_LOITER_UNLIM,
    NAV_WAYPOINT,
    MissionItem,
)

REFERENCE_ALT_M = 160.0  # above home
CIRCLE_RADIUS_M = 120.0
CIRCLE_CENTER_NE = (0.0, 120.0)  # the start, home, lies on the circle
S_PATH_WAYPOINTS_NE = ((0.0, 0.0), (300.0, 0.0), (300.0, 300.0), (600.0, 300.0))

SUFFIXES = (".plan", ".waypoints")
_PACKAGE_DIR = Path(__file__).resolve().parent


def quantise_deg(deg: float) -> float:
    """``deg`` on the 1e-7° grid; dividing (not multiplying by 1e-7) gives the nearest double to
    the decimal, so the files read as short decimals."""
    return round(deg * 1e7) / 1e7


def _global(home: Home, north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = home.to_global(north_m, east_m, 0.0)
    return quantise_deg(lat), quantise_deg(lon)


def circle_mission(home: Home = DEFAULT_HOME) -> list[MissionItem]:
    """One unlimited loiter about the centre, clockwise (param3 > 0), entered from home."""
    lat, lon = _global(home, *CIRCLE_CENTER_NE)
    return [
        MissionItem(
            NAV_LOITER_UNLIM, lat, lon, REFERENCE_ALT_M, FRAME_GLOBAL_RELATIVE_ALT_INT, param3=CIRCLE_RADIUS_M
        )
    ]


def s_path_mission(home: Home = DEFAULT_HOME) -> list[MissionItem]:
    """Four waypoints; the first is home itself, so the path starts with the first leg."""
    return [
        MissionItem(NAV_WAYPOINT, *_global(home, n, e), REFERENCE_ALT_M, FRAME_GLOBAL_RELATIVE_ALT_INT)
        for n, e in S_PATH_WAYPOINTS_NE
    ]


def random_mission(count: int, rng: random.Random, home: Home = DEFAULT_HOME) -> list[MissionItem]:
    """``count`` items from ``rng``: a wander of lines and arcs (each item either, at random)
    about ``home``, legs of 80–300 m, arcs of 20–150° either way, 60–300 m above home. Every
    value is exact on the wire (1e-7° grid, whole metres and degrees in float32), so an item
    reads back equal to what was sent, and the mission converts to a path (``mission_path``)."""
    if count < 1:
        raise ValueError(f"random mission: count must be at least 1, got {count}")
    items: list[MissionItem] = []
    n, e = 0.0, 0.0
    for _ in range(count):
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        if math.hypot(n, e) > 1500.0:  # turn back towards home: the mission stays within ~2 km
            bearing = math.atan2(-e, -n) + rng.uniform(-1.0, 1.0)
        leg_m = rng.uniform(80.0, 300.0)
        n, e = n + leg_m * math.cos(bearing), e + leg_m * math.sin(bearing)
        lat, lon = _global(home, n, e)
        alt_m = float(rng.randint(60, 300))
        if rng.random() < 0.5:
            items.append(MissionItem(NAV_WAYPOINT, lat, lon, alt_m, FRAME_GLOBAL_RELATIVE_ALT_INT))
        else:
            angle_deg = float(rng.randint(20, 150) * rng.choice((-1, 1)))
            items.append(
                MissionItem(
                    NAV_ARC_WAYPOINT, lat, lon, alt_m, FRAME_GLOBAL_RELATIVE_ALT_INT, param1=angle_deg
                )
            )
    return items


EXAMPLES: dict[str, list[MissionItem]] = {"circle": circle_mission(), "s-path": s_path_mission()}


def write_examples(directory: str | Path) -> list[Path]:
    """Write every example as ``<name>.plan`` and ``<name>.waypoints`` into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, items in EXAMPLES.items():
        for suffix, dump in ((".plan", dump_plan), (".waypoints", dump_wpl)):
            path = directory / f"{name}{suffix}"
            path.write_text(dump(items, DEFAULT_HOME), encoding="utf-8", newline="\n")
            written.append(path)
    return written


def example_path(name: str, suffix: str = ".plan") -> Path:
    """The installed example file, e.g. ``example_path("circle")`` → ``.../missions/circle.plan``."""
    if name not in EXAMPLES:
        raise ValueError(f"example mission: unknown name {name!r} (known: {', '.join(EXAMPLES)})")
    if suffix not in SUFFIXES:
        raise ValueError(f"example mission: unknown suffix {suffix!r} (known: {', '.join(SUFFIXES)})")
    # Package data sits next to this module in an installed wheel as in the source tree.
    return _PACKAGE_DIR / f"{name}{suffix}"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m ppf.missions.examples", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "directory", nargs="?", default=str(_PACKAGE_DIR), help="default: the missions package"
    )
    args = parser.parse_args(argv)
    for path in write_examples(args.directory):
        print(path)


if __name__ == "__main__":
    main()
