"""``ppf mavproxy-modes``: teach MAVProxy (and every pymavlink tool) ppf's mode names.

pymavlink names a generic autopilot's modes from a table keyed by vehicle type, and has none
for a parafoil, so MAVProxy shows ``Mode(67371008)`` and its ``mode AUTO``, ``auto``, ``rtl``
and ``loiter`` fail. pymavlink extends that table from ``~/.pymavlink/custom_mode_map.json``
when it is imported; this command writes ppf's entry there
(:func:`ppf.protocol.modes.pymavlink_mode_map`: IDLE, AUTO, LOITER, RTL for MAV_TYPE_PARAFOIL),
keeping every other vehicle type's entry the file already has. docs/modes.md says why this
route and not declaring PX4's autopilot type.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ppf.protocol.modes import pymavlink_mode_map


def map_path() -> Path:
    """Where pymavlink looks for it (``~`` as pymavlink expands it: $HOME)."""
    return Path(os.path.expanduser(os.path.join("~", ".pymavlink", "custom_mode_map.json")))


def merged_map(path: Path) -> dict:
    """The file's map with ppf's entry in it; ValueError naming the file if it is not a JSON
    object (it is the user's: never overwritten blind)."""
    current: dict = {}
    if path.exists():
        try:
            current = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not readable as JSON ({exc}); fix or remove it first") from None
        if not isinstance(current, dict):
            raise ValueError(f"{path}: not a JSON object of vehicle types; fix or remove it first")
    return {**current, **pymavlink_mode_map()}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "mavproxy-modes",
        help="give MAVProxy ppf's mode names (writes pymavlink's custom mode map)",
        description="Write ppf's entry into ~/.pymavlink/custom_mode_map.json, so that MAVProxy shows "
        "the mode by name (IDLE, AUTO, LOITER, RTL) and takes 'mode AUTO', 'auto', 'rtl' and "
        "'loiter'. Other entries in the file are kept.",
    )
    p.add_argument("--print", action="store_true", help="print the merged map instead of writing it")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    path = map_path()
    text = json.dumps(merged_map(path), indent=1, sort_keys=True) + "\n"
    if args.print:
        sys.stdout.write(text)
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    print(f"ppf mavproxy-modes: wrote {path} (MAVProxy: mode AUTO / auto / rtl / loiter)", file=sys.stderr)
    return 0
