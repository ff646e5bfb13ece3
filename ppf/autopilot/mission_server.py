"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

Owns the stored mission (items, current item) and the transfers: upload (MISSION_COUNT →
MISSION_REQUEST_INT per item → MISSION_ACK), download (MISSION_REQUEST_LIST → MISSION_COUNT →
items on request), clear, set-current, and the persistence file. Messages in, messages out;
the wall clock is passed in (``now_s``) for the upload's per-item timeout: 250 ms, 5 retries
(the MAVLink mission protocol's; docs/mavlink.md §7.1), then the transfer is cancelled.

Atomicity: a new mission replaces the stored one only when every item arrived and the whole
mission converts to a path; any error is ACKed with its MAV_MISSION_RESULT and the old
mission stays. count = 0 clears. Out-of-order or duplicate items are answered by requesting
the expected item again. The deprecated MISSION_REQUEST / MISSION_ITEM (float coordinates)
are answered too.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.model import MissionError, MissionItem, mission_path
from ppf.protocol.dialect import mavlink
from ppf.protocol.missions import MISSION, item_from_message, item_message

ITEM_TIMEOUT_S = 0.25
ITEM_RETRIES = 5
MAX_ITEMS = 1000


@dataclass
class _Upload:
    system: int
    component: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    requested_at_s: float = 0.0
    retries: int = 0


class MissionServer:
    """Stored mission + transfer state. Call :meth:`handle` per mission message and
    :meth:`poll` regularly; both return the messages to send. :attr:`events` collects what
    happened for the caller ("uploaded", "cleared", "current") and one-line :attr:`notes`."""

    def __init__(self, path: Path | None = None, home: Home | None = None) -> None:
        self.path = path
        self.home = home or DEFAULT_HOME  # only used to check that a mission converts to a path
        self.items: list[MissionItem] = []
        self.current = 0
        self.upload: _Upload | None = None
        self.completed: tuple[int, int, int] | None = None  # (sysid, compid, count) of the last upload
        self.events: list[str] = []
        self.notes: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for the GCS
        if path is not None and path.exists():
            self._load(path)

    # ---- persistence ---------------------------------------------------------------------------

    def _save(self) -> None:
        if self.path is None:
            return
        data = {"current": self.current, "items": [asdict(i) for i in self.items]}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
            os.replace(tmp, self.path)  # atomic: a crash leaves the old mission or the new one
        except OSError as exc:  # the mission still flies; only the copy on disk is stale
            self.notes.append((mavlink.MAV_SEVERITY_WARNING, f"mission not saved to {self.path}: {exc}"))

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            items = [MissionItem(**d) for d in data["items"]]
            for seq, item in enumerate(items):
                item.validate(seq)
            current = int(data.get("current", 0))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"stored mission {path} unreadable ({exc}): starting with none",
                )
            )
            return
        self.items, self.current = items, current if 0 <= current < max(1, len(items)) else 0
        self.notes.append((mavlink.MAV_SEVERITY_INFO, f"stored mission loaded: {len(items)} items"))

    # ---- public operations ---------------------------------------------------------------------

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            return False
        self.current = seq
        self._save()
        self.events.append("current")
        return True

    def progress(self, seq: int) -> None:
        """The vehicle is flying item ``seq`` now (not a GCS's request): kept across a restart,
        so AUTO after a reboot resumes there."""
        if 0 <= seq < len(self.items) and seq != self.current:
            self.current = seq
            self._save()

    def clear(self) -> None:
        self.items, self.current, self.upload = [], 0, None
        self._save()
        self.events.append("cleared")

    # ---- protocol ------------------------------------------------------------------------------

    def handle(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        handler = getattr(self, "_on_" + kind.lower(), None)
        return handler(msg, now_s) if handler else []

    def poll(self, now_s: float) -> list:
        up = self.upload
        if up is None or now_s - up.requested_at_s < ITEM_TIMEOUT_S:
            return []
        if up.retries >= ITEM_RETRIES:
            self.upload = None
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"mission upload cancelled: item {len(up.items)} never arrived",
                )
            )
            return [self._ack(up.system, up.component, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
        up.retries += 1
        return [self._request(up, now_s)]

    def _ack(self, system: int, component: int, result: int, mission_type: int = MISSION):
        return mavlink.MAVLink_mission_ack_message(system, component, result, mission_type)

    def _request(self, up: _Upload, now_s: float):
        up.requested_at_s = now_s
        return mavlink.MAVLink_mission_request_int_message(up.system, up.component, len(up.items), MISSION)

    def _on_mission_count(self, msg, now_s: float) -> list:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:  # no fence or rally points: accept an empty one only
            result = mavlink.MAV_MISSION_ACCEPTED if msg.count == 0 else mavlink.MAV_MISSION_UNSUPPORTED
            return [self._ack(*src, result, mission_type)]
        if msg.count == 0:
            self.clear()
            return [self._ack(*src, mavlink.MAV_MISSION_ACCEPTED)]
        if self.upload is not None and src != (self.upload.system, self.upload.component):
            return [self._ack(*src, mavlink.MAV_MISSION_DENIED)]  # another GCS is uploading
        if msg.count > MAX_ITEMS:
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"mission upload refused: {msg.count} items (at most {MAX_ITEMS})",
                )
            )
            return [self._ack(*src, mavlink.MAV_MISSION_NO_SPACE)]
        self.upload = _Upload(*src, msg.count)  # a new count restarts any transfer in progress
        return [self._request(self.upload, now_s)]

    def _on_mission_item_int(self, msg, now_s: float) -> list:
        return self._item(msg, now_s)

    def _on_mission_item(self, msg, now_s: float) -> list:
        return self._item(msg, now_s)

    def _item(self, msg, now_s: float) -> list:
        up = self.upload
        if getattr(msg, "mission_type", MISSION) != MISSION:
            return []
        if up is None:
            # The last item again after we accepted: our ACK was lost, so say it again.
            done = self.completed
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if done is not None and src == done[:2] and msg.seq == done[2] - 1:
                return [self._ack(*src, mavlink.MAV_MISSION_ACCEPTED)]
            return []
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (up.system, up.component):
            return []  # another GCS's item: not part of this transfer
        if msg.seq != len(up.items):  # duplicate or out of order: ask again for the one we need
            return [self._request(up, now_s)]
        item = item_from_message(msg)
        try:
            item.validate(msg.seq)
        except MissionError as exc:
            return self._refuse(up, exc)
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return [self._request(up, now_s)]
        try:
            mission_path(up.items, self.home)  # the whole mission must make a flyable path
        except MissionError as exc:
            return self._refuse(up, exc)
        self.items, self.current, self.upload = up.items, 0, None
        self.completed = (up.system, up.component, up.count)
        self._save()
        self.events.append("uploaded")
        self.notes.append((mavlink.MAV_SEVERITY_INFO, f"mission accepted: {len(self.items)} items"))
        return [self._ack(up.system, up.component, mavlink.MAV_MISSION_ACCEPTED)]

    def _refuse(self, up: _Upload, exc: MissionError) -> list:
        self.upload = None
        self.notes.append(
            (mavlink.MAV_SEVERITY_WARNING, f"mission upload refused, previous mission kept: {exc}")
        )
        return [self._ack(up.system, up.component, exc.result)]

    def _on_mission_request_list(self, msg, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        count = len(self.items) if mission_type == MISSION else 0
        return [
            mavlink.MAVLink_mission_count_message(
                msg.get_srcSystem(), msg.get_srcComponent(), count, mission_type
            )
        ]

    def _on_mission_request_int(self, msg, now_s: float) -> list:
        return self._send_item(msg, integer=True)

    def _on_mission_request(self, msg, now_s: float) -> list:
        return self._send_item(msg, integer=False)

    def _send_item(self, msg, integer: bool) -> list:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if getattr(msg, "mission_type", MISSION) != MISSION or not 0 <= msg.seq < len(self.items):
            return [
                self._ack(*src, mavlink.MAV_MISSION_INVALID_SEQUENCE, getattr(msg, "mission_type", MISSION))
            ]
        return [item_message(src, msg.seq, self.items[msg.seq], int(msg.seq == self.current), integer)]

    def _on_mission_ack(self, msg, now_s: float) -> list:
        return []  # the end of a download: nothing to do

    def _on_mission_clear_all(self, msg, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            self.clear()
        return [
            self._ack(msg.get_srcSystem(), msg.get_srcComponent(), mavlink.MAV_MISSION_ACCEPTED, mission_type)
        ]

    def _on_mission_set_current(self, msg, now_s: float) -> list:
        if not self.set_current(msg.seq):
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"set current: item {msg.seq} is not in the mission ({len(self.items)} items)",
                )
            )
        return [self.mission_current()]

    def mission_current(self):
        total = len(self.items)
        return mavlink.MAVLink_mission_current_message(self.current, total)
