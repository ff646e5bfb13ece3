"""The lockstep protocol's one signal besides the bundle and its answer: a tick held on purpose.

A lockstep autopilot that holds a tick (``ppf autopilot --wait-for-auto``: the first one, until a
mission starts) answers that tick's bundle — and each time it is re-sent — with a HEARTBEAT of
its own instead of actuator commands: a companion computer's (MAV_TYPE_ONBOARD_CONTROLLER,
MAV_AUTOPILOT_INVALID, no mode flags) in MAV_STATE_STANDBY. The SITL, which waits for the
answer, can then tell a hold from an autopilot that does not answer (docs/mavlink.md §3.6).
A flight controller ignores a companion's heartbeat.
"""

from __future__ import annotations

from ppf.protocol.dialect import mavlink


def holding_heartbeat():
    """The autopilot's answer to a bundle whose tick it holds on purpose."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_STANDBY, 3
    )


def is_holding(msg) -> bool:
    """Whether ``msg`` is :func:`holding_heartbeat`'s: the tick is held on purpose."""
    return (
        msg.get_type() == "HEARTBEAT"
        and msg.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        and msg.system_status == mavlink.MAV_STATE_STANDBY
    )
