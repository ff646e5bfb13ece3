"""Model speed: right-hand-side calls per second, RK4 steps per second, real-time factor, and
the numba compile cost (cold cache and warm on-disk cache, each in a fresh process).

All timings are best-of-N wall clock on one core, after compilation, inside compiled loops
(a Python→numba call costs more than the right-hand side itself).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit

from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.model.dynamics import N_AUX, N_STATE, N_UNKNOWN, cached_constants, derivatives, rhs
from ppf.sitl.model.integrator import integrate

PAPER_IC = np.array(PAPER_INITIAL_STATE)


@njit(cache=True)
def _rhs_loop(x, n, cs):
    xdot = np.empty(N_STATE)
    X = np.empty(N_UNKNOWN)
    aux = np.empty(N_AUX)
    acc = 0.0
    for k in range(n):
        x[12] = 1e-9 * k  # vary the input so nothing is hoisted out of the loop
        rhs(x, 0.0, 0.195, 150.0, 1.0, 2.0, 0.0, cs, xdot, X, aux)
        acc += xdot[8]
    return acc


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


_COMPILE_PROBE = """
import time, numpy as np
t0 = time.perf_counter()
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params, simulate
t1 = time.perf_counter()
simulate(default_params(), np.array(PAPER_INITIAL_STATE), 0.01)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _compile_seconds(cache_dir: str) -> tuple[float, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _COMPILE_PROBE],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    import_s, first_call_s = (float(v) for v in out.stdout.split())
    return import_s, first_call_s


def run(quick: bool = False) -> dict:
    p = default_params()
    cs = cached_constants(p)
    dt = 0.01
    repeats = 3 if quick else 5

    n_rhs = 100_000 if quick else 1_000_000
    x = PAPER_IC.copy()
    _rhs_loop(x, 10, cs)
    t_rhs = _best(lambda: _rhs_loop(x, n_rhs, cs), repeats)

    n_steps = 10_000 if quick else 100_000  # 100 s / 1000 s of flight at 100 Hz
    commands = np.tile([0.195, 0.0, 150.5], (n_steps, 1))
    winds = np.tile([1.0, 2.0, 0.0], (n_steps, 1))
    states = np.empty((n_steps + 1, N_STATE))
    applied = np.empty((n_steps, 3))
    tension = np.empty(n_steps)
    act0 = np.zeros(3)
    integrate(PAPER_IC, act0, commands[:10], winds[:10], dt, cs, states, applied, tension)
    t_rk4 = _best(
        lambda: integrate(PAPER_IC, act0, commands, winds, dt, cs, states, applied, tension), repeats
    )

    n_py = 20_000
    t_py = _best(
        lambda: [derivatives(0.0, PAPER_IC, (0.195, 0.0, 150.5), (1.0, 2.0, 0.0), p) for _ in range(n_py)], 2
    )

    with tempfile.TemporaryDirectory(prefix="ppf-numba-") as cache_dir:
        _, cold = _compile_seconds(cache_dir)
        import_s, warm = _compile_seconds(cache_dir)

    steps_per_s = n_steps / t_rk4
    return {
        "rhs_calls_per_s": n_rhs / t_rhs,
        "rhs_us": t_rhs / n_rhs * 1e6,
        "rk4_steps_per_s": steps_per_s,
        "realtime_factor": steps_per_s * dt,
        "derivatives_python_call_us": t_py / n_py * 1e6,
        "compile_s": cold,
        "compile_cached_s": warm,
        "import_s": import_s,
    }


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
