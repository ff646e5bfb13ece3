"""Path geometry in the local NE plane: straight lines and circular arcs, each with a
reference altitude, and the projection the guidance needs.

Conventions (used everywhere in ppf):
- Courses are radians clockwise from north, like headings.
- Cross-track error e_p is signed **positive to the left** of the path direction, so the
  guidance law ψ_d = ψ_r + atan(e_p / k_e) turns right (ψ grows) toward a path on the right.
- Curvature is signed positive for clockwise (right-turning) arcs.
- Along-track position s runs from 0 at the segment start to ``length_m`` at its end; an
  unlimited loiter has infinite length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

TWO_PI = 2.0 * math.pi


def norm(x: float, y: float) -> float:
    """√(x² + y²) in plain IEEE operations. ``math.hypot`` would be more careful with overflow,
    but CPython computes it with its own extra-precise algorithm and compiled code (numba) with
    the C library's, which differ in the last bit; the flight computer's reference and its compiled
    step (:mod:`ppf.autopilot.compiled`) use this and so agree to the bit."""
    return math.sqrt(x * x + y * y)


def wrap_pi(a: float) -> float:
    """Wrap an angle to (−π, π]."""
    w = math.fmod(a + math.pi, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


class Projection(NamedTuple):
    """Where a point lies relative to a segment (a NamedTuple: made every control tick)."""

    along_m: float  # s: distance along the segment from its start
    cross_track_m: float  # e_p: signed, positive left of the path direction
    course_rad: float  # ψ_r: the path's direction at the closest point
    curvature_per_m: float  # κ: + for clockwise arcs, 0 on lines
    alt_m: float  # the reference altitude at that point


@dataclass(frozen=True)
class Line:
    """Straight segment from ``start_ne`` to ``end_ne`` (m); altitude interpolated along it."""

    start_ne: tuple[float, float]
    end_ne: tuple[float, float]
    start_alt_m: float
    end_alt_m: float

    def __post_init__(self) -> None:
        if self.length_m < 1e-6:
            raise ValueError(f"line segment: start and end coincide at {self.start_ne}")

    @property
    def length_m(self) -> float:
        return norm(self.end_ne[0] - self.start_ne[0], self.end_ne[1] - self.start_ne[1])

    @property
    def course_rad(self) -> float:
        return math.atan2(self.end_ne[1] - self.start_ne[1], self.end_ne[0] - self.start_ne[0])

    def project(self, north_m: float, east_m: float, progress_m: float | None = None) -> Projection:
        L = self.length_m
        un, ue = (self.end_ne[0] - self.start_ne[0]) / L, (self.end_ne[1] - self.start_ne[1]) / L
        dn, de = north_m - self.start_ne[0], east_m - self.start_ne[1]
        along = dn * un + de * ue
        cross = dn * ue - de * un  # −(d · right), right = (−ue, un): positive to the left
        frac = min(1.0, max(0.0, along / L))
        alt = self.start_alt_m + frac * (self.end_alt_m - self.start_alt_m)
        return Projection(along, cross, math.atan2(ue, un), 0.0, alt)


@dataclass(frozen=True)
class Arc:
    """Circular arc about ``center_ne`` of ``radius_m``, starting at bearing ``start_bearing_rad``
    (from the centre, clockwise from north), sweeping ``sweep_rad`` (+ clockwise; ±inf for an
    unlimited loiter). Altitude interpolated over the sweep (constant for unlimited loiters)."""

    center_ne: tuple[float, float]
    radius_m: float
    start_bearing_rad: float
    sweep_rad: float
    start_alt_m: float
    end_alt_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise ValueError(f"arc radius: must be > 0, got {self.radius_m!r}")
        if self.sweep_rad == 0.0 or math.isnan(self.sweep_rad):
            raise ValueError(f"arc sweep: must be non-zero, got {self.sweep_rad!r}")

    @property
    def clockwise(self) -> bool:
        return self.sweep_rad > 0

    @property
    def length_m(self) -> float:
        return abs(self.sweep_rad) * self.radius_m

    @property
    def end_ne(self) -> tuple[float, float]:
        b = self.start_bearing_rad + (self.sweep_rad if math.isfinite(self.sweep_rad) else 0.0)
        return (
            self.center_ne[0] + self.radius_m * math.cos(b),
            self.center_ne[1] + self.radius_m * math.sin(b),
        )

    @property
    def start_ne(self) -> tuple[float, float]:
        b = self.start_bearing_rad
        return (
            self.center_ne[0] + self.radius_m * math.cos(b),
            self.center_ne[1] + self.radius_m * math.sin(b),
        )

    def project(self, north_m: float, east_m: float, progress_m: float | None = None) -> Projection:
        """``progress_m``: the along-track position last time, to count whole turns on loiters;
        without it, s is taken in [0, 2πR) from the start bearing."""
        dn, de = north_m - self.center_ne[0], east_m - self.center_ne[1]
        dist = norm(dn, de)
        bearing = math.atan2(de, dn)
        sign = 1.0 if self.clockwise else -1.0
        turned = (sign * (bearing - self.start_bearing_rad)) % TWO_PI  # in [0, 2π)
        along = turned * self.radius_m
        if progress_m is not None:
            # Pick the turn count that puts s closest to where we were.
            circumference = TWO_PI * self.radius_m
            along += circumference * round((progress_m - along) / circumference)
        cross = (dist - self.radius_m) * sign  # CW: centre on the right, outside is left
        course = bearing + sign * math.pi / 2
        if math.isfinite(self.sweep_rad):
            frac = min(1.0, max(0.0, along / self.length_m))
            alt = self.start_alt_m + frac * (self.end_alt_m - self.start_alt_m)
        else:
            alt = self.end_alt_m
        return Projection(along, cross, wrap_pi(course), sign / self.radius_m, alt)


Segment = Line | Arc


def segment_points(seg: Segment, arc_points: int = 200) -> list[tuple[float, float]]:
    """(N, E) points along one segment, for drawing: a line's two ends, an arc sampled
    (an unlimited loiter as one full circle)."""
    if isinstance(seg, Line):
        return [seg.start_ne, seg.end_ne]
    sweep = seg.sweep_rad if math.isfinite(seg.sweep_rad) else math.copysign(TWO_PI, seg.sweep_rad)
    n = max(2, arc_points)
    return [
        (
            seg.center_ne[0] + seg.radius_m * math.cos(seg.start_bearing_rad + sweep * k / (n - 1)),
            seg.center_ne[1] + seg.radius_m * math.sin(seg.start_bearing_rad + sweep * k / (n - 1)),
        )
        for k in range(n)
    ]


def arc_through(
    start_ne: tuple[float, float],
    end_ne: tuple[float, float],
    angle_rad: float,
    start_alt_m: float,
    end_alt_m: float,
) -> Arc:
    """The arc of MAV_CMD_NAV_ARC_WAYPOINT: from start to end turning ``angle_rad`` (+ clockwise)."""
    if not (math.isfinite(angle_rad) and 0.0 < abs(angle_rad) < TWO_PI):
        raise ValueError(f"arc angle: must be non-zero and within ±360°, got {math.degrees(angle_rad)!r}°")
    cn, ce = end_ne[0] - start_ne[0], end_ne[1] - start_ne[1]
    chord = math.hypot(cn, ce)
    if chord < 1e-6:
        raise ValueError("arc waypoint: the arc's start and end coincide")
    half = abs(angle_rad) / 2.0
    radius = chord / (2.0 * math.sin(half))
    # Centre on the perpendicular bisector: to the right of the chord for a clockwise arc under 180°.
    mid_n, mid_e = start_ne[0] + cn / 2, start_ne[1] + ce / 2
    right_n, right_e = -ce / chord, cn / chord
    offset = radius * math.cos(half) * (1.0 if angle_rad > 0 else -1.0)
    center = (mid_n + offset * right_n, mid_e + offset * right_e)
    start_bearing = math.atan2(start_ne[1] - center[1], start_ne[0] - center[0])
    return Arc(center, radius, start_bearing, angle_rad, start_alt_m, end_alt_m)


def circle_entry(
    center_ne: tuple[float, float],
    radius_m: float,
    clockwise: bool,
    alt_m: float,
    turns: float = math.inf,
    from_ne: tuple[float, float] | None = None,
) -> Arc:
    """A loiter circle (LOITER_UNLIM / TURNS / TIME), starting at the point nearest ``from_ne``."""
    if from_ne is None or math.hypot(from_ne[0] - center_ne[0], from_ne[1] - center_ne[1]) < 1e-6:
        start_bearing = 0.0
    else:
        start_bearing = math.atan2(from_ne[1] - center_ne[1], from_ne[0] - center_ne[0])
    sweep = turns * TWO_PI * (1.0 if clockwise else -1.0)
    return Arc(center_ne, radius_m, start_bearing, sweep, alt_m, alt_m)


@dataclass(frozen=True)
class Path:
    """An ordered chain of segments."""

    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("path: needs at least one segment")

    def __len__(self) -> int:
        return len(self.segments)
