"""Who is who on ppf's links: the (system id, component id) each process speaks as.

- The autopilot is the vehicle on the GCS link: sysid 1, compid 1 (MAV_COMP_ID_AUTOPILOT1;
  MAVSDK addresses missions to compid 1).
- The SITL (or a Pixhawk) is a flight controller on the vehicle link: also 1, 1.
- On the vehicle link the autopilot is a companion computer speaking as a ground station
  (255, 191): ArduPilot takes RC_CHANNELS_OVERRIDE only from its GCS sysid, 255.
- ``ppf gcs``, ``ppf fly`` and the tests are a ground station: 255, 190 (MAV_COMP_ID_MISSIONPLANNER).
"""

from __future__ import annotations

VEHICLE = (1, 1)
SYSID, COMPID = VEHICLE
COMPANION = (
    255,
    191,
)  # the autopilot on the vehicle link; also ppf replay's own ids (it sends only logged bytes)
GCS = (255, 190)
