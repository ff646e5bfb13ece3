"""Linear extended state observer (paper eq. 6–9), discretised in the "current" form.

The channel model is ξ̇1 = ξ2, ξ̇2 = b0 u + ξ3, ξ̇3 = w (ξ3 the total disturbance). Each control
tick first predicts with the exact zero-order-hold discretisation of that model, driven by
the input actually applied over the last interval, then corrects with the new measurement:

    z̄ = Φ z + Γ u_applied,     z = z̄ + L (y − z̄1)

The gains place all three error poles at β = e^(−ω_o T), the image of the continuous design's
triple pole at −ω_o (eq. 9: β1..3 = 3ω_o, 3ω_o², ω_o³). Closed form (Miklosovic, Radke & Gao,
"Discrete implementation and generalization of the extended state observer", ACC 2006):

    l1 = 1 − β³,   l2 = 3 (1 − β)² (1 + β) / (2T),   l3 = (1 − β)³ / T²

Unlike forward Euler (unstable once ω_o T ≳ 0.8), this is stable for any ω_o T — at 1 Hz with
ω_o = 20 it is nearly dead-beat — and it uses the newest sample without a one-tick delay.

**Multi-rate.** When the measurement comes slower than the control ticks (GPS at 1 Hz under
50 Hz control), the observer predicts every tick with the input applied over it and corrects
only when a new sample arrives (``step(y, u, fresh=False)`` between samples). The estimation
error then evolves over the whole interval T_m since the last correction as e ← (I − L C) Φ(T_m) e,
whatever the inputs, so the correction uses the gains above designed for T_m (all poles at
e^(−ω_o T_m)); with a sample every tick T_m = T and nothing changes.
"""

from __future__ import annotations

import math


class Leso:
    """Third-order LESO for one channel at a fixed sample time ``dt_s``."""

    def __init__(self, omega_o: float, b0: float, dt_s: float) -> None:
        for name, value in (("omega_o", omega_o), ("b0", b0), ("dt_s", dt_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"LESO {name}: must be > 0, got {value!r}")
        self.omega_o, self.b0, self.dt_s = float(omega_o), float(b0), float(dt_s)
        self.pole = math.exp(-self.omega_o * self.dt_s)
        self.l1, self.l2, self.l3 = self.gains(1)
        self._gains = {1: (self.l1, self.l2, self.l3)}  # per interval in ticks
        # The continuous gains of eq. 9 (the paper's control law uses β2).
        self.beta1, self.beta2, self.beta3 = 3 * omega_o, 3 * omega_o**2, omega_o**3
        self.z1 = self.z2 = self.z3 = 0.0
        self.innovation = 0.0
        self.ticks_since_sample = 0  # ticks predicted since the last correction

    def gains(self, ticks: int) -> tuple[float, float, float]:
        """(l1, l2, l3) for a correction ``ticks`` control periods after the previous one."""
        T = ticks * self.dt_s
        beta = math.exp(-self.omega_o * T)
        return 1.0 - beta**3, 1.5 * (1.0 - beta) ** 2 * (1.0 + beta) / T, (1.0 - beta) ** 3 / (T * T)

    def reset(self, y: float, ydot: float = 0.0, disturbance: float = 0.0) -> None:
        self.z1, self.z2, self.z3 = float(y), float(ydot), float(disturbance)
        self.innovation = 0.0
        self.ticks_since_sample = 0

    def shift(self, delta: float) -> None:
        """Move the position estimate by ``delta`` (when the measured angle is re-wrapped)."""
        self.z1 += delta

    def step(self, y: float, u_applied: float, fresh: bool = True) -> None:
        """Advance one tick: ``u_applied`` is the input held over the interval just ended; ``y``
        corrects the prediction if it is a new sample (``fresh``), else it is not used."""
        T = self.dt_s
        z1 = self.z1 + T * self.z2 + 0.5 * T * T * (self.b0 * u_applied + self.z3)
        z2 = self.z2 + T * (self.b0 * u_applied + self.z3)
        self.ticks_since_sample += 1
        if not fresh:
            self.z1, self.z2 = z1, z2
            return
        n, self.ticks_since_sample = self.ticks_since_sample, 0
        if n == 1:
            l1, l2, l3 = self.l1, self.l2, self.l3
        else:
            if n not in self._gains:
                self._gains[n] = self.gains(n)
            l1, l2, l3 = self._gains[n]
        r = y - z1
        self.innovation = r
        self.z1 = z1 + l1 * r
        self.z2 = z2 + l2 * r
        self.z3 = self.z3 + l3 * r
