"""Experiment speed, each figure beside its anchor measured in the same run.

- ``circle_wall_s``: one 400 s circle in-process (compiled flight computer and loop, after
  compile; target ≤ 0.3 s), beside ``model_alone_circle_s``: the model alone integrating the
  same 40 000 RK4 steps in one compiled call (the floor: no sensors, no flight computer).
  ``circle_over_model`` is their ratio (target ≤ 3).
- ``circle_reference_wall_s``: the same circle with the readable pure-Python flight computer
  (``ppf --reference-fc``), for the speed-up.
- ``monte_carlo_50_wall_s``: the 50-run Monte-Carlo on all local cores (target ≤ 5 s on 2), beside
  ``monte_carlo_model_alone_s`` = 50 model-alone circles / cores; ``monte_carlo_over_model`` is
  their ratio (target ≤ 4).
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from ppf.experiments import montecarlo
from ppf.experiments.runner import fly
from ppf.experiments.scenarios import circle
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.model.dynamics import N_STATE, cached_constants
from ppf.sitl.model.integrator import integrate


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def model_alone_s(duration_s: float, dt_s: float = 0.01, repeats: int = 3) -> float:
    """The model alone over ``duration_s``: level-flight thrust and the paper's wind held."""
    n = round(duration_s / dt_s)
    cs = cached_constants(default_params())
    commands, winds = np.tile([0.0, 0.0, 150.5], (n, 1)), np.tile([1.0, 2.0, 0.0], (n, 1))
    states, applied, tension = np.empty((n + 1, N_STATE)), np.empty((n, 3)), np.empty(n)
    x0, act0 = np.array(PAPER_INITIAL_STATE), np.zeros(3)
    return _best(lambda: integrate(x0, act0, commands, winds, dt_s, cs, states, applied, tension), repeats)


def run(quick: bool = False) -> dict:
    scenario = circle(duration_s=40.0) if quick else circle()
    scenario.run("smc")  # compile (or load from the cache) and warm up
    repeats = 1 if quick else 3
    circle_s = _best(lambda: scenario.run("smc"), repeats)
    model_s = model_alone_s(scenario.duration_s, repeats=repeats)
    reference_s = _best(lambda: fly(replace(scenario.setup("smc"), reference_fc=True)), 1)
    runs = 4 if quick else 50
    cores = os.cpu_count() or 1
    t0 = time.perf_counter()
    montecarlo.run("smc", runs=runs, seed=0, progress=False, base=scenario)
    mc = time.perf_counter() - t0
    mc_model = runs * model_s / min(cores, runs)
    return {
        "circle_wall_s": circle_s,
        "model_alone_circle_s": model_s,
        "circle_over_model": circle_s / model_s,
        "circle_reference_wall_s": reference_s,
        f"monte_carlo_{runs}_wall_s": mc,
        "monte_carlo_model_alone_s": mc_model,
        "monte_carlo_over_model": mc / mc_model,
        "cores": cores,
    }
