"""The ``ppf`` command line: one console script, one subcommand per job.

Owns: argument dispatch and the error policy. Each subcommand's options and code live in
the package it belongs to (``ppf.sitl.cli``, ``ppf.benchmarks.cli``, ...); this module only wires
them together. A user mistake (bad file, bad value) is one line on stderr and exit code 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ppf import __version__

# The ground station's commands: their parsers import neither the model nor the autopilot, so
# ``ppf replay LOG --gcs`` does not wait a second for modules it never uses.
GROUND_STATION_COMMANDS = ("gcs", "replay")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Every command's parser; with ``command`` one of GROUND_STATION_COMMANDS, only theirs."""
    from ppf.gcs import cli as gcs_cli

    parser = argparse.ArgumentParser(
        prog="ppf", description="Powered-parafoil autopilot, simulator and ground station."
    )
    parser.add_argument("--version", action="version", version=f"ppf {__version__}")
    parser.add_argument(
        "--reference-fc",
        action="store_true",
        help="fly the readable pure-Python flight computer instead of the compiled one (debugging; "
        "the processes ppf starts inherit it as PPF_FLIGHT_COMPUTER=reference)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    if command in GROUND_STATION_COMMANDS:
        gcs_cli.register(sub)
        return parser

    from ppf.autopilot import app as autopilot_app
    from ppf.benchmarks import cli as bench_cli
    from ppf.experiments import cli as experiment_cli
    from ppf.gcs import mavproxy
    from ppf.sitl import app as sitl_app
    from ppf.sitl import cli as sitl_cli
    from ppf.stack import fly
    from ppf.transport import ptypair, signing

    sitl_cli.register(sub)
    sitl_app.register(sub)
    autopilot_app.register(sub)
    experiment_cli.register(sub)
    fly.register(sub)
    ptypair.register(sub)
    signing.register(sub)
    bench_cli.register(sub)
    gcs_cli.register(sub)
    mavproxy.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    if args.reference_fc:
        os.environ["PPF_FLIGHT_COMPUTER"] = "reference"  # ppf.autopilot.compiled.FLIGHT_COMPUTER_ENV
    try:
        return int(args.handler(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"ppf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ppf {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
