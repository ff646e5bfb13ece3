"""Actuator backends: how a :class:`~autopilot.flight.Command` goes out on the vehicle link.

Owns the mapping from brake deflections and thrust to each backend's message fields. Pure
functions of the command, so the in-process experiments can apply the very numbers a link
carries. ``sitl``: HIL_ACTUATOR_CONTROLS controls[0..2] = left brake, right brake, throttle
(thrust / thrust_max), each in 0..1; controls[3..15] = 0.
"""

from __future__ import annotations

import math

from ..flight import Command


def hil_controls(command: Command, thrust_max_N: float) -> list[float]:
    """The 16 HIL_ACTUATOR_CONTROLS values for ``command`` (never NaN, always within 0..1)."""
    values = (command.delta_left, command.delta_right, command.thrust_N / thrust_max_N)
    safe = [min(1.0, max(0.0, v)) if math.isfinite(v) else 0.0 for v in values]
    return safe + [0.0] * 13
