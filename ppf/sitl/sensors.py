"""What the vehicle's sensors report: the truth state sampled at a fixed rate and held.

Owns :class:`Sensors`, pure (no sockets, no clock; its RNG is seeded from its configuration):
position, NED velocity, payload attitude and body rates, with optional seeded GPS noise; the GPS
part (position, velocity) can come at its own, lower rate (``gps_rate_hz``), as on a vehicle with a
1 Hz GPS and a 50 Hz IMU. The
in-process experiments and the SITL process use this one class, so both see the same numbers;
how a flight controller puts a sample on the wire is :mod:`ppf.protocol.sensors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ppf.sitl.model.dynamics import velocity_ned_of


@dataclass(frozen=True)
class SensorConfig:
    rate_hz: float = 50.0  # sample rate of attitude and body rates (and of the GPS, by default)
    gps_rate_hz: float | None = None  # sample rate of position and velocity; None: rate_hz
    gps_noise_m: float = 0.0  # 1-σ horizontal and vertical position noise
    gps_velocity_noise_m_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"sensor rate: must be > 0 Hz, got {self.rate_hz!r}")
        gps = self.gps_rate_hz
        if gps is not None and not (math.isfinite(gps) and 0 < gps <= self.rate_hz):
            raise ValueError(f"GPS rate: must be > 0 Hz and at most the sensor rate, got {gps!r}")
        for name in ("gps_noise_m", "gps_velocity_noise_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0, got {value!r}")


@dataclass(frozen=True)
class SensorSample:
    """One sample: time (s), position NED from home (m), velocity NED (m/s), payload attitude
    (roll, pitch, yaw in rad, yaw as integrated by the model: not wrapped) and body rates; when
    the position and velocity were sampled (``gps_t_s``, ≤ t_s)."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    rates_rad_s: tuple[float, float, float]
    gps_t_s: float = math.nan  # nan: at t_s


class Sensors:
    """Samples at ``rate_hz`` (the first call samples at once) and holds between samples."""

    def __init__(self, cfg: SensorConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.period = 1.0 / cfg.rate_hz
        self.next_t = -math.inf
        self.last: SensorSample | None = None
        # A GPS slower than the other sensors: its own schedule, and its last sample.
        self.gps_period = None if cfg.gps_rate_hz in (None, cfg.rate_hz) else 1.0 / cfg.gps_rate_hz
        self.next_gps_t = -math.inf
        self.gps: tuple[float, tuple, tuple] | None = None  # (t_s, position, velocity)

    def due(self, t_s: float) -> bool:
        return self.last is None or t_s >= self.next_t - 1e-9

    def sample(self, t_s: float, x: np.ndarray) -> SensorSample:
        if self.due(t_s):
            x = x.tolist() if isinstance(x, np.ndarray) else x  # plain floats: numpy scalars are slow
            attitude, rates = (float(x[3]), float(x[4]), float(x[5])), (float(x[6]), float(x[7]), float(x[8]))
            if self.gps_period is None:
                pos, v = self._gps(x)
                self.last = SensorSample(t_s, pos, v, attitude, rates)
            else:
                if self.gps is None or t_s >= self.next_gps_t - 1e-9:
                    self.gps = (t_s, *self._gps(x))
                    start = self.next_gps_t if math.isfinite(self.next_gps_t) else t_s
                    self.next_gps_t = start + self.gps_period
                gps_t, pos, v = self.gps
                self.last = SensorSample(t_s, pos, v, attitude, rates, gps_t)
            self.next_t = (self.next_t if math.isfinite(self.next_t) else t_s) + self.period
        return self.last

    def _gps(self, x: list[float]) -> tuple[tuple, tuple]:
        """Position and velocity of the state ``x``, with the configured noise."""
        v = velocity_ned_of(x)
        pos = (float(x[0]), float(x[1]), float(x[2]))
        if self.cfg.gps_noise_m > 0:
            pos = tuple(pos + self.rng.normal(0.0, self.cfg.gps_noise_m, 3))
        if self.cfg.gps_velocity_noise_m_s > 0:
            v = tuple(v + self.rng.normal(0.0, self.cfg.gps_velocity_noise_m_s, 3))
        return pos, v
