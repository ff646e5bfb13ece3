"""Experiment speed: one 400 s circle in-process (after compile), and the 50-run Monte-Carlo
on all local cores. Targets: ≤ 0.3 s and ≤ 10 s on 2 cores."""

from __future__ import annotations

import os
import time

from ppf.experiments import montecarlo
from ppf.experiments.scenarios import circle


def run(quick: bool = False) -> dict:
    scenario = circle()
    scenario.run("smc")  # compile and warm up
    best = float("inf")
    for _ in range(1 if quick else 3):
        t0 = time.perf_counter()
        scenario.run("smc")
        best = min(best, time.perf_counter() - t0)
    runs = 4 if quick else 50
    t0 = time.perf_counter()
    montecarlo.run("smc", runs=runs, seed=0, progress=False)
    mc = time.perf_counter() - t0
    key = "monte_carlo_50_wall_s" if runs == 50 else f"monte_carlo_{runs}_wall_s"
    return {"circle_wall_s": best, key: mc, "cores": os.cpu_count()}
