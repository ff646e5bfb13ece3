"""``ppf gcs [URL]``: argument handling for the terminal ground station (the app is imported only
when it runs, so other ``ppf`` commands do not pay for Textual)."""

from __future__ import annotations

import argparse

DEFAULT_URL = "udpin:0.0.0.0:14550"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "gcs",
        help="the terminal ground station: monitor, missions, parameters, messages",
        description="Connect to a MAVLink vehicle (ppf autopilot, ArduPilot, PX4) and fly it from the "
        "terminal. Keys are shown in the footer; 1-4 switch tabs, q quits.",
    )
    p.add_argument("url", nargs="?", default=DEFAULT_URL, help="MAVLink URL (default %(default)s)")
    p.add_argument(
        "--baud", type=int, default=57600, help="serial baud rate (default %(default)s, a radio's)"
    )
    p.add_argument("--mission", metavar="FILE", help="open this .plan or WPL 110 file at start")
    p.add_argument("--headless", action="store_true", help=argparse.SUPPRESS)  # benchmarks: no terminal
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ppf.telemetry.link import check_url

    from .app import GcsApp
    from .sources import LinkSource

    check_url(args.url)
    source = LinkSource(args.url, baud=args.baud)
    source.open()  # a port in use or a bad device: one line, before the screen takes over
    if source.error:
        raise ValueError(source.error)
    if args.mission:
        from ppf.missions.formats import load_mission

        load_mission(args.mission)  # a bad file: one line now, not only in the Messages tab
        source.submit(lambda s, now: s.open_mission(args.mission, now))
    GcsApp(source, args.url).run(headless=args.headless)
    return 0
