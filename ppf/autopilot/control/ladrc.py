"""Conventional linear ADRC, the paper's baseline (eq. 32), in Gao's bandwidth form:

    u = (−k_p e1 − k_d ϵ2 − z3 + ξ̈d) / b0,   k_p = ω_c²,   k_d = 2 ω_c

with e1 = ξ1 − ξd and ϵ2 = z2 − ξ̇d as for the SMC (eq. 32 prints "+k_p e1 + k_d ϵ2" with the
error defined the other way round). The paper's Table 3 is lost; ω_c comes from the tuning
protocol in :mod:`experiments.tuning`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class LadrcGains:
    omega_c: float  # closed-loop bandwidth (rad/s)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.omega_c) and self.omega_c > 0):
            raise ValueError(f"LADRC omega_c: must be > 0, got {self.omega_c!r}")

    @property
    def kp(self) -> float:
        return self.omega_c**2

    @property
    def kd(self) -> float:
        return 2.0 * self.omega_c


class Ladrc:
    def __init__(self, gains: LadrcGains, b0: float) -> None:
        self.g, self.b0 = gains, float(b0)
        self.sigma = 0.0  # for telemetry symmetry with the SMC: k_p e1 + k_d ϵ2

    def reset(self) -> None:
        self.sigma = 0.0

    def step(
        self, e1: float, eps2: float, z3: float, eps1: float, xi_dd_ref: float, u_min: float, u_max: float
    ) -> tuple[float, float]:
        self.sigma = self.g.kp * e1 + self.g.kd * eps2
        u_raw = (-self.sigma - z3 + xi_dd_ref) / self.b0
        return min(u_max, max(u_min, u_raw)), u_raw
