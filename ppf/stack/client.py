"""A small synchronous ground station: what ``ppf fly``, the stack tests and the benchmarks say
to a vehicle, one blocking call at a time.

Owns the blocking loop around the ground station's own logic: a :class:`GcsClient` drives a
:class:`~ppf.gcs.session.GcsSession` (the same state machines as ``ppf gcs``: its 1 Hz heartbeat,
the mission transfers with their retries, commands retried until answered) over a
:class:`~ppf.transport.Link`, and waits — on messages, with a deadline — for what it was asked:

- :meth:`~GcsClient.wait_for` a message, :meth:`~GcsClient.wait_sim_time` for the vehicle's
  clock (SYSTEM_TIME's ``time_boot_ms``), :meth:`~GcsClient.wait_text` for a STATUSTEXT;
- :meth:`~GcsClient.upload` a mission, :meth:`~GcsClient.command` / :meth:`~GcsClient.set_mode`
  / :meth:`~GcsClient.start_mission`, retried while the vehicle answers TEMPORARILY_REJECTED
  (no position yet), :meth:`~GcsClient.set_param`.

Failures are typed: :class:`Timeout` when the deadline passes, :class:`CommandRefused` (with
the MAV_RESULT) and :class:`MissionRefused` (with the reason) when the vehicle says no. A
``alive`` callback, given by the launcher, turns a dead process into its own error at once.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable, Sequence

from ppf.gcs.model import VehicleModel
from ppf.gcs.session import GcsSession
from ppf.missions.model import MissionItem
from ppf.protocol.dialect import enum_name, mavlink
from ppf.protocol.ids import GCS, SYSID
from ppf.protocol.modes import FLYING_MODES, FORCE_DISARM, Mode
from ppf.protocol.parameters import param_name
from ppf.transport import Link

ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
POLL_S = 0.05  # the longest a wait blocks without looking at the clock and the processes


class Timeout(Exception):
    """What was waited for did not come before the deadline."""


class CommandRefused(Exception):
    """The vehicle answered a command with something other than MAV_RESULT_ACCEPTED."""

    def __init__(self, command: int, result: int | None, why: str = "") -> None:
        said = why or ("no answer" if result is None else enum_name("MAV_RESULT", result, prefix=""))
        super().__init__(f"{enum_name('MAV_CMD', command)}: {said}")
        self.command, self.result = command, result


def _heartbeat(msg) -> bool:
    return msg.get_srcSystem() == SYSID and msg.get_type() == "HEARTBEAT"


def _position(msg) -> bool:
    return msg.get_srcSystem() == SYSID and msg.get_type() == "GLOBAL_POSITION_INT"


class MissionRefused(Exception):
    """A mission upload that failed (refused by the vehicle, or the vehicle went silent)."""


class GcsClient:
    """A ground station on ``url`` (or an open :class:`Link`), as ``ids`` (default 255, 190)."""

    def __init__(
        self,
        url: str | Link,
        ids: tuple[int, int] = GCS,
        alive: Callable[[], None] = lambda: None,
        signing_key: bytes | None = None,
    ) -> None:
        self.link = url if isinstance(url, Link) else Link(url, *ids)
        if signing_key is not None:  # sign what we send, drop what is not signed with this key
            self.link.enable_signing(signing_key)
        self.session = GcsSession(VehicleModel(ids))
        self.alive = alive  # raises if a process of the stack has died
        self.texts: list[str] = []  # every STATUSTEXT the vehicle sent, joined
        self.sim_time_ms = -1  # the vehicle's clock in its latest SYSTEM_TIME
        self.position_seen = False  # the vehicle has reported a position (GLOBAL_POSITION_INT)
        self.speaking = True  # False: listen only (a GCS that has gone silent, for failsafe tests)
        self._pending: list = []  # received, not yet looked at by a wait
        self._texts_seen = 0

    # ---- the loop ----------------------------------------------------------------------------

    def pump(self, timeout_s: float = POLL_S) -> list:
        """Wait up to ``timeout_s`` for messages; feed them to the session, send its answers,
        heartbeat and retries; return what arrived (which a later :meth:`wait_for` does not see)."""
        self._pending = []
        return self._receive(timeout_s)

    def _receive(self, timeout_s: float) -> list:
        self.alive()
        select.select([self.link.fileno()], [], [], max(0.0, timeout_s))
        received = self.link.receive()
        now = time.monotonic()
        out: list = []
        for msg in received:
            out += self.session.handle(msg, now)
            if msg.get_type() == "SYSTEM_TIME" and msg.get_srcSystem() == SYSID:
                self.sim_time_ms = msg.time_boot_ms  # the latest (a rebooted vehicle starts again at 0)
            elif not self.position_seen and _position(msg):
                self.position_seen = True
        out += self.session.poll(now)
        if out and self.speaking:
            self.link.send(out)
        model = self.session.model
        new = model.messages_total - self._texts_seen
        if new > 0:
            self.texts += [m.text for m in list(model.messages)[-new:] if m.source == "vehicle"]
            self._texts_seen = model.messages_total
        return received

    def until(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Pump until ``done()``; :class:`Timeout` naming ``what`` after ``timeout_s``. What
        arrives meanwhile is the session's; a later :meth:`wait_for` looks from then on."""
        self._pending = []
        deadline = time.monotonic() + timeout_s
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise Timeout(f"{what}: nothing within {timeout_s:g} s")
            self._receive(min(POLL_S, left))

    def wait_for(self, predicate: Callable[[object], bool], timeout_s: float = 20.0, what: str = ""):
        """The first message from now on that satisfies ``predicate`` (the rest of the batch in
        which the previous ``wait_for`` found its message counts as now); :class:`Timeout` if
        none comes."""
        deadline = time.monotonic() + timeout_s
        seen: set[str] = set()
        while True:
            batch, self._pending = self._pending, []
            for i, msg in enumerate(batch):
                seen.add(msg.get_type())
                if predicate(msg):
                    self._pending = batch[i + 1 :]  # the rest of the batch waits for the next call
                    return msg
            left = deadline - time.monotonic()
            if left <= 0:
                raise Timeout(f"{what or 'a message'}: not within {timeout_s:g} s (saw {sorted(seen)})")
            self._pending = self._receive(min(POLL_S, left))

    def connect(self, timeout_s: float = 30.0):
        """The vehicle's first heartbeat (after which the session knows whom to talk to)."""
        msg = self.wait_for(_heartbeat, timeout_s, "a heartbeat")
        # Our first heartbeat may have gone nowhere: a listening link writes only to a peer it
        # has heard. Say it again now, so the vehicle knows its ground station from the start
        # (its GCS-loss failsafe watches only a ground station it has heard).
        self.session.next_heartbeat_s = 0.0
        out = self.session.poll(time.monotonic())
        if out and self.speaking:
            self.link.send(out)
        return msg

    def wait_sim_time(self, t_s: float, timeout_s: float = 60.0) -> None:
        """Until the vehicle's clock (its SYSTEM_TIME, 1 Hz on the GCS link) reads ``t_s``."""
        self.until(lambda: self.sim_time_ms >= 1000.0 * t_s, timeout_s, f"vehicle time {t_s:g} s")

    def wait_text(self, part: str, timeout_s: float = 20.0, after: int = 0) -> str:
        """The first STATUSTEXT that contains ``part``, among those from ``after`` on (an index
        into :attr:`texts`: ``len(client.texts)`` before an action looks only at what follows)."""
        found: list[str] = []

        def said() -> bool:
            found[:] = [t for t in self.texts[after:] if part in t][:1]
            return bool(found)

        self.until(said, timeout_s, f"a STATUSTEXT with {part!r}")
        return found[0]

    # ---- what a GCS does ---------------------------------------------------------------------

    def upload(self, items: Sequence[MissionItem], timeout_s: float = 30.0) -> None:
        """Upload a mission with the mission protocol; MissionRefused if it fails."""
        s = self.session
        s.items, before = list(items), s.upload
        self.link.send(s.start_upload(time.monotonic()))
        if s.upload is before:  # not started: the session says why
            raise MissionRefused(s.status)
        self.until(lambda: s.upload.done, timeout_s, "the mission upload")
        if s.upload.error:
            raise MissionRefused(s.upload.error)

    def download(self, timeout_s: float = 30.0) -> list[MissionItem]:
        """The vehicle's mission, downloaded with the mission protocol; MissionRefused if it fails."""
        s, before = self.session, self.session.download
        self.link.send(s.start_download(time.monotonic()))
        if s.download is before:  # not started: the session says why
            raise MissionRefused(s.status)
        self.until(lambda: s.download.done, timeout_s, "the mission download")
        if s.download.error:
            raise MissionRefused(s.download.error)
        return list(s.download.items)

    def command(
        self, command: int, *params: float, retry_rejected: bool = True, timeout_s: float = 30.0
    ) -> None:
        """COMMAND_LONG to the vehicle, retried on silence (the session's retries) and, with
        ``retry_rejected``, on TEMPORARILY_REJECTED until ``timeout_s``; CommandRefused for any
        other answer."""
        self._answered(lambda now: self.session.command(command, enum_name("MAV_CMD", command), now, *params),
                       command, retry_rejected, timeout_s)  # fmt: skip

    @property
    def armed(self) -> bool:
        """Whether the vehicle's last heartbeat said armed."""
        return self.session.model.armed

    def arm(self, timeout_s: float = 30.0) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM 1, asked again while the arming checks fail for a reason
        that passes (no position yet: TEMPORARILY_REJECTED); CommandRefused otherwise. Returns
        once the vehicle's heartbeat says armed, so :attr:`armed` is true after it."""
        deadline = time.monotonic() + timeout_s
        self.command(ARM_DISARM, 1.0, timeout_s=timeout_s)
        self.until(lambda: self.armed, max(0.0, deadline - time.monotonic()), "the heartbeat saying armed")

    def disarm(self, force: bool = False, timeout_s: float = 10.0) -> None:
        """Disarm; in flight the vehicle takes it only ``force``d (CommandRefused DENIED)."""
        self.command(
            ARM_DISARM, 0.0, FORCE_DISARM if force else 0.0, retry_rejected=False, timeout_s=timeout_s
        )

    def set_mode(self, mode: Mode, retry_rejected: bool = True, timeout_s: float = 30.0) -> None:
        """MAV_CMD_DO_SET_MODE in the vehicle's own mode numbers (the session knows them); a
        flying mode (auto, hold, rtl) arms a disarmed vehicle first, as a pilot would."""
        if mode in FLYING_MODES and not self.armed:
            self.arm(timeout_s)
        label = f"mode {mode.value}"
        self._answered(
            lambda now: self.session.set_mode(mode, label, now),
            mavlink.MAV_CMD_DO_SET_MODE,
            retry_rejected,
            timeout_s,
        )

    def start_mission(self, timeout_s: float = 30.0) -> None:
        """MAV_CMD_MISSION_START (arming first if disarmed), repeated while the vehicle has no
        position to start from."""
        if not self.armed:
            self.arm(timeout_s)
        self.command(mavlink.MAV_CMD_MISSION_START, timeout_s=timeout_s)

    def _answered(self, send: Callable[[float], list], command: int, retry: bool, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        s = self.session
        if s.model.target is None:  # answers count only from the vehicle whose heartbeat we know
            self.connect(max(0.0, deadline - time.monotonic()))
        while True:
            s.results.pop(command, None)
            self.link.send(send(time.monotonic()))
            if command not in s.commands:  # the session would not send it (it says why)
                raise CommandRefused(command, None, s.status)
            self.until(lambda: command in s.results, max(0.0, deadline - time.monotonic()), "an answer")
            result = s.results.pop(command)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return
            if not (retry and result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED):
                raise CommandRefused(command, result)
            if time.monotonic() >= deadline:
                raise Timeout(f"{enum_name('MAV_CMD', command)}: still rejected after {timeout_s:g} s")
            # Not yet (no home or position, say): ask again at the vehicle's next heartbeat, as a
            # pilot would press again (each refusal is a STATUSTEXT: once a second is plenty), or
            # at once when the first position comes, which is what a vehicle just started lacks.
            again = _heartbeat if self.position_seen else (lambda m: _heartbeat(m) or _position(m))
            self.wait_for(again, max(0.0, deadline - time.monotonic()), "the vehicle's heartbeat")

    def set_param(self, name: str, value: float, timeout_s: float = 10.0) -> float:
        """PARAM_SET; the value the vehicle then has (its answer, accepted or not)."""
        kind = mavlink.MAV_PARAM_TYPE_REAL32
        self.link.send([mavlink.MAVLink_param_set_message(*self.session.target, name.encode(), value, kind)])
        answer = self.wait_for(
            lambda m: m.get_type() == "PARAM_VALUE" and param_name(m.param_id) == name, timeout_s, name
        )
        return answer.param_value

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> GcsClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
