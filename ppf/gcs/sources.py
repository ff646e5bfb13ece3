"""Where the ground station's messages come from: a live MAVLink link, or a replayed log.

Owns the I/O loop behind the screens. Each source has a :class:`~gcs.session.GcsSession`, a
``run(stop)`` loop the app starts as a Textual thread worker, :meth:`submit` for the operator's
actions (run on the loop's thread, their messages sent), and ``lock`` for a view that reads
the session. Views never touch a socket.

- :class:`LinkSource`: a pymavlink link on a URL. Receives, feeds the session, sends its
  replies, its heartbeat and retries; the time is the wall clock.
- :class:`ReplaySource`: a :class:`~ppf.telemetry.replay.Replay` of a ppf MCAP log; the time is the
  log's, so heartbeat ages and message stamps are those of the flight. Play, pause, speed and
  seek; a seek rebuilds the picture from the start of the log. Sends nothing.
"""

from __future__ import annotations

import select
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace

from ppf.missions.model import MissionItem
from ppf.protocol import topics
from ppf.protocol.dialect import mavlink, parser
from ppf.protocol.ids import GCS
from ppf.protocol.missions import item_from_message
from ppf.telemetry import LogContents
from ppf.transport import Link, LinkError, reject_kind

from .model import VehicleModel
from .session import GcsSession

Action = Callable[[GcsSession, float], object]  # returns the messages to send (a list), or anything else
TICK_S = 0.02  # the loop's longest sleep: 50 Hz


class LinkSource:
    live = True

    def __init__(
        self,
        url: str,
        clock: Callable[[], float] = time.monotonic,
        baud: int = 57600,
        signing_key: bytes | None = None,
    ) -> None:
        self.url, self.clock, self.baud, self.signing_key = url, clock, baud, signing_key
        self.session = GcsSession()
        self.lock = threading.Lock()
        self.actions: list[Action] = []
        self.link: Link | None = None
        self.error: str | None = None
        self.wall_offset_s = time.time() - clock()  # for showing times as wall-clock times

    def now(self) -> float:
        return self.clock()

    def submit(self, action: Action) -> None:
        with self.lock:
            self.actions.append(action)

    def open(self) -> None:
        """Open the link now (the app calls this before its first frame); errors are kept."""
        if self.link is None and self.error is None:
            try:
                self.link = Link(self.url, *GCS, baud=self.baud)
                if self.signing_key is not None:
                    self.link.enable_signing(self.signing_key)
            except LinkError as exc:
                self.error = str(exc)
                self.session.model.event(self.now(), self.error, mavlink.MAV_SEVERITY_ERROR)

    def label(self, t_s: float) -> str:
        """A message time for the operator: the wall clock's HH:MM:SS."""
        return time.strftime("%H:%M:%S", time.localtime(t_s + self.wall_offset_s))

    def _guarded(self, what: str, fn, *args) -> list:
        """One message's or action's handling: a failure is one message line, never the end of
        the loop (a bad frame or a bug must not take the ground station down)."""
        try:
            out = fn(*args)
        except Exception as exc:
            self.session.model.event(
                self.now(), f"{what}: {type(exc).__name__}: {exc}", mavlink.MAV_SEVERITY_ERROR
            )
            return []
        return out if isinstance(out, list) else []

    def run(self, stop: threading.Event) -> None:
        self.open()
        link = self.link
        if link is None:
            return
        idle_reads = 0  # readable but nothing came: a closed TCP peer or an unplugged port
        try:
            while not stop.is_set():
                readable, _, _ = select.select([link.fileno()], [], [], TICK_S)
                received = link.receive()
                now = self.now()
                idle_reads = idle_reads + 1 if readable and not received else 0
                out: list = []
                with self.lock:
                    model = self.session.model
                    model.link.bad = link.bad_frames
                    for data, reason in link.pop_rejects():
                        model.refused(now, reject_kind(reason), len(data))
                    if idle_reads == 3:
                        model.event(
                            now, f"link: nothing to read ({link.last_error or 'the peer closed?'})", 4
                        )
                    for msg in received:
                        out += self._guarded(f"handling {msg.get_type()}", self.session.handle, msg, now)
                    actions, self.actions = self.actions, []
                    for action in actions:
                        out += self._guarded("action", action, self.session, now)
                    out += self._guarded("poll", self.session.poll, now)
                if out:
                    try:
                        link.send(out)
                    except Exception as exc:  # a dead peer, a value pymavlink cannot pack: say so, go on
                        with self.lock:
                            self.session.model.event(now, f"send failed: {type(exc).__name__}: {exc}", 4)
                if idle_reads >= 3:
                    time.sleep(TICK_S)  # do not spin on a socket that stays readable at EOF
        finally:
            link.close()


