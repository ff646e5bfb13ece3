"""``ppf replay LOG``: a ppf MCAP log played back as the MAVLink stream it recorded, or plotted.

Owns:

- :class:`Replay`, the replay clock, pure (no sockets, no clock reads: wall time is passed
  in): which logged frames are due as wall time passes at a speed, with pause, play and seek.
  The terminal ground station drives the same object (:func:`load_replay`).
- Which frames a log replays: from an autopilot log ``/mavlink/gcs/out``, what a ground
  station saw (the autopilot as sysid 1); from a SITL log ``/mavlink/vehicle/out``, what the
  autopilot saw of the vehicle. A log whose writer was killed (no footer) replays up to its
  last recovered record (:func:`telemetry.read_log` recovers it).
- The ``ppf replay`` subcommand: ``--to URL`` writes each frame's exact logged bytes (not
  re-encoded, so sysid, compid, sequence numbers and signatures survive) to any pymavlink URL,
  paced on ``time.monotonic`` at log time / speed; ``--plot OUT.png`` draws the log's flight
  (track, altitude, cross-track error, brakes and thrust) without flying.

Log time is the sim time the log is stamped with (integer nanoseconds in the file, seconds
here); wall time is the replaying machine's.
"""

from __future__ import annotations

import argparse
import bisect
import math
import numbers
import struct
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zstandard
from mcap.exceptions import McapError

from ppf.telemetry import LogContents, read_log
from ppf.telemetry.link import Link, check_url
from ppf.telemetry.log import MAVLINK2_ENCODING

GCS_TOPIC = "/mavlink/gcs/out"  # autopilot log: what the autopilot sent its ground station
VEHICLE_TOPIC = "/mavlink/vehicle/out"  # SITL log: what the vehicle sent the autopilot
REPLAY_TOPICS = (GCS_TOPIC, VEHICLE_TOPIC)  # tried in this order
TRUTH_TOPIC = "/sitl/truth"
INTERNALS_TOPIC = "/autopilot/internals"
POSITION_TOPIC = "/mavlink/vehicle/in/GLOBAL_POSITION_INT"
HOME_TOPIC = "/mavlink/vehicle/in/HOME_POSITION"
SPEED_MIN = 0.1  # log seconds per wall second
SPEED_MAX = 100.0
# One write carries consecutive due frames up to this size: under a 1500-byte Ethernet MTU, so
# a UDP datagram is never fragmented (a MAVLink 2 frame is at most 280 bytes).
MAX_WRITE_BYTES = 1400
# The longest single sleep while streaming, so a long gap in the log is waited in short steps.
MAX_SLEEP_S = 0.25
REPLAY_IDS = (255, 191)  # the link's own sysid/compid; unused, since only logged bytes go out
_NS_PER_S = 1_000_000_000
_EXIT_INTERRUPTED = 130


# ---- the replay clock (pure) --------------------------------------------------------------------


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
        return cls.from_contents(_read(path), path)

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
        truncated = "" if log.complete else f" (the log is cut short: {log.stop_reason})"
        raise ValueError(f"{path}: no MAVLink frames on {GCS_TOPIC} or {VEHICLE_TOPIC} to replay{truncated}")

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


# ---- reading a log ------------------------------------------------------------------------------


def _read(path: str | Path) -> LogContents:
    """read_log with every failure as one ValueError line naming the file."""
    try:
        return read_log(path)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a directory, not an MCAP log") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except (McapError, struct.error, zstandard.ZstdError, EOFError) as exc:
        raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc})") from None
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if str(path) in text else f"{path}: {text}") from None


