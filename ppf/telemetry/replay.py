"""The replay clock: a ppf MCAP log's MAVLink frames played back against wall time, pure.

Owns :class:`Replay`: which logged frames are due as wall time passes at a speed, with pause,
play and seek — no sockets, no clock reads (the caller passes wall time in). ``ppf replay --to``
(:mod:`.stream`) and the ground station's replay source (:mod:`ppf.gcs.sources`) drive the same
object. Which frames a log replays: from an autopilot log ``/mavlink/gcs/out``, what a ground
station saw (the autopilot as sysid 1); from a SITL log ``/mavlink/vehicle/out``, what the
autopilot saw of the vehicle. A log whose writer was killed (no footer) replays up to its last
recovered record.

Log time is the sim time the log is stamped with (integer nanoseconds in the file, seconds
here); wall time is the replaying machine's.
"""

from __future__ import annotations

import bisect
import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ppf.protocol import topics

from .log import MAVLINK2_ENCODING, LogContents, LogFile, open_log

REPLAY_TOPICS = (topics.GCS_OUT, topics.VEHICLE_OUT)  # tried in this order
SPEED_MIN = 0.1  # log seconds per wall second
SPEED_MAX = 100.0
_NS_PER_S = 1_000_000_000


def _no_frames(path: str | Path, complete: bool, stop_reason: str | None) -> str:
    truncated = "" if complete else f" (the log is cut short: {stop_reason})"
    return f"{path}: no MAVLink frames on {' or '.join(REPLAY_TOPICS)} to replay{truncated}"


def check_speed(speed: object) -> float:
    """``speed`` as a float if it is a number in [SPEED_MIN, SPEED_MAX], else ValueError."""
    if isinstance(speed, bool) or not isinstance(speed, numbers.Real) or not math.isfinite(speed):
        raise ValueError(f"speed must be a number in {SPEED_MIN:g}..{SPEED_MAX:g}, got {speed!r}")
    if not SPEED_MIN <= speed <= SPEED_MAX:
        raise ValueError(f"speed must be in {SPEED_MIN:g}..{SPEED_MAX:g}, got {speed:g}")
    return float(speed)


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


