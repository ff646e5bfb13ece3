"""The MAVLink dialect ppf speaks: MAVLink 2 framing, the messages of common.xml.

Every ppf module takes ``mavlink`` from here. The version is chosen by importing pymavlink's
generated v2.0 module directly; nothing is set in the environment (pymavlink's ``mavutil`` reads
``MAVLINK20`` at import time, which made the choice depend on which module happened to be
imported first). :func:`parser` is the one way to decode bytes; :class:`ppf.transport.Link`
gives its connections the same parser. A MAVLink 2 parser reads MAVLink 1 frames too.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["enum_name", "mavlink", "message_name", "parser", "republish"]


def parser(system: int = 0, component: int = 0) -> mavlink.MAVLink:
    """A MAVLink 2 parser/packer that skips garbage (robust parsing) instead of raising on it."""
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.robust_parsing = True
    return mav


def enum_name(enum: str, value: int, prefix: str | None = None) -> str:
    """``value``'s name in common.xml's ``enum`` without its prefix, e.g.
    ``enum_name("MAV_CMD", 176)`` → ``"DO_SET_MODE"``; the number itself if it has none."""
    entry = mavlink.enums.get(enum, {}).get(value)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return str(value)
    return entry.name.removeprefix(enum + "_" if prefix is None else prefix)


def message_name(msg_id: float) -> str | None:
    """The name of common.xml's message ``msg_id`` (e.g. 242 → ``"HOME_POSITION"``), or None
    for a number that is no message of the dialect (or not a whole finite number)."""
    if not (isinstance(msg_id, int) or (math.isfinite(msg_id) and msg_id == int(msg_id))):
        return None
    cls = mavlink.mavlink_map.get(int(msg_id))
    return cls.msgname if cls is not None else None


def republish(msg):
    """A copy of a received message, to send under this process's own sysid/compid."""
    fields = {k: v for k, v in msg.to_dict().items() if k != "mavpackettype"}
    return type(msg)(**fields)