# ---- the command line ---------------------------------------------------------------------------


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="play a ppf MCAP log back as MAVLink to any ground station, or plot it",
        description="Replay LOG (autopilot.mcap: what its ground station saw; sitl.mcap: what the "
        "vehicle sent) as the exact logged MAVLink bytes at log timing, or draw its flight.",
    )
    p.add_argument("log", metavar="LOG", help="an MCAP log written by ppf (autopilot.mcap or sitl.mcap)")
    p.add_argument(
        "--to", metavar="URL", help="send the frames to this pymavlink URL, e.g. udpout:127.0.0.1:14550"
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help=f"log seconds per wall second, {SPEED_MIN:g}..{SPEED_MAX:g} (default 1)",
    )
    p.add_argument(
        "--start",
        metavar="T|P%",
        help="start at log time T seconds, or at P %% of the log (default: its start)",
    )
    p.add_argument(
        "--plot", metavar="OUT.png", help="draw track, altitude, cross-track error, brakes and thrust"
    )
    p.add_argument(
        "--gcs",
        action="store_true",
        help="replay into the terminal ground station (play/pause, speed, seek), with the mission "
        "the log's ground station uploaded",
    )
    p.set_defaults(handler=run)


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


def load_replay(args: argparse.Namespace, contents: LogContents | None = None) -> Replay:
    """The Replay that ``ppf replay``'s options ask for (``args.log``, ``args.speed``,
    ``args.start``), positioned and paced; every problem is one ValueError line. ``contents``:
    the log already read."""
    speed = _option_speed(args.speed)
    start = parse_start(args.start) if args.start is not None else None
    replay = Replay.from_log(args.log) if contents is None else Replay.from_contents(contents, args.log)
    replay.speed = speed
    if start is not None:
        start.apply(replay)
    return replay


def _option_speed(speed: float) -> float:
    try:
        return check_speed(speed)
    except ValueError as exc:
        raise ValueError(f"--speed: {exc}") from None


def run(args: argparse.Namespace) -> int:
    if args.gcs:
        return _gcs(args)
    if args.to is None and args.plot is None:
        raise ValueError(
            "nothing to do: give --gcs (watch it), --to URL (send the frames) and/or --plot OUT.png "
            "(draw the log)"
        )
    # Check every option before the (slow) log read.
    _option_speed(args.speed)
    if args.start is not None:
        parse_start(args.start)
    if args.to is not None:
        check_url(args.to)
    if args.plot is not None:
        print(plot_log(args.log, args.plot))
    if args.to is None:
        return 0
    replay = load_replay(args)
    if not replay.complete:
        print(
            f"ppf replay: {args.log} was cut short (its writer was killed): replaying up to "
            f"{replay.end_s:.2f} s",
            file=sys.stderr,
        )
    return stream(replay, args.to)


def _gcs(args: argparse.Namespace) -> int:
    """The log in the terminal ground station's screens, on the log's clock."""
    from .app import GcsApp
    from .sources import ReplaySource, uploaded_missions

    if args.to is not None or args.plot is not None:
        raise ValueError("--gcs: on its own (it takes the terminal); run --to or --plot separately")
    _option_speed(args.speed)  # every option checked before the (slow) log read
    if args.start is not None:
        parse_start(args.start)
    contents = _read(args.log)
    replay = load_replay(args, contents)
    GcsApp(ReplaySource(replay, uploaded_missions(contents)), f"replay {Path(args.log).name}").run()
    return 0


def _writes(frames: Sequence[bytes]) -> list[bytes]:
    """Consecutive frames joined into writes of at most MAX_WRITE_BYTES (a frame never split)."""
    writes: list[bytes] = []
    chunk: list[bytes] = []
    size = 0
    for frame in frames:
        if chunk and size + len(frame) > MAX_WRITE_BYTES:
            writes.append(b"".join(chunk))
            chunk, size = [], 0
        chunk.append(frame)
        size += len(frame)
    if chunk:
        writes.append(b"".join(chunk))
    return writes


