"""Monte-Carlo over payload mass (paper §4.3): the circle with wind, m_p ~ U(76.5 ± 30 %) kg.

Runs are independent and seeded: run i draws its mass from ``numpy.random.default_rng(seed)``
in order, so the same seed gives the same masses and, the flights being deterministic, the
same metrics whichever executor runs them. Local runs use a process pool (``workers``); with
``scheduler="tcp://HOST:PORT"`` they go to a dask.distributed cluster instead.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace

import numpy as np

from .scenarios import Scenario, circle

NOMINAL_MASS_KG = 76.5
SPREAD = 0.30


def masses(runs: int, seed: int) -> list[float]:
    rng = np.random.default_rng(seed)
    return [
        float(m) for m in rng.uniform(NOMINAL_MASS_KG * (1 - SPREAD), NOMINAL_MASS_KG * (1 + SPREAD), runs)
    ]


def _one(args: tuple[Scenario, str]) -> dict:
    scenario, controller = args
    m, log = scenario.run(controller)
    m["payload_mass_kg"] = scenario.payload_mass_kg
    every = max(1, round(scenario.control_rate_hz))  # 1 Hz series for the envelope figure
    h_err = -log["states"][::every, 2] - log["alt_target_m"][::every]
    m["_series"] = {
        "t_s": log["t_s"][::every],
        "cross_track_m": log["cross_track_m"][::every],
        "alt_error_m": h_err,
    }
    return m


def run(
    controller: str,
    runs: int = 50,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    base: Scenario | None = None,
    progress: bool = True,
) -> list[dict]:
    """Metrics of every run, in run order."""
    if runs < 1:
        raise ValueError(f"--runs: must be >= 1, got {runs}")
    base = base or circle()
    jobs = [(replace(base, name="monte-carlo", payload_mass_kg=m, seed=seed + i), controller)
            for i, m in enumerate(masses(runs, seed))]  # fmt: skip
    return execute(jobs, workers, scheduler, progress, f"monte-carlo {controller}")


def run_seeds(
    base: Scenario, controller: str, seeds: range, workers: int | None = None, scheduler: str | None = None
) -> list[dict]:
    """Metrics of ``base`` flown once per seed (its turbulence and sensor noise), in seed order."""
    jobs = [(replace(base, seed=s), controller) for s in seeds]
    return execute(jobs, workers, scheduler, True, f"{base.name} {controller}")


def execute(
    jobs: list[tuple[Scenario, str]], workers: int | None, scheduler: str | None, progress: bool, label: str
) -> list[dict]:
    """Fly every (scenario, controller) job: on a dask cluster, a process pool or in this process."""
    if scheduler:
        return _run_dask(jobs, scheduler)
    workers = workers or os.cpu_count() or 1
    results: list[dict | None] = [None] * len(jobs)
    with _Progress(progress, label, len(jobs)) as advance:
        if workers == 1:
            for i, job in enumerate(jobs):
                results[i] = _one(job)
                advance()
        else:
            # Load the compiled loop here first: forked workers inherit it and start flying at
            # once, rather than each loading it from numba's cache (or compiling it) again.
            circle(duration_s=0.1).run(jobs[0][1])
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(_one, job): i for i, job in enumerate(jobs)}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    advance()
    return [r for r in results if r is not None]


def _run_dask(jobs: list, scheduler: str) -> list[dict]:
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - dask is a dependency
        raise ValueError("--scheduler needs dask.distributed (pip install 'dask[distributed]')") from None
    try:
        client = Client(scheduler, timeout=10)
    except OSError as exc:
        raise ValueError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    with client:
        futures = client.map(_one, jobs, pure=False)
        return client.gather(futures)


class _Progress:
    """A rich progress bar on stderr (or nothing when disabled or not a terminal)."""

    def __init__(self, enabled: bool, label: str, total: int) -> None:
        self.enabled, self.label, self.total = enabled and sys.stderr.isatty(), label, total

    def __enter__(self) -> Callable[[], None]:
        if not self.enabled:
            return lambda: None
        from rich.console import Console
        from rich.progress import Progress

        self._bar = Progress(console=Console(stderr=True), transient=True)
        self._bar.__enter__()
        task = self._bar.add_task(self.label, total=self.total)
        return lambda: self._bar.advance(task)

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self._bar.__exit__(*exc)


def summary(results: list[dict]) -> dict:
    """Aggregate figures plus the per-run lists; how many runs converged (metrics.converged)."""
    keys = (
        "lateral_max_after_wind_m",
        "altitude_settling_s",
        "final_cross_track_m",
        "final_altitude_error_m",
        "payload_mass_kg",
        "saturation_fraction_lateral",
        "saturation_fraction_thrust",
    )
    out: dict = {"runs": len(results)}
    for k in keys:
        values = [r[k] for r in results]
        out[k] = values
        finite = [v for v in values if not math.isnan(v)]
        out[f"{k}_min"] = min(finite) if finite else math.nan
        out[f"{k}_max"] = max(finite) if finite else math.nan
    from .metrics import converged

    verdicts = [converged(r) for r in results]
    out["converged_runs"] = sum(verdicts)
    out["all_converged"] = all(verdicts)
    return out
