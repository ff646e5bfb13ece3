"""How small can the cross-track error after the circle's wind step be, for any brake command?

Owns ``ppf experiment wind-bound``: a lower-bound estimate for ``lateral_max_after_wind_m``
that does not depend on our controller. The circle is flown with the flight computer up to
the wind step; from the truth state there, the brake is then chosen by open-loop
optimisation *with perfect foresight of the wind* (piecewise-constant δa over
``piece_s``-second intervals, the thrust held at its value at the step) to minimise the
largest |e_p| over the following ``horizon_s`` seconds. The model's own actuator dynamics
(brake lag and 1/s slew, docs/model.md §9) apply, as for every controller.

A feedback controller cannot beat this: it sees the wind only through its effect and has
no more authority. The optimiser (SLSQP on the epigraph form, several seeded starts) finds
a local optimum, so the figure is an estimate of the bound from above; the starts' spread is
reported. The physics that sets it: a brake deflection first rolls and yaws the system the
wrong way (the payload swings out, a non-minimum-phase response of ~1.5 s), and the brake
slews at 1/s, so the heading cannot take up the new crab angle for ~2 s while the crosswind
carries the vehicle off the path.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.optimize

from ppf.sitl.model import Simulator

from .runner import fly
from .scenarios import Scenario, circle


def _state_at_wind(scenario: Scenario, controller: str) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Truth state and last command at the wind time, flown closed-loop up to it."""
    setup = scenario.setup(controller)
    tick = setup.flight.dt_s
    log = fly(replace(setup, duration_s=scenario.wind_time_s + tick)).arrays()
    delta_a, _, thrust = log["commands"][-1]
    return log["states"][-1], (float(delta_a), 0.0, float(thrust))


def wind_step_bound(
    scenario: Scenario | None = None,
    controllers: tuple[str, ...] = ("smc", "ladrc"),
    horizon_s: float = 20.0,
    piece_s: float = 0.5,
    starts: int = 4,
    seed: int = 0,
) -> dict:
    """Best peak |e_p| found after the wind step (from the state the first controller flew to),
    and each controller's ``lateral_max_after_wind_m`` for comparison."""
    scenario = scenario or circle()
    if scenario.wind_ned_m_s is None:
        raise ValueError("wind-bound: the scenario has no wind step")
    setup = scenario.setup(controllers[0])
    x_w, (da_w, _, thrust_w) = _state_at_wind(scenario, controllers[0])
    path = setup.path
    dt = setup.dt_s
    steps_per_piece = round(piece_s / dt)
    n_pieces = round(horizon_s / piece_s)
    actuators0 = (max(-da_w, 0.0), max(da_w, 0.0), thrust_w)

    def peak_profile(u: np.ndarray) -> np.ndarray:
        sim = Simulator(setup.params, x_w, wind=setup.wind, dt_s=dt, t0_s=scenario.wind_time_s,
                        actuators0=actuators0)  # fmt: skip
        commands = np.zeros((n_pieces * steps_per_piece, 3))
        commands[:, 0] = np.repeat(np.clip(u, -1.0, 1.0), steps_per_piece)
        commands[:, 2] = thrust_w
        states = sim.advance_commands(commands).states
        seg = path.segments[0]
        return np.array([abs(seg.project(s[0], s[1]).cross_track_m) for s in states[::5]])

    # Epigraph form: minimise s subject to s ≥ |e_p(t_k)| at every sampled t_k.
    def objective(z: np.ndarray) -> float:
        return float(z[-1])

    def constraint(z: np.ndarray) -> np.ndarray:
        return z[-1] - peak_profile(z[:-1])

    rng = np.random.default_rng(seed)
    results = []
    for k in range(starts):
        u0 = np.full(n_pieces, da_w) if k == 0 else rng.uniform(-1.0, 1.0, n_pieces)
        z0 = np.append(u0, peak_profile(u0).max())
        res = scipy.optimize.minimize(
            objective,
            z0,
            method="SLSQP",
            bounds=[(-1.0, 1.0)] * n_pieces + [(0.0, None)],
            constraints=[{"type": "ineq", "fun": constraint}],
            options={"maxiter": 200, "ftol": 1e-4},
        )
        results.append((float(peak_profile(res.x[:-1]).max()), np.clip(res.x[:-1], -1.0, 1.0)))
    best, best_u = min(results, key=lambda r: r[0])
    w = np.asarray(scenario.wind_ned_m_s, dtype=float)
    flown = {c: scenario.run(c)[0]["lateral_max_after_wind_m"] for c in controllers}
    return {
        "wind_m_s": float(math.hypot(w[0], w[1])),
        "horizon_s": horizon_s,
        "piece_s": piece_s,
        "bound_lateral_max_after_wind_m": best,
        "bound_starts_m": [r[0] for r in results],
        "bound_delta_a": [round(float(v), 3) for v in best_u],
        "delta_a_at_step": da_w,
        "lateral_max_after_wind_m": flown,
        "paper_m": {"smc": 0.65, "ladrc": 0.97},
    }