def stream(replay: Replay, url: str) -> int:
    """Send the replay's frames to ``url`` at log timing / speed until the end or Ctrl-C, then
    print one summary line. The bytes go out through pymavlink's connection as logged (a
    ``udpin`` URL reaches only peers it has heard from, as in pymavlink)."""
    link = Link(url, *REPLAY_IDS)
    sent = 0
    from_s = replay.t_s
    interrupted = False
    wall_start_s = last_s = time.monotonic()
    try:
        while (next_s := replay.next_s) is not None:
            wait_s = (next_s - replay.t_s) / replay.speed
            if wait_s > 0:
                time.sleep(min(wait_s, MAX_SLEEP_S))
            now_s = time.monotonic()
            frames = replay.advance(now_s - last_s)
            last_s = now_s
            for data in _writes(frames):
                link.conn.write(data)
            sent += len(frames)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        link.close()
    wall_s = time.monotonic() - wall_start_s
    what = "interrupted: sent" if interrupted else "sent"
    print(
        f"{what} {sent} frames from {replay.topic} to {url}: {replay.t_s - from_s:.2f} s of log "
        f"({from_s:.2f}..{replay.t_s:.2f} s) in {wall_s:.2f} s wall at speed {replay.speed:g}"
    )
    return _EXIT_INTERRUPTED if interrupted else 0


# ---- the figure ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlightSeries:
    """What the figure draws, in SI units against log time in seconds. Optional series are None
    when the log does not have them."""

    kind: str  # "sitl" (truth) or "autopilot" (what it measured and commanded)
    north_m: np.ndarray
    east_m: np.ndarray
    alt_t_s: np.ndarray
    alt_m: np.ndarray  # height above home
    alt_ref_t_s: np.ndarray | None
    alt_ref_m: np.ndarray | None
    cross_track_t_s: np.ndarray | None
    cross_track_m: np.ndarray | None
    actuator_t_s: np.ndarray
    brakes: dict[str, np.ndarray]  # label: values (0..1 per side, or δa in -1..1)
    thrust_N: np.ndarray | None


def _column(rows: Sequence[dict], key: str) -> np.ndarray:
    # JSON null (a NaN when logged, or not yet defined) becomes NaN: matplotlib leaves a gap.
    return np.array([row.get(key) for row in rows], dtype=float)


def flight_series(log: LogContents, path: str | Path = "log") -> FlightSeries:
    """The figure's series from a SITL log (``/sitl/truth``) or an autopilot log
    (``/autopilot/internals`` and the GLOBAL_POSITION_INT it received)."""
    truth = [r.decoded for r in log.records if r.topic == TRUTH_TOPIC]
    if truth:
        t = _column(truth, "t_s")
        return FlightSeries(
            kind="sitl",
            north_m=_column(truth, "x_N_m"),
            east_m=_column(truth, "y_E_m"),
            alt_t_s=t,
            alt_m=-_column(truth, "z_D_m"),
            alt_ref_t_s=None,
            alt_ref_m=None,
            cross_track_t_s=None,
            cross_track_m=None,
            actuator_t_s=t,
            brakes={"left brake": _column(truth, "brake_left"), "right brake": _column(truth, "brake_right")},
            thrust_N=_column(truth, "thrust_N"),
        )
    internals = [r for r in log.records if r.topic == INTERNALS_TOPIC]
    positions = [r for r in log.records if r.topic == POSITION_TOPIC]
    if not internals and not positions:
        raise ValueError(
            f"{path}: nothing to plot: no {TRUTH_TOPIC}, {INTERNALS_TOPIC} or GLOBAL_POSITION_INT records"
        )
    from ppf.missions.geo import Home

    homes = [r.decoded for r in log.records if r.topic == HOME_TOPIC]
    north, east, alt = [], [], []
    if positions:
        first = homes[0] if homes else positions[0].decoded
        if homes:
            home = Home(first["latitude"] / 1e7, first["longitude"] / 1e7, first["altitude"] / 1e3)
        else:
            home = Home(first["lat"] / 1e7, first["lon"] / 1e7, first["alt"] / 1e3)
        for r in positions:
            d = r.decoded
            n_m, e_m, _ = home.to_local(d["lat"] / 1e7, d["lon"] / 1e7, d["alt"] / 1e3)
            north.append(n_m)
            east.append(e_m)
            alt.append(d["relative_alt"] / 1e3)
    rows = [r.decoded for r in internals]
    t_int = np.array([r.log_time_ns / _NS_PER_S for r in internals])
    has = bool(rows)
    return FlightSeries(
        kind="autopilot",
        north_m=np.array(north),
        east_m=np.array(east),
        alt_t_s=np.array([r.log_time_ns / _NS_PER_S for r in positions]),
        alt_m=np.array(alt),
        alt_ref_t_s=t_int if has else None,
        alt_ref_m=_column(rows, "alt_ref_m") if has else None,
        cross_track_t_s=t_int if has else None,
        cross_track_m=_column(rows, "cross_track_m") if has else None,
        actuator_t_s=t_int,
        brakes={"δa command": _column(rows, "delta_a")} if has else {},
        thrust_N=_column(rows, "thrust_N") if has else None,
    )


