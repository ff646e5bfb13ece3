"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

Owns the stored mission (items, current item) and the transfers: upload (MISSION_COUNT →
MISSION_REQUEST_INT per item → MISSION_ACK), download (MISSION_REQUEST_LIST → MISSION_COUNT →
items on request), clear, set-current, and the persistence file. Messages in, messages out;
the wall clock is passed in (``now_s``) for the upload's timing (docs/mavlink.md §7.1), which is
PX4's mission manager's:

- while it waits for an item, the vehicle asks for it again every ``REQUEST_INTERVAL_S``
  (250 ms), for as long as the uploading GCS keeps talking;
- only after ``PROTOCOL_TIMEOUT_S`` (5 s) without a MISSION_COUNT or item from that GCS is the
  upload cancelled (MISSION_ACK OPERATION_CANCELLED and one WARNING).

So a 200-item upload over a radio that loses a third of the frames each way goes through,
however long it takes, and a GCS that has vanished is given up 5 s after its last word.

A MISSION_COUNT from the uploading GCS during its upload: the same count before any item has
arrived is that GCS repeating itself (our first request was lost), so the expected item is
asked for again and the transfer goes on; any other count, or the same count once items have
arrived, is a new upload and starts again from item 0 (never a mix of two missions). Another
GCS's count is DENIED.

Atomicity: a new mission replaces the stored one only when every item arrived and the whole
mission converts to a path; any error is ACKed with its MAV_MISSION_RESULT and the old
mission stays. count = 0 clears. Out-of-order or duplicate items are answered by requesting
the expected item again. How the last upload ended is kept: its GCS sending its last item
again (it missed our ACK) gets the same ACK again. After an upload on which frames were lost
(a request had to be repeated), the ACCEPTED is also sent ``ACK_REPEATS`` more times,
``REQUEST_INTERVAL_S`` apart, until that GCS says anything else. The deprecated
MISSION_REQUEST / MISSION_ITEM (float coordinates) are answered too.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ppf.missions.geo import DEFAULT_HOME, Home
from ppf.missions.model import (
    DO_CHANGE_SPEED,
    MAX_ITEMS,
    NAV_TAKEOFF,
    SPEED_NOTE,
    MissionError,
    MissionItem,
    items_said,
    mission_path,
)
from ppf.protocol.dialect import mavlink
from ppf.protocol.missions import MISSION, item_from_message, item_message

REQUEST_INTERVAL_S = 0.25  # an item not yet here is asked for again this often (PX4: 250 ms)
PROTOCOL_TIMEOUT_S = 5.0  # an upload whose GCS says nothing of it for this long is cancelled (PX4: 5 s)
ACK_REPEATS = 2  # the final ACCEPTED of an upload that lost frames is sent this many more times


@dataclass
class _Upload:
    system: int
    component: int
    count: int
    heard_at_s: float  # the last MISSION_COUNT or item of this transfer from its GCS
    items: list[MissionItem] = field(default_factory=list)
    requested_at_s: float = 0.0  # the last request sent
    re_requests: int = 0  # requests sent again (a timeout, a repeated count, an item out of order)


