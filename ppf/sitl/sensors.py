"""What the vehicle's sensors report: the truth state sampled at a fixed rate and held.

Owns :class:`Sensors`, pure (no sockets, no clock; its RNG is seeded from its configuration):
position, NED velocity, payload attitude and body rates, with optional seeded GPS noise. The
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
    rate_hz: float = 50.0  # sample rate of position, velocity and attitude
    gps_noise_m: float = 0.0  # 1-σ horizontal and vertical position noise
    gps_velocity_noise_m_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"sensor rate: must be > 0 Hz, got {self.rate_hz!r}")
        for name in ("gps_noise_m", "gps_velocity_noise_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be >= 0, got {value!r}")


@dataclass(frozen=True)
class SensorSample:
    """One sample: time (s), position NED from home (m), velocity NED (m/s), payload attitude
    (roll, pitch, yaw in rad, yaw as integrated by the model: not wrapped) and body rates."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    rates_rad_s: tuple[float, float, float]


class Sensors:
    """Samples at ``rate_hz`` (the first call samples at once) and holds between samples."""

    def __init__(self, cfg: SensorConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.period = 1.0 / cfg.rate_hz
        self.next_t = -math.inf
        self.last: SensorSample | None = None

    def due(self, t_s: float) -> bool:
        return self.last is None or t_s >= self.next_t - 1e-9

    def sample(self, t_s: float, x: np.ndarray) -> SensorSample:
        if self.due(t_s):
            x = x.tolist() if isinstance(x, np.ndarray) else x  # plain floats: numpy scalars are slow
            v = velocity_ned_of(x)
            pos = (float(x[0]), float(x[1]), float(x[2]))
            if self.cfg.gps_noise_m > 0:
                pos = tuple(pos + self.rng.normal(0.0, self.cfg.gps_noise_m, 3))
            if self.cfg.gps_velocity_noise_m_s > 0:
                v = tuple(v + self.rng.normal(0.0, self.cfg.gps_velocity_noise_m_s, 3))
            self.last = SensorSample(
                t_s, pos, v, (float(x[3]), float(x[4]), float(x[5])), (float(x[6]), float(x[7]), float(x[8]))
            )
            self.next_t = (self.next_t if math.isfinite(self.next_t) else t_s) + self.period
        return self.last
