"""The GCS side of the MAVLink mission protocol, as pure state machines.

Owns mission upload (MISSION_COUNT → answer each MISSION_REQUEST_INT / MISSION_REQUEST with
the item → MISSION_ACK) and download (MISSION_REQUEST_LIST → MISSION_COUNT → request each
item, with retries → send MISSION_ACK). Messages in, messages out, the wall clock passed in:
``ppf fly`` and the ground station drive the same objects, and tests drive them directly.

Timeouts follow mavlink.md: 1.5 s for the first answer, 250 ms per item, 5 retries.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink

from ppf.missions.model import MissionItem

FIRST_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
RETRIES = 5
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
RESULT_NAMES = {code: entry.name for code, entry in mavlink.enums["MAV_MISSION_RESULT"].items()}


def result_name(code: int) -> str:
    return RESULT_NAMES.get(code, f"MAV_MISSION_RESULT {code}")


def item_int_message(target: tuple[int, int], seq: int, item: MissionItem, current: int = 0):
    return mavlink.MAVLink_mission_item_int_message(
        *target, seq, item.frame, item.command, current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4,
        round(item.x * 1e7), round(item.y * 1e7), item.z, MISSION,
    )  # fmt: skip


def item_from_message(msg) -> MissionItem:
    scale = 1e7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
    return MissionItem(
        int(msg.command), msg.x / scale, msg.y / scale, float(msg.z), int(msg.frame),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), int(msg.autocontinue),
    )  # fmt: skip


class _Transfer:
    def __init__(self, target: tuple[int, int]) -> None:
        self.target = target
        self.done = False
        self.error: str | None = None
        self.deadline_s = 0.0
        self.retries = 0
        self.last: list = []

    def _from_target(self, msg) -> bool:
        return (msg.get_srcSystem(), msg.get_srcComponent()) == self.target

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
        self.deadline_s = now_s + ITEM_TIMEOUT_S
        return list(self.last)


class MissionUpload(_Transfer):
    """Upload ``items`` to ``target`` = (sysid, compid). Check :attr:`done` and :attr:`error`."""

    def __init__(self, items: Sequence[MissionItem], target: tuple[int, int] = (1, 1)) -> None:
        super().__init__(target)
        self.items = list(items)
        self.sent: set[int] = set()

    @property
    def progress(self) -> float:
        return 1.0 if not self.items else len(self.sent) / len(self.items)

    def start(self, now_s: float) -> list:
        self.last = [mavlink.MAVLink_mission_count_message(*self.target, len(self.items), MISSION)]
        self.deadline_s = now_s + FIRST_TIMEOUT_S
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
            if kind == "MISSION_REQUEST_INT":
                reply = item_int_message(self.target, msg.seq, self.items[msg.seq])
            else:
                i = self.items[msg.seq]
                reply = mavlink.MAVLink_mission_item_message(
                    *self.target, msg.seq, i.frame, i.command, 0, i.autocontinue,
                    i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z, MISSION,
                )  # fmt: skip
            self.last, self.retries = [reply], 0
            self.deadline_s = now_s + FIRST_TIMEOUT_S  # the vehicle times the items; we wait
            return [reply]
        if kind == "MISSION_ACK" and getattr(msg, "mission_type", MISSION) == MISSION:
            self.done = True
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self.error = f"the vehicle refused the mission: {result_name(msg.type)}"
        return []


class MissionDownload(_Transfer):
    """Download the mission from ``target``; :attr:`items` when :attr:`done` without error."""

    def __init__(self, target: tuple[int, int] = (1, 1)) -> None:
        super().__init__(target)
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self.current = 0

    def start(self, now_s: float) -> list:
        self.last = [mavlink.MAVLink_mission_request_list_message(*self.target, MISSION)]
        self.deadline_s = now_s + FIRST_TIMEOUT_S
        return list(self.last)

    def _request_next(self, now_s: float) -> list:
        if self.count is not None and len(self.items) >= self.count:
            self.done = True
            return [mavlink.MAVLink_mission_ack_message(*self.target, mavlink.MAV_MISSION_ACCEPTED, MISSION)]
        self.last = [mavlink.MAVLink_mission_request_int_message(*self.target, len(self.items), MISSION)]
        self.deadline_s, self.retries = now_s + ITEM_TIMEOUT_S, 0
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
