"""Mission uploads over a bad radio (issue 12): a real ``ppf autopilot`` process, its GCS link
through a seeded :class:`~ppf.transport.LossyRelay` that loses 30 % of the datagrams each way,
and ppf's own ground station (:class:`~ppf.stack.client.GcsClient`, a standard retrying GCS)
uploading one mission after another.

The campaign: 50 uploads of 20 items, then 10 of 200 (``quick``: 2 of each), each a different
seeded line/arc mission. After every upload, the relay is made loss-free for a moment and the
mission is downloaded: an upload counts as ``ok`` when the GCS was told ACCEPTED, and as
``corrupted`` when what the vehicle then holds is neither the mission uploaded nor (for a
failed upload) the one before it. ``failed_but_stored`` counts failed uploads whose mission the
vehicle did take (every ACCEPTED lost). Times are wall seconds from MISSION_COUNT to the end.

``python -m ppf.benchmarks.lossy [--quick] [--json] [--seed N] [--loss P]``; not part of
``ppf bench`` (a full run takes about a quarter of an hour).
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from ppf.missions.examples import random_mission
from ppf.missions.model import MissionItem
from ppf.stack.client import GcsClient, MissionRefused, Timeout
from ppf.stack.launcher import Stack, StackSpec
from ppf.transport import LossDecider, LossyRelay, free_udp_port

LOSS = 0.3  # each way
SEED = 12
UPLOAD_TIMEOUT_S = 900.0  # a deadline against a hang only: the GCS gives up on its own retries


def _upload_and_check(
    gcs: GcsClient, relay: LossyRelay, items: list[MissionItem], before: list[MissionItem], loss: float
) -> dict:
    """One upload through the lossy relay, then a loss-free download to see what the vehicle holds."""
    t0 = time.monotonic()
    error = None
    try:
        gcs.upload(items, timeout_s=UPLOAD_TIMEOUT_S)
    except (MissionRefused, Timeout) as exc:
        error = str(exc)
    wall_s = time.monotonic() - t0
    relay.set_loss(0.0, 0.0)
    try:
        held = gcs.download()
    finally:
        relay.set_loss(loss, loss)
    ok = error is None
    return {
        "ok": ok,
        "wall_s": wall_s,
        "error": error,
        "stored": held == items,
        "corrupted": held != items if ok else held not in (items, before),
    }


def campaign(runs: Sequence[tuple[int, int]], seed: int = SEED, loss: float = LOSS) -> dict:
    """``runs``: (uploads, items per mission) in order. One autopilot, one relay, one GCS."""
    rng = random.Random(seed)
    decider = LossDecider(random.Random(seed + 1), loss, loss)
    gcs_port = free_udp_port()
    results: dict[int, list[dict]] = {count: [] for _, count in runs}
    t_start = time.monotonic()
    with (
        tempfile.TemporaryDirectory(prefix="ppf-lossy-") as tmp,
        LossyRelay(decider, ("127.0.0.1", gcs_port)) as relay,
        Stack(StackSpec(Path(tmp), autopilot_args=("--no-log",), gcs_port=relay.port)) as stack,
    ):
        stack.start("autopilot", stack.autopilot_command())  # the mission protocol needs no SITL
        with GcsClient(f"udpin:127.0.0.1:{gcs_port}", alive=stack.check) as gcs:
            gcs.connect()
            before: list[MissionItem] = []
            for uploads, count in runs:
                for _ in range(uploads):
                    items = random_mission(count, rng)
                    outcome = _upload_and_check(gcs, relay, items, before, loss)
                    results[count].append(outcome)
                    before = items if outcome["stored"] else before
        counts = relay.counts()
    figures: dict = {"loss_each_way": loss, "seed": seed}
    for count, outcomes in results.items():
        walls = [o["wall_s"] for o in outcomes if o["ok"]]
        figures[f"upload{count}_runs"] = len(outcomes)
        figures[f"upload{count}_ok"] = sum(o["ok"] for o in outcomes)
        figures[f"upload{count}_mean_s"] = statistics.fmean(walls) if walls else float("nan")
        figures[f"upload{count}_max_s"] = max(walls) if walls else float("nan")
    every = [o for outcomes in results.values() for o in outcomes]
    figures["corrupted"] = sum(o["corrupted"] for o in every)
    figures["failed_but_stored"] = sum((not o["ok"]) and o["stored"] for o in every)
    figures["errors"] = sorted({o["error"] for o in every if o["error"]})
    figures.update({f"datagrams_{k}": v for k, v in counts.items()})
    figures["wall_s"] = time.monotonic() - t_start
    return figures


def run(quick: bool = False, seed: int = SEED, loss: float = LOSS) -> dict:
    """The campaign: 50 uploads of 20 items and 10 of 200 (``quick``: 2 of each)."""
    return campaign([(2, 20), (2, 200)] if quick else [(50, 20), (10, 200)], seed, loss)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ppf.benchmarks.lossy", description=(__doc__ or "").splitlines()[0]
    )
    parser.add_argument("--quick", action="store_true", help="2 uploads of each size instead of 50 and 10")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--seed", type=int, default=SEED, help=f"missions and losses (default {SEED})")
    parser.add_argument("--loss", type=float, default=LOSS, help=f"loss each way, 0..1 (default {LOSS})")
    args = parser.parse_args(argv)
    figures = run(args.quick, args.seed, args.loss)
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    for name, value in figures.items():
        shown = f"{value:14.6g}" if isinstance(value, float) else f"{value!s:>14}"
        print(f"lossy.{name:28s} {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
