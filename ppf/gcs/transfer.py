"""The GCS side of the MAVLink mission protocol, as pure state machines.

Owns mission upload (MISSION_COUNT → answer each MISSION_REQUEST_INT / MISSION_REQUEST with
the item → MISSION_ACK) and download (MISSION_REQUEST_LIST → MISSION_COUNT → request each
item, with retries → send MISSION_ACK). Messages in, messages out, the wall clock passed in:
``ppf fly`` and the ground station drive the same objects, and tests drive them directly.

Timing (docs/mavlink.md §7.1) is a standard retrying GCS's, QGroundControl's and the MAVLink
mission protocol's recommendation: every wait is ``TIMEOUT_S`` (1.5 s), after which the last
message is sent again, up to ``RETRIES`` (5) times; the count restarts with each answer. An
upload is paced by the vehicle (it asks for each item and asks again when one is lost), so
the GCS only waits; a download is paced by the GCS, which asks again for an item after
``ITEM_TIMEOUT_S`` (250 ms), as QGroundControl does.
"""

from __future__ import annotations

from collections.abc import Sequence

from ppf.missions.model import MissionItem
from ppf.protocol.dialect import mavlink
from ppf.protocol.ids import GCS, VEHICLE
from ppf.protocol.missions import MISSION, item_from_message, item_message, result_name

TIMEOUT_S = 1.5  # a wait for an answer, before the last message goes again
ITEM_TIMEOUT_S = 0.25  # a download's wait for the item it asked for
RETRIES = 5


class _Transfer:
    def __init__(self, target: tuple[int, int], me: tuple[int, int] = GCS) -> None:
        self.target, self.me = target, me
        self.done = False
        self.error: str | None = None
        self.deadline_s = 0.0
        self.timeout_s = TIMEOUT_S  # the wait that applies to the last message sent
        self.retries = 0
        self.last: list = []

    def _from_target(self, msg) -> bool:
        """From the vehicle, and for us: an answer the vehicle sends another ground station (a
        stranger's refused write, heard on a shared radio) is not an answer to ours."""
        if (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
            return False
        to = (getattr(msg, "target_system", 0), getattr(msg, "target_component", 0))
        return to[0] in (0, self.me[0]) and to[1] in (0, self.me[1])

    def _fail(self, text: str) -> list:
        self.done, self.error = True, text
        return []

    def poll(self, now_s: float) -> list:
        """Re-send after a timeout; gives up after the retries."""
        if self.done or now_s < self.deadline_s:
            return []
        if self.retries >= RETRIES:
            return self._fail(f"no answer from the vehicle after {RETRIES} retries")
        self.retries += 1
        self.deadline_s = now_s + self.timeout_s
        return list(self.last)


class MissionUpload(_Transfer):
    """Upload ``items`` to ``target`` = (sysid, compid). Check :attr:`done` and :attr:`error`."""

    def __init__(
        self, items: Sequence[MissionItem], target: tuple[int, int] = VEHICLE, me: tuple[int, int] = GCS
    ) -> None:
        super().__init__(target, me)
        self.items = list(items)
        self.sent: set[int] = set()

    @property
    def progress(self) -> float:
        return 1.0 if not self.items else len(self.sent) / len(self.items)

    def start(self, now_s: float) -> list:
        self.last = [mavlink.MAVLink_mission_count_message(*self.target, len(self.items), MISSION)]
        self.deadline_s = now_s + TIMEOUT_S
        return list(self.last)

    def handle(self, msg, now_s: float) -> list:
        if self.done or not self._from_target(msg):
            return []
        kind = msg.get_type()
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if getattr(msg, "mission_type", MISSION) != MISSION:
                return []
            if not 0 <= msg.seq < len(self.items):
                return self._fail(f"the vehicle asked for item {msg.seq} of {len(self.items)}")
            self.sent.add(msg.seq)
            reply = item_message(self.target, msg.seq, self.items[msg.seq], 0, kind == "MISSION_REQUEST_INT")
            self.last, self.retries = [reply], 0  # the last item goes again if the ACK is lost
            self.deadline_s = now_s + TIMEOUT_S  # the vehicle times the items; we wait
            return [reply]
        if kind == "MISSION_ACK" and getattr(msg, "mission_type", MISSION) == MISSION:
            if (
                msg.type == mavlink.MAV_MISSION_ACCEPTED
                and self.items
                and len(self.items) - 1 not in self.sent
            ):
                return []  # not ours: a repeat of the previous upload's ACK, before we sent our last item
            self.done = True
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self.error = f"the vehicle refused the mission: {result_name(msg.type)}"
        return []


class MissionDownload(_Transfer):
    """Download the mission from ``target``; :attr:`items` when :attr:`done` without error."""

    def __init__(self, target: tuple[int, int] = VEHICLE, me: tuple[int, int] = GCS) -> None:
        super().__init__(target, me)
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self.current = 0

    def start(self, now_s: float) -> list:
        self.last = [mavlink.MAVLink_mission_request_list_message(*self.target, MISSION)]
        self.deadline_s = now_s + TIMEOUT_S
        return list(self.last)

    def _request_next(self, now_s: float) -> list:
        if self.count is not None and len(self.items) >= self.count:
            self.done = True
            return [mavlink.MAVLink_mission_ack_message(*self.target, mavlink.MAV_MISSION_ACCEPTED, MISSION)]
        self.last = [mavlink.MAVLink_mission_request_int_message(*self.target, len(self.items), MISSION)]
        self.timeout_s, self.retries = ITEM_TIMEOUT_S, 0
        self.deadline_s = now_s + ITEM_TIMEOUT_S
        return list(self.last)

    def handle(self, msg, now_s: float) -> list:
        if self.done or not self._from_target(msg) or getattr(msg, "mission_type", MISSION) != MISSION:
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT" and self.count is None:
            self.count = msg.count
            return self._request_next(now_s)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.seq == len(self.items):
            self.items.append(item_from_message(msg))
            if msg.current:
                self.current = msg.seq
            return self._request_next(now_s)
        if kind == "MISSION_ACK" and msg.type != mavlink.MAV_MISSION_ACCEPTED:
            return self._fail(f"the vehicle refused the download: {result_name(msg.type)}")
        return []
