"""Path-following guidance: ψ_d = ψ_r + atan(e_p / k_e) along a line/arc path (paper §3.1).

Owns: segment switching (when the along-track position passes a segment's end) and the
desired course with its rate for the lateral channel. e_p is positive left of the path
(:mod:`missions.geometry`), so the atan term turns the vehicle toward the path.

ψ̇_d is the path's own turn rate (the bearing rate about an arc's centre) plus the rate of
the atan term from ė_p = −V sin(χ − ψ_r), both from the GPS ground velocity; ψ̈_d is taken as
zero (it would need acceleration; the LESO absorbs the remainder as disturbance).

k_e (the paper leaves it open) sets the approach: the intercept angle is atan(e_p/k_e) and
near the path the cross-track error decays with time constant k_e / V. It must be long
enough that the demanded course rate V/k_e stays well inside the heading loop's bandwidth
and the brake's turn authority (17°/s at full brake, docs/model.md §7.4).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ppf.missions.geometry import Arc, Path, Projection, norm, wrap_pi


class GuidanceOutput(NamedTuple):  # a NamedTuple: made every tick, 4× cheaper than a frozen dataclass
    segment: int
    along_m: float
    cross_track_m: float  # e_p, positive left of the path
    path_course_rad: float  # ψ_r
    course_cmd_rad: float  # ψ_d
    course_cmd_rate_rad_s: float  # ψ̇_d
    alt_ref_m: float
    switched: bool
    finished: bool


class Guidance:
    def __init__(self, path: Path, k_e_m: float) -> None:
        if not (math.isfinite(k_e_m) and k_e_m > 0):
            raise ValueError(f"k_e: must be > 0 m, got {k_e_m!r}")
        self.path, self.k_e_m = path, float(k_e_m)
        self.segment = 0
        self.finished = False
        self._progress: float | None = None

    def reset(self, segment: int = 0) -> None:
        if not 0 <= segment < len(self.path):
            raise ValueError(f"segment {segment} is outside the path (0..{len(self.path) - 1})")
        self.segment = segment
        self.finished = False
        self._progress = None

    def _project(self, north_m: float, east_m: float) -> Projection:
        return self.path.segments[self.segment].project(north_m, east_m, self._progress)

    def step(self, north_m: float, east_m: float, v_north_m_s: float, v_east_m_s: float) -> GuidanceOutput:
        pr = self._project(north_m, east_m)
        switched = False
        while not self.finished and pr.along_m >= self.path.segments[self.segment].length_m:
            if self.segment + 1 >= len(self.path):
                self.finished = True
                break
            self.segment += 1
            self._progress = None
            switched = True
            pr = self._project(north_m, east_m)
        self._progress = pr.along_m
        seg = self.path.segments[self.segment]

        speed = norm(v_north_m_s, v_east_m_s)
        course = math.atan2(v_east_m_s, v_north_m_s) if speed > 0.5 else pr.course_rad
        rel = wrap_pi(course - pr.course_rad)
        path_rate = 0.0
        if isinstance(seg, Arc):
            sign = 1.0 if seg.clockwise else -1.0
            dist = max(seg.radius_m + sign * pr.cross_track_m, 1.0)
            path_rate = sign * speed * math.cos(rel) / dist
        ratio = pr.cross_track_m / self.k_e_m
        cross_rate = -speed * math.sin(rel)
        atan_rate = (cross_rate / self.k_e_m) / (1.0 + ratio * ratio)
        return GuidanceOutput(
            segment=self.segment,
            along_m=pr.along_m,
            cross_track_m=pr.cross_track_m,
            path_course_rad=pr.course_rad,
            course_cmd_rad=wrap_pi(pr.course_rad + math.atan(ratio)),
            course_cmd_rate_rad_s=path_rate + atan_rate,
            alt_ref_m=pr.alt_m,
            switched=switched,
            finished=self.finished,
        )
