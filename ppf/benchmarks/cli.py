"""``ppf bench``: run the benchmarks and print their figures (``--json`` for machines)."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="speed benchmarks (model, experiments, full stack, ground station)")
    p.add_argument("--json", action="store_true", help="print JSON: {group: {metric: value}}")
    p.add_argument("--quick", action="store_true", help="a smoke run: short runs, noisy figures")
    p.set_defaults(handler=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from ppf.benchmarks import experiment, fullstack, gcs, model

    results = {"model": model.run(quick=args.quick), "experiment": experiment.run(quick=args.quick)}
    full = fullstack.run(quick=args.quick)
    latency = {k.removeprefix("autopilot_"): full.pop(k) for k in list(full) if k.startswith("autopilot_")}
    results["fullstack"], results["autopilot"] = full, latency
    results["gcs"] = gcs.run(quick=args.quick)

    from ppf.benchmarks import replay  # issue 14: writing, opening and plotting logs

    results["replay"] = replay.run(quick=args.quick)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for group, figures in results.items():
        for name, value in figures.items():
            print(f"{group}.{name:28s} {value:14.6g}")
    return 0
