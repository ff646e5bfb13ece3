"""The topics of ppf's MCAP logs: one name per stream, for the writers and every reader.

- ``/mavlink/{link}/{in|out}``: each MAVLink frame received or sent on a link (``vehicle`` or
  ``gcs``), its exact bytes; ``/mavlink/{link}/{in|out}/{MESSAGE}``: the same frame decoded.
- The SITL's truth: the state of both bodies with wind and actuators per tick, joint loads and
  line tension, the track (foxglove.LocationFix), its events.
- The autopilot's controller internals per control step, its track, what it says
  (STATUSTEXT, as foxglove.Log) and its mission (foxglove.GeoJSON); the SITL's events as
  foxglove.Log too.
"""

from __future__ import annotations

VEHICLE_LINK, GCS_LINK = "vehicle", "gcs"

SITL_TRUTH = "/sitl/truth"
SITL_LOADS = "/sitl/loads"
SITL_TRACK = "/sitl/track"
SITL_EVENTS = "/sitl/events"
SITL_LOG = "/sitl/log"
AUTOPILOT_INTERNALS = "/autopilot/internals"
AUTOPILOT_TRACK = "/autopilot/track"
AUTOPILOT_LOG = "/autopilot/log"
AUTOPILOT_MISSION = "/autopilot/mission"


def mavlink_topic(link: str, direction: str, message: str | None = None) -> str:
    """``/mavlink/gcs/out`` (raw frames), or ``/mavlink/gcs/out/HEARTBEAT`` (decoded)."""
    if not isinstance(link, str) or not link or "/" in link:
        raise ValueError(f"link must be a non-empty name without '/', got {link!r}")
    if direction not in ("in", "out"):
        raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
    base = f"/mavlink/{link}/{direction}"
    return base if message is None else f"{base}/{message}"


# What a ground station saw of the vehicle (an autopilot's log), and what a vehicle sent its
# autopilot (a SITL's log): the frames ``ppf replay`` plays, tried in this order.
GCS_OUT = mavlink_topic(GCS_LINK, "out")
GCS_IN = mavlink_topic(GCS_LINK, "in")
VEHICLE_OUT = mavlink_topic(VEHICLE_LINK, "out")
VEHICLE_IN = mavlink_topic(VEHICLE_LINK, "in")
