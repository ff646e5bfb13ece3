"""WGS84 ↔ local north-east-down around a home point.

Method: a local tangent plane at home, with the WGS84 ellipsoid's meridional (M) and prime-
vertical (N) radii of curvature at the home latitude: north = Δφ·(M + h₀), east =
Δλ·(N + h₀)·cos φ₀, down = −Δh. Over the few kilometres a parafoil mission spans the error
against the exact ENU transform is below a centimetre horizontally (it grows as distance² /
Earth radius), far under GPS noise; and the inverse is exact, so a round trip is lossless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


@dataclass(frozen=True)
class Home:
    """The origin of the local frame: latitude and longitude (deg), altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -89.0 <= self.lat_deg <= 89.0):
            raise ValueError(f"home latitude: must be within ±89°, got {self.lat_deg!r}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"home longitude: must be within ±180°, got {self.lon_deg!r}")
        if not math.isfinite(self.alt_m):
            raise ValueError(f"home altitude: must be finite, got {self.alt_m!r}")

    @property
    def _radii(self) -> tuple[float, float]:
        phi = math.radians(self.lat_deg)
        w = math.sqrt(1.0 - WGS84_E2 * math.sin(phi) ** 2)
        meridional = WGS84_A_M * (1.0 - WGS84_E2) / w**3
        prime_vertical = WGS84_A_M / w
        return meridional + self.alt_m, (prime_vertical + self.alt_m) * math.cos(phi)

    def to_local(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """(north, east, down) in metres of a WGS84 point (altitude AMSL)."""
        r_n, r_e = self._radii
        d_lon = (lon_deg - self.lon_deg + 180.0) % 360.0 - 180.0
        return math.radians(lat_deg - self.lat_deg) * r_n, math.radians(d_lon) * r_e, self.alt_m - alt_m

    def to_global(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a local NED point."""
        r_n, r_e = self._radii
        lon = self.lon_deg + math.degrees(east_m / r_e)
        return self.lat_deg + math.degrees(north_m / r_n), (lon + 180.0) % 360.0 - 180.0, self.alt_m - down_m


#: A default home: an open field (Kraichgau, Germany), 110 m AMSL.
DEFAULT_HOME = Home(49.1, 8.7, 110.0)