def plot_log(log_path: str | Path, out: str | Path) -> Path:
    """Draw a log's flight into one PNG (track, altitude, cross-track error, brakes and
    thrust); returns the path written."""
    log = _read(log_path)
    series = flight_series(log, log_path)
    title = f"{Path(log_path).name} ({log.source or series.kind})"
    if not log.complete:
        title += ", cut short"
    return draw_flight(series, Path(out), title)


def draw_flight(s: FlightSeries, out: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label = "truth" if s.kind == "sitl" else "GPS (GLOBAL_POSITION_INT)"
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    (track, altitude), (lateral, actuators) = axes
    if len(s.north_m):
        track.plot(s.east_m, s.north_m, lw=1, label=label)
        track.plot(s.east_m[:1], s.north_m[:1], "go", ms=5, label="start")
        track.set_aspect("equal", adjustable="datalim")
        track.legend(fontsize=8)
    else:
        _no_data(track, "no position in this log")
    track.set_xlabel("East / m")
    track.set_ylabel("North / m")
    track.set_title("horizontal track")

    if len(s.alt_m):
        altitude.plot(s.alt_t_s, s.alt_m, lw=1, label=label)
    if s.alt_ref_m is not None and s.alt_ref_t_s is not None:
        altitude.plot(s.alt_ref_t_s, s.alt_ref_m, "k--", lw=1, label="reference")
    if len(s.alt_m) or s.alt_ref_m is not None:
        altitude.legend(fontsize=8)
    else:
        _no_data(altitude, "no altitude in this log")
    altitude.set_xlabel("time / s")
    altitude.set_ylabel("height above home / m")
    altitude.set_title("altitude")

    if s.cross_track_m is not None and s.cross_track_t_s is not None:
        lateral.plot(s.cross_track_t_s, s.cross_track_m, lw=1, color="tab:red")
        lateral.axhline(0.0, color="k", lw=0.6)
    else:
        _no_data(lateral, "no cross-track error in a SITL log\n(the mission is the autopilot's)")
    lateral.set_xlabel("time / s")
    lateral.set_ylabel("cross-track error e_p / m")
    lateral.set_title("lateral error")

    for name, values in s.brakes.items():
        actuators.plot(s.actuator_t_s, values, lw=0.8, label=name)
    actuators.set_xlabel("time / s")
    actuators.set_ylabel("brake")
    actuators.set_title("brakes and thrust")
    if s.thrust_N is not None:
        thrust = actuators.twinx()
        thrust.plot(s.actuator_t_s, s.thrust_N, lw=0.8, color="tab:gray", label="thrust")
        thrust.set_ylabel("thrust / N")
        thrust.legend(loc="upper right", fontsize=8)
    if s.brakes:
        actuators.legend(loc="upper left", fontsize=8)
    elif s.thrust_N is None:
        _no_data(actuators, "no actuator data in this log")

    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(out, dpi=110)
    finally:
        plt.close(fig)
    return out


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="gray")
    ax.set_xticks([])
    ax.set_yticks([])