def uploaded_missions(log: LogContents) -> list[tuple[float, list[MissionItem]]]:
    """``(log time s, items)`` each time the vehicle accepted a mission in this log: a complete
    upload (MISSION_COUNT and items in on the GCS link, the vehicle's accepting MISSION_ACK
    out), or a clear (no items)."""
    frames = parser(*GCS)
    count, items, offered = 0, {}, None  # offered: the items awaiting the vehicle's ACK
    accepted: list[tuple[float, list[MissionItem]]] = []
    for r in log.records:
        if r.topic not in (topics.GCS_IN, topics.GCS_OUT):
            continue
        for msg in frames.parse_buffer(r.data) or []:
            if getattr(msg, "mission_type", 0) != 0:
                continue
            kind, incoming = msg.get_type(), r.topic.endswith("/in")
            if incoming and kind == "MISSION_COUNT":
                count, items, offered = msg.count, {}, ([] if msg.count == 0 else None)
            elif incoming and kind == "MISSION_CLEAR_ALL":
                offered = []
            elif incoming and kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and 0 <= msg.seq < count:
                items[msg.seq] = item_from_message(msg)
                if len(items) == count:
                    offered = [items[k] for k in range(count)]
            elif not incoming and kind == "MISSION_ACK" and offered is not None:
                if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                    accepted.append((r.log_time_ns / 1e9, offered))
                offered = None
    return accepted


class ReplaySource:
    live = False

    def __init__(
        self,
        replay,
        missions: list[tuple[float, list[MissionItem]]] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.replay, self.clock = replay, clock
        self.missions = list(missions or [])  # (log time, items) the vehicle accepted
        self.lock = threading.Lock()
        self._decoded: dict[int, list] = {}  # frame (by identity) → its messages: seeks parse once
        self.session: GcsSession | None = None
        self.seek(replay.t_s)
        if not getattr(replay, "complete", True):
            text = f"this log was cut short (its writer was killed): it replays to {replay.end_s:.1f} s"
            self.session.model.event(replay.start_s, text, mavlink.MAV_SEVERITY_NOTICE)

    def _new_session(self) -> GcsSession:
        self.mission_shown = None
        return GcsSession(VehicleModel(GCS))

    def _show_mission(self) -> None:
        """The mission the vehicle had at the replay's time, on the mission panel."""
        current = None
        for k, (t_s, _) in enumerate(self.missions):
            if t_s <= self.replay.t_s:
                current = k
        if current != self.mission_shown and current is not None:
            self.session.items = list(self.missions[current][1])
            self.session.items_source = f"the vehicle's, from {self.missions[current][0]:.1f} s"
        self.mission_shown = current

    def now(self) -> float:
        return self.replay.t_s

    def label(self, t_s: float) -> str:
        return f"{t_s:8.1f}"

    def submit(self, action: Action) -> None:
        """Only what changes the screen (opening a file): a replay sends nothing (the app
        refuses vehicle actions before they get here)."""
        with self.lock:
            try:
                action(self.session, self.now())
            except Exception as exc:
                self.session.model.event(self.now(), f"action: {type(exc).__name__}: {exc}", 3)

    def _messages(self, raw: bytes) -> list:
        msgs = self._decoded.get(id(raw))
        if msgs is None:
            msgs = self._decoded[id(raw)] = list(self.parser.parse_buffer(raw) or [])
        return msgs

    def _feed(self, frames: list[tuple[float, bytes]]) -> None:
        """Take ``(log time s, frame)`` pairs, each at its own time."""
        for t_s, raw in frames:
            for msg in self._messages(raw):
                self.session.handle(msg, t_s)
        self._show_mission()

    def step(self, wall_dt_s: float) -> None:
        with self.lock:
            self._feed(self.replay.advance_timed(wall_dt_s))

    def seek(self, t_s: float) -> None:
        """Jump to ``t_s`` of log time: the picture is built again from the start of the log
        (so the trail, messages and parameters are what they were at that moment); each frame
        is parsed only the first time."""
        with self.lock:
            old = self.session
            self.replay.seek(t_s)
            self.session = self._new_session()
            self.parser = parser(*GCS)
            self._feed(self.replay.history())
            if old is not None:  # the operator's own lines are not the log's: they stay, in time
                model, now = self.session.model, self.now()  # order, none later than the moment shown
                kept = [
                    replace(m, t_s=min(m.t_s, now))
                    for m in old.model.messages
                    if m.source == "gcs" and m not in model.messages
                ]
                merged = sorted([*model.messages, *kept], key=lambda m: m.t_s)  # stable: ties keep order
                model.messages = deque(merged, maxlen=model.messages.maxlen)
                model.messages_total += len(kept)

    def run(self, stop: threading.Event) -> None:
        last = self.clock()
        while not stop.wait(TICK_S):
            now = self.clock()
            self.step(now - last)
            last = now