@dataclass
class _Outcome:
    """How the last upload ended, for its GCS: it sends an item of ``seqs`` again when it missed
    our ACK, and gets the same ACK again."""

    system: int
    component: int
    seqs: frozenset[int]  # the items a GCS that missed the ACK sends again
    result: int  # the MAV_MISSION_RESULT answered
    repeats_left: int = 0  # unasked ACKs still to send (ACCEPTED on a lossy link only)
    next_repeat_s: float = math.inf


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
        self.outcome: _Outcome | None = None  # how the last upload ended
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
        self.notes.append((mavlink.MAV_SEVERITY_INFO, f"stored mission loaded: {items_said(len(items))}"))
        self._item_notes()

    def _item_notes(self) -> None:
        """Say once per mission how the items that are not legs are flown."""
        commands = {i.command for i in self.items}
        if DO_CHANGE_SPEED in commands:
            self.notes.append((mavlink.MAV_SEVERITY_INFO, SPEED_NOTE))
        if NAV_TAKEOFF in commands:
            self.notes.append(
                (mavlink.MAV_SEVERITY_INFO, "NAV_TAKEOFF flown as a climb to its altitude (already flying)")
            )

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
        done = self.outcome
        if (
            done is not None
            and (msg.get_srcSystem(), msg.get_srcComponent()) == (done.system, done.component)
            and kind not in ("MISSION_ITEM_INT", "MISSION_ITEM")
        ):
            done.repeats_left = 0  # the GCS has moved on: it needs our ACK no more
        handler = getattr(self, "_on_" + kind.lower(), None)
        return handler(msg, now_s) if handler else []

    def poll(self, now_s: float) -> list:
        """Requests asked again, the upload's cancellation after the protocol timeout, and the
        final ACK's repeats; call it often (the autopilot: every loop, at least 50 Hz)."""
        out: list = []
        done = self.outcome
        if done is not None and done.repeats_left > 0 and now_s >= done.next_repeat_s:
            done.repeats_left -= 1
            done.next_repeat_s = now_s + REQUEST_INTERVAL_S
            out.append(self._ack(done.system, done.component, done.result))
        up = self.upload
        if up is None:
            return out
        if now_s - up.heard_at_s >= PROTOCOL_TIMEOUT_S:
            self.upload = None
            seq = len(up.items)
            self.outcome = _Outcome(
                up.system, up.component, frozenset({seq - 1, seq}), mavlink.MAV_MISSION_OPERATION_CANCELLED
            )
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"mission upload cancelled: nothing from the GCS for {PROTOCOL_TIMEOUT_S:g} s, "
                    f"item {seq} of {up.count} never arrived; previous mission kept",
                )
            )
            return [*out, self._ack(up.system, up.component, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
        if now_s - up.requested_at_s >= REQUEST_INTERVAL_S:
            up.re_requests += 1
            out.append(self._request(up, now_s))
        return out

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
        up = self.upload
        if up is not None and src != (up.system, up.component):
            return [self._ack(*src, mavlink.MAV_MISSION_DENIED)]  # another GCS is uploading
        if up is not None and msg.count == up.count and not up.items:
            # The uploading GCS sending its count again before any item: it has not heard our
            # request. Ask again; starting over would gain nothing and lose the timing.
            up.heard_at_s = now_s
            up.re_requests += 1
            return [self._request(up, now_s)]
        self.upload = None  # any other count from it is a new upload: what arrived so far is dropped
        if self.outcome is not None and src == (self.outcome.system, self.outcome.component):
            self.outcome = None
        if msg.count > MAX_ITEMS:
            self.notes.append(
                (
                    mavlink.MAV_SEVERITY_WARNING,
                    f"mission upload refused: {msg.count} items (at most {MAX_ITEMS})",
                )
            )
            return [self._ack(*src, mavlink.MAV_MISSION_NO_SPACE)]
        self.upload = _Upload(*src, msg.count, heard_at_s=now_s)
        return [self._request(self.upload, now_s)]

    def _on_mission_item_int(self, msg, now_s: float) -> list:
        return self._item(msg, now_s)

    def _on_mission_item(self, msg, now_s: float) -> list:
        return self._item(msg, now_s)

    def _item(self, msg, now_s: float) -> list:
        if getattr(msg, "mission_type", MISSION) != MISSION:
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self.upload
        if up is None or src != (up.system, up.component):
            return self._say_again(src, msg.seq, now_s)
        up.heard_at_s = now_s
        if msg.seq != len(up.items):  # duplicate or out of order: ask again for the one we need
            up.re_requests += 1
            return [self._request(up, now_s)]
        item = item_from_message(msg)
        try:
            item.validate(msg.seq)
        except MissionError as exc:
            return self._refuse(up, msg.seq, exc)
        up.items.append(item)
        if len(up.items) < up.count:
            return [self._request(up, now_s)]
        try:
            mission_path(up.items, self.home)  # the whole mission must make a flyable path
        except MissionError as exc:
            return self._refuse(up, msg.seq, exc)
        self.items, self.current, self.upload = up.items, 0, None
        repeats = ACK_REPEATS if up.re_requests else 0  # frames were lost: the ACK may be too
        self.outcome = _Outcome(
            up.system, up.component, frozenset({up.count - 1}), mavlink.MAV_MISSION_ACCEPTED,
            repeats, now_s + REQUEST_INTERVAL_S,
        )  # fmt: skip
        self._save()
        self.events.append("uploaded")
        self.notes.append((mavlink.MAV_SEVERITY_INFO, f"mission accepted: {items_said(len(self.items))}"))
        self._item_notes()
        return [self._ack(up.system, up.component, mavlink.MAV_MISSION_ACCEPTED)]

    def _say_again(self, src: tuple[int, int], seq: int, now_s: float) -> list:
        """An item outside any transfer of its sender's: if it is the last one of the upload
        that sender finished, our ACK was lost, so say it again (and, for an ACCEPTED, repeat it
        unasked as after a lossy upload). Anything else is ignored (another GCS's item is not
        part of this transfer)."""
        done = self.outcome
        if done is None or src != (done.system, done.component) or seq not in done.seqs:
            return []
        if done.result == mavlink.MAV_MISSION_ACCEPTED:
            done.repeats_left, done.next_repeat_s = ACK_REPEATS, now_s + REQUEST_INTERVAL_S
        return [self._ack(*src, done.result)]

    def _refuse(self, up: _Upload, seq: int, exc: MissionError) -> list:
        self.upload = None
        self.outcome = _Outcome(up.system, up.component, frozenset({seq}), exc.result)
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
        up = self.upload
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if (
            up is not None
            and src == (up.system, up.component)
            and getattr(msg, "mission_type", MISSION) == MISSION
            and msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
        ):  # the uploading GCS gives up: so do we
            self.upload = None
            self.notes.append(
                (mavlink.MAV_SEVERITY_WARNING, "mission upload cancelled by the GCS; previous mission kept")
            )
        return []  # else the end of a download: nothing to do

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
                    f"set current: item {msg.seq} is not in the mission ({items_said(len(self.items))})",
                )
            )
        return [self.mission_current()]

    def mission_current(self):
        """MISSION_CURRENT: the current item and the count (UINT16_MAX without a mission, as
        common.xml says: 0 would mean "count not supported")."""
        total = len(self.items) if self.items else 0xFFFF
        return mavlink.MAVLink_mission_current_message(self.current, total)
