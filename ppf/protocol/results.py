"""Refusals: a request the vehicle will not carry out, as an exception carrying its MAV_RESULT.

The flight computer and the GCS-link server raise these; the server answers the COMMAND_ACK
with :attr:`Refused.result` and says :func:`str` of it in a STATUSTEXT, so the reason and the
result travel together instead of being guessed from the text. A mission that cannot be flown
is :class:`ppf.missions.model.MissionError`, which carries its MAV_MISSION_RESULT the same way.
"""

from __future__ import annotations

from .dialect import mavlink


class Refused(Exception):
    """Not now (MAV_RESULT_TEMPORARILY_REJECTED): the same request may succeed later, e.g. once
    the vehicle has a position."""

    result = mavlink.MAV_RESULT_TEMPORARILY_REJECTED


class Denied(Refused):
    """Never, as asked (MAV_RESULT_DENIED): e.g. a mode this vehicle does not have."""

    result = mavlink.MAV_RESULT_DENIED


class Unsupported(Refused):
    """A command this vehicle does not know (MAV_RESULT_UNSUPPORTED)."""

    result = mavlink.MAV_RESULT_UNSUPPORTED
