"""One control channel: a LESO and a law (the sliding-mode controller or LADRC) around one
output, with the actuator's rate limit and the plant's modelled input lag.

The lateral channel's output is the payload heading (or course), its input δa ∈ [−1, 1]; the
longitudinal channel's output is the height above home, its input the thrust in units of
``thrust_unit_N``. The observer is fed the input the actuator really delivers: the command
after the rate limit, through a first-order model of the plant's response lag
(``docs/control.md``).
"""

from __future__ import annotations

import math

from .config import ChannelConfig, FlightConfig
from .control import Ladrc, Leso, SlidingMode


class Channel:
    """One control channel: LESO + law, with the applied input remembered for the observer."""

    def __init__(
        self, cfg: ChannelConfig, controller: str, dt_s: float, u_min: float, u_max: float, rate_max: float
    ) -> None:
        self.leso = Leso(cfg.omega_o, cfg.b0, dt_s)
        self.du_max = rate_max * dt_s
        self.lag_alpha = 1.0 if cfg.input_lag_s <= 0 else 1.0 - math.exp(-dt_s / cfg.input_lag_s)
        self.u_effective = 0.0
        if controller == "smc":
            self.law: SlidingMode | Ladrc = SlidingMode(cfg.smc, cfg.b0, self.leso.beta2, dt_s)
        else:
            self.law = Ladrc(cfg.ladrc, cfg.b0)
        self.u_min, self.u_max = u_min, u_max
        self.u_applied = 0.0
        self.e1 = self.u_raw = 0.0
        self.started = False

    def observe(self, y: float, fresh: bool = True) -> None:
        """One tick of the observer; ``y`` corrects it only if it is a new sample (``fresh``)."""
        if not self.started:
            if not fresh:
                return  # no sample yet to start from
            self.leso.reset(y)
            self.started = True
        else:
            # The observer's input is the applied input through the plant's modelled response lag.
            self.u_effective += self.lag_alpha * (self.u_applied - self.u_effective)
            self.leso.step(y, self.u_effective, fresh)

    def control(self, y: float, e1: float, ref_rate: float, ref_accel: float) -> float:
        eps2 = self.leso.z2 - ref_rate
        self.e1 = e1
        u, self.u_raw = self.law.step(
            e1, eps2, self.leso.z3, y - self.leso.z1, ref_accel, self.u_min, self.u_max
        )
        # Never ask for more than the actuator can do in one tick: then the observer's input is
        # what the actuator really delivers.
        u = min(self.u_applied + self.du_max, max(self.u_applied - self.du_max, u))
        self.u_applied = u
        return u

    def idle(self) -> None:
        self.u_applied = 0.0  # neutral: the actuator is assumed at rest when control begins
        self.e1 = self.u_raw = 0.0


def channels(c: FlightConfig) -> tuple[Channel, Channel]:
    """(lateral, longitudinal) channels for a configuration."""
    lateral = Channel(c.lateral, c.controller, c.dt_s, -1.0, 1.0, c.brake_rate_per_s)
    unit = c.thrust_unit_N
    longitudinal = Channel(
        c.longitudinal, c.controller, c.dt_s, 0.0, c.thrust_max_N / unit, c.thrust_rate_N_s / unit
    )
    return lateral, longitudinal