class Replay:
    """Logged MAVLink frames played back against wall time passed in by the caller.

    :param frames: ``(log_time_ns, raw frame)`` pairs; sorted by log time here (stably, so
        frames logged at the same instant keep their order).
    :param topic: the log topic the frames come from (for display).
    :param complete: False if they come from a log whose writer was killed.

    The position ``t_s`` starts at the first frame. :meth:`advance` moves it by wall time ×
    speed and returns the frames it passes, each exactly once, in order; after a :meth:`seek`
    the frames from the new position on follow (the skipped ones are in :meth:`history`, for a
    ground station rebuilding its state). Playing starts unpaused at speed 1.
    """

    def __init__(
        self, frames: Iterable[tuple[int, bytes]], *, topic: str = "", complete: bool = True
    ) -> None:
        checked: list[tuple[int, bytes]] = []
        for item in frames:
            t_ns, raw = item
            if isinstance(t_ns, bool) or not isinstance(t_ns, numbers.Integral) or t_ns < 0:
                raise ValueError(f"a frame's log time must be integer nanoseconds >= 0, got {t_ns!r}")
            if not isinstance(raw, (bytes, bytearray, memoryview)) or len(raw) == 0:
                raise ValueError(f"a frame must be non-empty bytes, got {type(raw).__name__}")
            checked.append((int(t_ns), bytes(raw)))
        if not checked:
            raise ValueError("no MAVLink frames to replay")
        checked.sort(key=lambda frame: frame[0])
        self._times_ns = [t for t, _ in checked]
        self._frames = [raw for _, raw in checked]
        self._start_ns = self._times_ns[0]
        self._end_ns = self._times_ns[-1]
        self._t_ns = self._start_ns
        self._next = 0  # index of the next frame to return; frames before it have t <= _t_ns
        self._speed = 1.0
        self._paused = False
        self.topic = topic
        self.complete = complete

    @classmethod
    def from_log(cls, path: str | Path) -> Replay:
        """The replayable frames of a ppf MCAP log: ``/mavlink/gcs/out`` (an autopilot log), else
        ``/mavlink/vehicle/out`` (a SITL log). ValueError with one line naming the file if it
        is missing, not MCAP, or has no such frames."""
        return cls.from_file(open_log(path), path)

    @classmethod
    def from_file(cls, log: LogFile, path: str | Path = "log") -> Replay:
        """As :meth:`from_log`, from a log already opened: only the frames' topic is read."""
        for topic in REPLAY_TOPICS:
            times, frames = log.frames(topic)
            if frames:
                return cls(zip(times.tolist(), frames, strict=True), topic=topic, complete=log.complete)
        raise ValueError(_no_frames(path, log.complete, log.stop_reason))

    @classmethod
    def from_contents(cls, log: LogContents, path: str | Path = "log") -> Replay:
        """As :meth:`from_log`, from a log already read (``path`` only names it in errors)."""
        for topic in REPLAY_TOPICS:
            frames = [
                (r.log_time_ns, r.data)
                for r in log.records
                if r.topic == topic and r.message_encoding == MAVLINK2_ENCODING
            ]
            if frames:
                return cls(frames, topic=topic, complete=log.complete)
        raise ValueError(_no_frames(path, log.complete, log.stop_reason))

    # -- where we are

    @property
    def start_s(self) -> float:
        """Log time of the first frame."""
        return self._start_ns / _NS_PER_S

    @property
    def end_s(self) -> float:
        """Log time of the last frame."""
        return self._end_ns / _NS_PER_S

    @property
    def duration_s(self) -> float:
        return (self._end_ns - self._start_ns) / _NS_PER_S

    @property
    def t_s(self) -> float:
        """The current position in log time."""
        return self._t_ns / _NS_PER_S

    @property
    def next_s(self) -> float | None:
        """Log time of the next frame :meth:`advance` will return; None when done."""
        return None if self.done else self._times_ns[self._next] / _NS_PER_S

    @property
    def done(self) -> bool:
        """Every frame from the position on has been returned (the end of the log)."""
        return self._next >= len(self._frames)

    @property
    def percent(self) -> float:
        """The position as 0..100 % of the log."""
        span = self._end_ns - self._start_ns
        return 100.0 if span == 0 else 100.0 * (self._t_ns - self._start_ns) / span

    def __len__(self) -> int:
        return len(self._frames)

    # -- controls

    @property
    def speed(self) -> float:
        """Log seconds per wall second, SPEED_MIN..SPEED_MAX inclusive."""
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        self._speed = check_speed(value)

    @property
    def paused(self) -> bool:
        return self._paused

    def play(self) -> None:
        self._paused = False

    def pause(self) -> None:
        self._paused = True

    def toggle(self) -> None:
        self._paused = not self._paused

    def seek(self, t_s: float) -> None:
        """Move to log time ``t_s``, clamped to the log; the next advance returns the frames
        from there on (those logged at exactly ``t_s`` included)."""
        t = min(max(_finite(t_s, "seek time"), self.start_s), self.end_s)  # clamp first: 1e300 s is finite
        self._t_ns = min(max(round(t * _NS_PER_S), self._start_ns), self._end_ns)
        self._next = bisect.bisect_left(self._times_ns, self._t_ns)

    def seek_percent(self, percent: float) -> None:
        """Move to ``percent`` (0..100) of the way through the log."""
        p = _finite(percent, "seek percent")
        if not 0.0 <= p <= 100.0:
            raise ValueError(f"seek percent must be in 0..100, got {p:g}")
        self._t_ns = self._start_ns + round((self._end_ns - self._start_ns) * p / 100.0)
        self._next = bisect.bisect_left(self._times_ns, self._t_ns)

    # -- playing

    def advance_timed(self, wall_dt_s: float) -> list[tuple[float, bytes]]:
        """As :meth:`advance`, with each frame's log time in seconds."""
        dt_s = _finite(wall_dt_s, "wall_dt_s")
        if dt_s < 0:
            raise ValueError(f"wall_dt_s must be >= 0, got {dt_s:g}")
        if self._paused:
            return []
        self._t_ns = min(self._t_ns + round(dt_s * self._speed * _NS_PER_S), self._end_ns)
        first, self._next = self._next, bisect.bisect_right(self._times_ns, self._t_ns, lo=self._next)
        return [(self._times_ns[i] / _NS_PER_S, self._frames[i]) for i in range(first, self._next)]

    def advance(self, wall_dt_s: float) -> list[bytes]:
        """Move the position by ``wall_dt_s`` × speed (not at all while paused, nor past the
        end) and return the frames logged in (old position, new position], in order. Frames at
        the very start of the log, or at a seek target, come with the first advance after it."""
        return [raw for _, raw in self.advance_timed(wall_dt_s)]

    def history(self) -> list[tuple[float, bytes]]:
        """``(log time s, frame)`` of every frame before the ones :meth:`advance` has still to
        return: what a ground station watching from the start would have seen by now. After a
        seek (backwards too), feed these to a fresh ground-station state to rebuild it."""
        return [(self._times_ns[i] / _NS_PER_S, self._frames[i]) for i in range(self._next)]


@dataclass(frozen=True)
class StartAt:
    """Where ``--start`` puts the replay: a log time in seconds, or a percentage of the log."""

    value: float
    percent: bool

    def apply(self, replay: Replay) -> None:
        if self.percent:
            replay.seek_percent(self.value)
        else:
            replay.seek(self.value)


def parse_start(text: str) -> StartAt:
    """``"T"`` (log seconds, >= 0) or ``"P%"`` (0..100); ValueError naming --start."""
    spec = text.strip()
    percent = spec.endswith("%")
    try:
        value = float(spec[:-1] if percent else spec)
    except ValueError:
        raise ValueError(
            f"--start: expected seconds (e.g. 120) or a percentage (e.g. 50%), got {text!r}"
        ) from None
    if not math.isfinite(value) or value < 0 or (percent and value > 100):
        bound = "0..100 %" if percent else ">= 0 s"
        raise ValueError(f"--start: must be {bound}, got {text!r}")
    return StartAt(value, percent)
