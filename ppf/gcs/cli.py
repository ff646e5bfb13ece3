"""The ground station's two commands: ``ppf gcs [URL]`` (the live terminal ground station) and
``ppf replay LOG`` (a log in the same screens — what LOG alone does, on a terminal —, sent as
MAVLink to any GCS, plotted or exported).

Owns their options and checks: every option is checked before anything slow happens (the log
read, the screen taking over), and a mistake is one line. Textual is imported only when a
screen runs, so other ``ppf`` commands do not pay for it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ppf.protocol import topics
from ppf.telemetry.log import LogContents, LogFile, open_log
from ppf.telemetry.replay import SPEED_MAX, SPEED_MIN, Replay, check_speed, parse_start
from ppf.transport import check_url

DEFAULT_URL = "udpin:0.0.0.0:14550"


def register(sub: argparse._SubParsersAction) -> None:
    """Both commands: ``ppf gcs`` and ``ppf replay``."""
    _register_gcs(sub)
    _register_replay(sub)


def _register_gcs(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "gcs",
        help="the terminal ground station: monitor, missions, parameters, messages",
        description="Connect to a MAVLink vehicle (ppf autopilot, ArduPilot, PX4) and fly it from the "
        "terminal. Every key of a tab is shown in words in the key bar; 1-4 switch tabs, q quits.",
    )
    p.add_argument("url", nargs="?", default=DEFAULT_URL, help="MAVLink URL (default %(default)s)")
    p.add_argument(
        "--baud", type=int, default=57600, help="serial baud rate (default %(default)s, a radio's)"
    )
    p.add_argument("--mission", metavar="FILE", help="open this .plan or WPL 110 file at start")
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="sign the link with this key file (ppf signing-key FILE) and drop unsigned frames",
    )
    p.add_argument("--headless", action="store_true", help=argparse.SUPPRESS)  # benchmarks: no terminal
    p.set_defaults(handler=run_gcs)


def run_gcs(args: argparse.Namespace) -> int:
    from ppf.transport.signing import load_key

    from .app import GcsApp
    from .sources import LinkSource

    check_url(args.url)
    key = load_key(args.signing_key) if args.signing_key else None
    source = LinkSource(args.url, baud=args.baud, signing_key=key)
    source.open()  # a port in use or a bad device: one line, before the screen takes over
    if source.error:
        raise ValueError(source.error)
    if args.mission:
        from ppf.missions.formats import load_mission

        load_mission(args.mission)  # a bad file: one line now, not only in the Messages tab
        source.submit(lambda s, now: s.open_mission(args.mission, now))
    GcsApp(source, args.url).run(headless=args.headless)
    return 0


# ---- ppf replay --------------------------------------------------------------------------------


def _register_replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="play a ppf MCAP log back as MAVLink to any ground station, or plot it",
        description="Replay LOG (autopilot.mcap: what its ground station saw; sitl.mcap: what the "
        "vehicle sent) in the terminal ground station (LOG alone), as the exact logged MAVLink bytes "
        "at log timing (--to), or draw its flight (--plot).",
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
        "--plot",
        metavar="OUT.png",
        help="draw the track over the mission's reference path, altitude, cross-track error, brakes "
        "and thrust, shaded by mode",
    )
    p.add_argument(
        "--gcs",
        action="store_true",
        help="replay into the terminal ground station (play/pause, speed, seek), with the mission "
        "the log's ground station uploaded (the default when no --to, --plot or --export is given)",
    )
    p.add_argument(
        "--export",
        metavar="OUT.mcap",
        help="write a copy of the log with every MAVLink frame decoded on its own JSON topic, "
        "for Foxglove (a log keeps only the frames)",
    )
    p.set_defaults(handler=run_replay)


def load_replay(args: argparse.Namespace, contents: LogContents | LogFile | None = None) -> Replay:
    """The Replay that ``ppf replay``'s options ask for (``args.log``, ``args.speed``,
    ``args.start``), positioned and paced; every problem is one ValueError line. ``contents``:
    the log already opened (or read)."""
    speed = _option_speed(args.speed)
    start = parse_start(args.start) if args.start is not None else None
    if contents is None:
        replay = Replay.from_log(args.log)
    elif isinstance(contents, LogFile):
        replay = Replay.from_file(contents, args.log)
    else:
        replay = Replay.from_contents(contents, args.log)
    replay.speed = speed
    if start is not None:
        start.apply(replay)
    return replay


def _option_speed(speed: float) -> float:
    try:
        return check_speed(speed)
    except ValueError as exc:
        raise ValueError(f"--speed: {exc}") from None


def _check_timing(args: argparse.Namespace) -> None:
    """``--speed`` and ``--start``, checked before anything is read."""
    _option_speed(args.speed)
    if args.start is not None:
        parse_start(args.start)


def run_replay(args: argparse.Namespace) -> int:
    if args.gcs or (args.to is None and args.plot is None and args.export is None):
        return _replay_gcs(args)  # LOG alone: watch it, as --gcs
    _check_timing(args)  # every option before the (slow) log read
    if args.to is not None:
        check_url(args.to)
    if args.export is not None:
        from ppf.telemetry.log import export_log

        counts = export_log(args.log, args.export)
        cut = "" if counts["complete"] else " (the log was cut short: what it recovers)"
        print(f"{args.export}: {counts['records']} records, {counts['decoded']} frames decoded{cut}")
    if args.plot is not None:
        from ppf.figures import plot_log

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
    from ppf.telemetry.stream import stream

    return stream(replay, args.to)


def _replay_gcs(args: argparse.Namespace) -> int:
    """The log in the terminal ground station's screens, on the log's clock."""
    if args.to is not None or args.plot is not None or args.export is not None:
        raise ValueError("--gcs: on its own (it takes the terminal); run --to, --plot or --export separately")
    _check_timing(args)
    if not (sys.stdin.isatty() and sys.stderr.isatty()):  # Textual draws on stderr, reads stdin
        raise ValueError(
            "the replay ground station needs a terminal (stdin and stderr are not one here): "
            "give --to URL (send the frames), --plot OUT.png (draw the log) and/or --export "
            "OUT.mcap (decode it for Foxglove)"
        )
    replay_app(args).run()
    return 0


def replay_app(args: argparse.Namespace):
    """The ground station on the log that ``ppf replay`` opens (``LOG`` alone, or ``--gcs``):
    every option checked before the log is opened, one ValueError line for any problem."""
    from .app import GcsApp
    from .sources import ReplaySource, uploaded_missions

    _check_timing(args)
    log = open_log(args.log)  # the index only: the replay reads the GCS link's frames, nothing else
    replay = load_replay(args, log)
    missions = uploaded_missions(log.contents((topics.GCS_IN, topics.GCS_OUT)))
    return GcsApp(ReplaySource(replay, missions), f"replay {Path(args.log).name}")
