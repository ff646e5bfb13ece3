"""Second-order reference prefilter: a twice-differentiable reference toward a target.

    r̈ = ω² (target − r) − 2ζω ṙ,   with |ṙ| ≤ rate_max

started from the measured value and rate when control begins. The rate limit keeps the
reference feasible: a parafoil cannot sink faster than its zero-thrust glide (~1.5 m/s), so
a reference that did would only saturate the throttle at zero and wind the loop up.
Integrated in semi-implicit Euler sub-steps of at most ``max_substep_s`` per tick (so 1 Hz is as
accurate as 50 Hz).
"""

from __future__ import annotations

import math


class Prefilter:
    def __init__(
        self, omega: float, zeta: float = 1.0, rate_max: float = math.inf, max_substep_s: float = 0.05
    ) -> None:
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"prefilter omega: must be > 0, got {omega!r}")
        if not (zeta > 0 and rate_max > 0):
            raise ValueError("prefilter zeta and rate_max must be > 0")
        self.omega, self.zeta, self.rate_max, self.max_substep_s = (
            float(omega),
            float(zeta),
            float(rate_max),
            max_substep_s,
        )
        self.r = self.r_dot = self.r_ddot = 0.0

    def reset(self, value: float, rate: float = 0.0) -> None:
        self.r = float(value)
        self.r_dot = max(-self.rate_max, min(self.rate_max, float(rate)))
        self.r_ddot = 0.0

    def step(self, target: float, dt_s: float) -> tuple[float, float, float]:
        """Advance by dt; returns (r, ṙ, r̈)."""
        n = max(1, math.ceil(dt_s / self.max_substep_s - 1e-9))
        h = dt_s / n
        w2, c = self.omega**2, 2.0 * self.zeta * self.omega
        for _ in range(n):
            acc = w2 * (target - self.r) - c * self.r_dot
            rd = self.r_dot + h * acc
            rd_limited = max(-self.rate_max, min(self.rate_max, rd))
            self.r_ddot = acc if rd == rd_limited else 0.0
            self.r_dot = rd_limited
            self.r += h * self.r_dot
        return self.r, self.r_dot, self.r_ddot
