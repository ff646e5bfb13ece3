"""The paper's sliding-mode law on top of the LESO (eq. 10–12).

Manifold (eq. 10):  σ = c0 e1 + ϵ2 + ∫ k_s sgn(e1) dt,   e1 = ξ1 − ξd,   ϵ2 = z2 − ξ̇d
Law (eq. 12):       u = (−c0 ϵ2 − k1 σ − k2 sgn σ − k_s sgn e1 − z3 − β2 ε1 + ξ̈d) / b0

(ξ̈d added for curved references; ε1 = ξ1 − z1 is the observer error). Laws:
- ``"paper"``: eq. 12 exactly as printed.
- ``"no_beta2"``: without the −β2 ε1 term. That term cancels the observer's own correction in
  ż2 (eq. 7), leaving z2 an open-loop integrator of the commanded input: the loop then acts
  on the measurement only through z3 = ∫β3 ε1, a gain of ω_o³, on a plant with lag — the
  limit cycle the prototype saw. Removing it restores the standard ADRC structure, where the
  LESO closes the loop and the SMC rejects the residual ε3.

Anti-windup: the integral ∫k_s sgn(e1) is frozen while the output is saturated and the
integral would push it further into saturation (conditional integration).
``boundary_layer`` (for σ) and ``boundary_layer_e1`` (for e1) > 0 replace sgn(x) by sat(x/φ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SMC_LAWS = ("paper", "no_beta2")


def sign(x: float, boundary_layer: float = 0.0) -> float:
    """sgn as eq. 11 (sgn 0 = 0), or sat(x/φ) with a boundary layer φ > 0."""
    if boundary_layer > 0.0:
        return max(-1.0, min(1.0, x / boundary_layer))
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@dataclass(frozen=True)
class SmcGains:
    """Table 2 of the paper per channel; its fourth column (printed "k_c") is k_s."""

    c0: float
    k1: float
    k2: float
    ks: float
    law: str = "no_beta2"
    boundary_layer: float = 0.0  # φ_σ for sgn(σ)
    boundary_layer_e1: float = 0.0  # φ_e for sgn(e1), in ξ1's unit

    def __post_init__(self) -> None:
        for name in ("c0", "k1", "k2", "ks", "boundary_layer", "boundary_layer_e1"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"SMC {name}: must be >= 0, got {value!r}")
        if self.law not in SMC_LAWS:
            raise ValueError(f"SMC law: must be one of {', '.join(SMC_LAWS)}, got {self.law!r}")


class SlidingMode:
    """Eq. 12 for one channel. Call :meth:`step` once per tick after the LESO update."""

    def __init__(self, gains: SmcGains, b0: float, beta2: float, dt_s: float) -> None:
        self.g, self.b0, self.beta2, self.dt_s = gains, float(b0), float(beta2), float(dt_s)
        self.integral = 0.0
        self.sigma = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self.sigma = 0.0

    def step(
        self, e1: float, eps2: float, z3: float, eps1: float, xi_dd_ref: float, u_min: float, u_max: float
    ) -> tuple[float, float]:
        """(u saturated to [u_min, u_max], u before saturation)."""
        g = self.g
        s_e1 = sign(e1, g.boundary_layer_e1)
        candidate = self.integral + g.ks * s_e1 * self.dt_s
        u_raw = self._law(e1, eps2, z3, eps1, xi_dd_ref, candidate, s_e1)
        winding = (u_raw > u_max and candidate < self.integral) or (
            u_raw < u_min and candidate > self.integral
        )
        if winding:  # the integral would deepen the saturation: hold it
            u_raw = self._law(e1, eps2, z3, eps1, xi_dd_ref, self.integral, s_e1)
        else:
            self.integral = candidate
        return min(u_max, max(u_min, u_raw)), u_raw

    def _law(self, e1, eps2, z3, eps1, xi_dd_ref, integral, s_e1) -> float:
        g = self.g
        self.sigma = sigma = g.c0 * e1 + eps2 + integral
        v = -g.c0 * eps2 - g.k1 * sigma - g.k2 * sign(sigma, g.boundary_layer) - g.ks * s_e1 - z3 + xi_dd_ref
        if g.law == "paper":
            v -= self.beta2 * eps1
        return v / self.b0
