"""Mission items on the wire, both ways: :class:`~ppf.missions.model.MissionItem` ↔
MISSION_ITEM_INT (latitude/longitude as 1e-7° integers) and the deprecated MISSION_ITEM (floats).

The ground station's transfers (``ppf.gcs.transfer``) and the vehicle's mission server
(``ppf.autopilot.mission_server``) both use these, so an item reads back as it was sent.
"""

from __future__ import annotations

import math

from ppf.missions.model import MissionItem

from .dialect import mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def item_message(
    target: tuple[int, int], seq: int, item: MissionItem, current: int = 0, integer: bool = True
):
    """MISSION_ITEM_INT (``integer``) or MISSION_ITEM for ``item`` at ``seq``, addressed to ``target``."""
    if integer:  # an item without a position (NaN from a plan file's null) has 0, 0 on the wire
        x, y = (round(v * 1e7) if math.isfinite(v) else 0 for v in (item.x, item.y))
        cls = mavlink.MAVLink_mission_item_int_message
    else:
        x, y = item.x, item.y
        cls = mavlink.MAVLink_mission_item_message
    return cls(
        *target, seq, item.frame, item.command, current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, x, y, item.z, MISSION,
    )  # fmt: skip


def item_from_message(msg) -> MissionItem:
    """The item a MISSION_ITEM_INT or MISSION_ITEM carries (not yet validated)."""
    scale = 1e7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
    return MissionItem(
        int(msg.command), msg.x / scale, msg.y / scale, float(msg.z), int(msg.frame),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), int(msg.autocontinue),
    )  # fmt: skip


def result_name(code: int) -> str:
    """A MAV_MISSION_RESULT's name, e.g. ``"MAV_MISSION_INVALID_PARAM7"``."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {code}"
