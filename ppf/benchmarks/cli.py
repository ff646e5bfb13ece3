"""``ppf bench``: run the benchmarks and print their figures (``--json`` for machines)."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="speed benchmarks (model, experiments, full stack, ground station)")
    p.add_argument("--json", action="store_true", help="print JSON: {group: {metric: value}}")
    p.add_argument("--quick", action="store_true", help="a smoke run: short runs, noisy figures")
    p.set_defaults(handler=run_bench)


def anchored(results: dict) -> dict:
    """The full stack's figures in units of the model measured in the same run (one RK4 step of
    the 8-DOF model, ``model.rk4_steps_per_s``): machines of one kind differ ~3× in speed, the
    ratios much less. Targets (issue 14): tick work ≤ 100 steps, latency p99 ≤ 300 steps."""
    rk4_us = 1e6 / results["model"]["rk4_steps_per_s"]
    full, latency = results["fullstack"], results["autopilot"]
    return {
        "rk4_step_us": rk4_us,
        "tick_work_rk4_steps": full["tick_work_us"] / rk4_us,
        "tick_work_nolog_rk4_steps": full["tick_work_nolog_us"] / rk4_us,
        "latency_p99_rk4_steps": 1000.0 * latency["latency_p99_ms"] / rk4_us,
        "circle_over_model": results["experiment"]["circle_over_model"],
        "monte_carlo_over_model": results["experiment"]["monte_carlo_over_model"],
    }


def run_bench(args: argparse.Namespace) -> int:
    from ppf.benchmarks import experiment, fullstack, gcs, model

    results = {"model": model.run(quick=args.quick), "experiment": experiment.run(quick=args.quick)}
    full = fullstack.run(quick=args.quick)
    latency = {k.removeprefix("autopilot_"): full.pop(k) for k in list(full) if k.startswith("autopilot_")}
    results["fullstack"], results["autopilot"] = full, latency
    results["gcs"] = gcs.run(quick=args.quick)

    from ppf.benchmarks import replay  # issue 14: writing, opening and plotting logs

    results["replay"] = replay.run(quick=args.quick)
    results["anchored"] = anchored(results)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for group, figures in results.items():
        for name, value in figures.items():
            print(f"{group}.{name:28s} {value:14.6g}")
    return 0
