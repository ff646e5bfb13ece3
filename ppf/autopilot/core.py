"""The autopilot without sockets: the flight computer between its two links.

Owns the composition and the bookkeeping between the parts, nothing else:

- the :class:`~ppf.autopilot.flight.FlightComputer` (all the vehicle logic),
- the :class:`~ppf.autopilot.vehicle_link.VehicleLink` (telemetry in, a step per tick,
  actuator commands out) and the :class:`~ppf.autopilot.gcs_server.GcsServer` (the vehicle as
  a ground station sees it), which share the vehicle state, the link watchdog, the count of
  dropped messages and the STATUSTEXT queue;
- after each control step and each GCS message: what the flight computer said goes out as
  STATUSTEXT, and the mission item it flies becomes the stored mission's progress (reported
  with MISSION_CURRENT and MISSION_ITEM_REACHED, kept across a restart).

The process layer (:mod:`ppf.autopilot.app`) moves the bytes and logs them.
"""

from __future__ import annotations

from ppf.protocol import inbound
from ppf.protocol.modes import Mode

from .compiled import make_flight_computer
from .failsafe import LinkWatch
from .gcs_server import GcsServer
from .mission_server import MissionServer
from .params import Parameters
from .vehicle_link import AutopilotOptions, VehicleLink
from .vehicle_state import VehicleState

__all__ = ["Autopilot", "AutopilotOptions"]


class Autopilot:
    def __init__(
        self,
        params: Parameters | None = None,
        missions: MissionServer | None = None,
        options: AutopilotOptions | None = None,
    ) -> None:
        self.params = params or Parameters()
        self.missions = missions or MissionServer()
        self.fc = make_flight_computer(self.params.config)  # PPF_FLIGHT_COMPUTER=reference: the reference
        self.state = VehicleState()
        self.watch = LinkWatch()
        self.drops = inbound.Drops()  # every message dropped or refused, on either link
        self.gcs = GcsServer(self.fc, self.state, self.params, self.missions, self.watch, self.drops)
        self.vehicle = VehicleLink(
            self.fc, self.state, self.watch, self.gcs.say, options, self._collect, self.drops
        )

    @property
    def mode(self) -> Mode:
        return self.fc.mode

    def on_vehicle(self, msg, now_s: float | None = None) -> list:
        """One message from the vehicle; the messages for the vehicle."""
        return self.vehicle.on_message(msg, now_s)

    def on_gcs(self, msg, now_s: float) -> list:
        """One message from the GCS; the messages for the GCS."""
        out = self.gcs.on_message(msg, now_s)
        self._collect()
        return out

    def _collect(self) -> None:
        """What the flight computer did since the last call, passed on to the GCS side."""
        fc, gcs = self.fc, self.gcs
        for _, severity, text in fc.pop_events():
            gcs.say(severity, text)
        reached = fc.pop_reached()
        gcs.reached.update(reached)
        if fc.mission_item > self.missions.current and fc.mode is Mode.AUTO:
            self.missions.progress(fc.mission_item)
            gcs.stream_now("MISSION_CURRENT")
        gcs.command = self.vehicle.command
