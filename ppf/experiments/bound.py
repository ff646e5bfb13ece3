"""How small can the cross-track error after the circle's wind step be, for any brake command?

Owns ``ppf experiment wind-bound``: for each controller, a lower-bound estimate for its
``lateral_max_after_wind_m`` from the state *that controller* flew to. The circle is flown
closed-loop with the controller (and the scenario's actuators, ``Scenario.actuators``); from
its truth state and actuator state at the wind step, the brake is then chosen by open-loop
optimisation *with perfect foresight of the wind*: piecewise-constant δa (``piece_s`` pieces
for the first ``fine_s`` seconds, ``coarse_piece_s`` pieces after; by default 0.25 s over all),
the thrust as the controller commanded it, minimising the largest |e_p| over the following
``horizon_s`` seconds. The model's own actuator dynamics (docs/model.md §9) apply, as for
every controller.

A feedback controller cannot beat this: it sees the wind only through its effect and has no
more authority. The optimiser (SLSQP on the epigraph form) finds local optima, so the figure
is an estimate of the bound from above. It starts from the controller's own schedule after the
step (its flown δa, one mean per piece), from the brake held at the step, from full brake
toward the new crab angle for ``CRAB_BRAKE_S`` then back, and from ``Search.starts`` seeded random
schedules; every start's result is reported. The flown schedule itself, replayed open-loop
tick by tick, is a candidate too, so a bound never exceeds what its controller flew.

The physics that sets it (measured on this model from the SMC's state at the step): the wind
drags the vehicle off the path faster than the brake can pull it back. With the brake held,
the step puts it 0.4 m off after 1 s and 2.1 m after 2 s. The brake acts on the track only
through a chain of lags: brake → yaw acceleration (≈0.3 rad/s² per unit, docs/model.md §8) →
heading → course, and the course lags the heading while the payload slips sideways (its
lateral velocity runs against the turn for ~2 s). Half a unit of extra brake from the step
moves the track 3 cm in the first second and 0.4 m in two (the right way from the start:
the track's response is slow, not non-minimum-phase). The realistic brake also slews at 1/s
(a full reversal takes 2 s); the ideal plant (``--actuators ideal``) lifts that, not the rest
of the chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.optimize

from ppf.missions.geometry import Arc, Segment
from ppf.sitl.model import Params, Simulator

from .runner import FlightSetup
from .scenarios import Scenario, circle

PAPER_M = {"smc": 0.65, "ladrc": 0.97}
CRAB_BRAKE_S = (1.0, 2.0)  # full brake toward the new crab angle for this long, then back
FD_STEP = 1e-6  # forward difference in δa: far above the RK4 loop's round-off (~1e-13 m)


@dataclass(frozen=True)
class Search:
    """The open-loop problem's resolution and the optimiser's effort.

    0.25 s pieces over the whole 20 s horizon (80 pieces) cost 4-20 s per start (SMC, 2 busy
    cores; ~140 s for both controllers' 12 starts): about twice 0.25 s to 6 s and 1 s after
    (``fine_s=6``: 38 pieces), which found the same peaks to 1 mm from the same starts, the
    peak being decided in the first seconds."""

    horizon_s: float = 20.0
    piece_s: float = 0.25  # the brake's resolution up to fine_s
    fine_s: float = 20.0
    coarse_piece_s: float = 1.0  # after fine_s
    starts: int = 2  # seeded random starts, beside the structured ones
    maxiter: int = 100  # SLSQP iterations per start
    # A controller that reacts this late: the pieces that begin before it are the controller's
    # own (its flown δa), only the rest is chosen. 0: the bound proper.
    reaction_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("horizon_s", "piece_s", "fine_s", "coarse_piece_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        if not (math.isfinite(self.reaction_s) and self.reaction_s >= 0):
            raise ValueError(f"reaction_s: must be >= 0, got {self.reaction_s!r}")
        if self.starts < 0 or self.maxiter < 1:
            raise ValueError(f"starts >= 0 and maxiter >= 1, got {self.starts!r}, {self.maxiter!r}")


def piece_steps(
    horizon_s: float, piece_s: float, fine_s: float, coarse_piece_s: float, dt_s: float
) -> np.ndarray:
    """Model steps per piece: ``piece_s`` pieces to ``fine_s``, ``coarse_piece_s`` ones after (the
    last one cut at the horizon)."""
    edges = [0.0]
    while edges[-1] < horizon_s - 1e-9:
        length = piece_s if edges[-1] < fine_s - 1e-9 else coarse_piece_s
        edges.append(min(horizon_s, edges[-1] + length))
    steps = np.diff(np.round(np.asarray(edges) / dt_s).astype(int))
    return steps[steps > 0]


def _abs_cross_track(seg: Segment, ne: np.ndarray) -> np.ndarray:
    """|e_p| of each (N, E) row: vectorised for the circle's arc, else the segment's projection."""
    if isinstance(seg, Arc):
        return np.abs(np.hypot(ne[:, 0] - seg.center_ne[0], ne[:, 1] - seg.center_ne[1]) - seg.radius_m)
    return np.array([abs(seg.project(n, e).cross_track_m) for n, e in ne])


class _Problem:
    """One controller's open-loop problem: the model from its state at the step, the thrust it
    commanded after it, and |e_p| sampled at its control ticks (where the metric samples it)."""

    def __init__(
        self, setup: FlightSetup, wind_time_s: float, commands: np.ndarray, steps: np.ndarray
    ) -> None:
        self.params: Params = setup.params
        self.wind, self.dt, self.t0 = setup.wind, setup.dt_s, wind_time_s
        self.seg = setup.path.segments[0]
        self.every = round(setup.flight.dt_s / setup.dt_s)  # model steps per control tick
        k_w = round(wind_time_s / setup.dt_s)
        n = int(steps.sum())
        # The closed loop replayed open-loop to the step: the same RK4 steps, so the same state and
        # actuator state (δL, δR, T) as the flight had there.
        sim = Simulator(setup.params, np.array(setup.x0), wind=setup.wind, dt_s=setup.dt_s)
        sim.advance_commands(commands[:k_w])
        self.x0, self.act0 = sim.x.copy(), sim.actuators.copy()
        self.flown = commands[k_w : k_w + n].copy()  # (δa, 0, T) per model step after the step
        self.steps = steps
        self.starts_at = np.concatenate(([0], np.cumsum(steps)[:-1]))
        self.n = n

    @property
    def delta_a_at_step(self) -> float:
        return float(self.act0[1] - self.act0[0])  # δa = δR − δL as the brakes stand

    def commands(self, u: np.ndarray) -> np.ndarray:
        c = self.flown.copy()
        c[:, 0] = np.repeat(np.clip(u, -1.0, 1.0), self.steps)
        return c

    def run(
        self, commands: np.ndarray, from_step: int = 0, base: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(states, applied actuators) over the horizon; with ``base``, a run of the same commands
        up to ``from_step``, only the steps from there on are integrated."""
        x, act = (base[0][from_step], base[1][from_step - 1]) if base and from_step else (self.x0, self.act0)
        t0 = self.t0 + from_step * self.dt
        sim = Simulator(self.params, x, wind=self.wind, dt_s=self.dt, t0_s=t0, actuators0=act)
        tr = sim.advance_commands(commands[from_step:])
        if not (base and from_step):
            return tr.states, tr.actuators
        return np.vstack((base[0][:from_step], tr.states)), np.vstack((base[1][:from_step], tr.actuators))

    def errors(self, states: np.ndarray) -> np.ndarray:
        """|e_p| at the control ticks t_w, t_w + tick, … before the horizon's end."""
        return _abs_cross_track(self.seg, states[: self.n : self.every, :2])

    def peak(self, commands: np.ndarray) -> float:
        return float(self.errors(self.run(commands)[0]).max())


def _optimise(
    prob: _Problem, u0: np.ndarray, maxiter: int, pinned: np.ndarray | None = None
) -> tuple[float, np.ndarray, int, bool]:
    """SLSQP on the epigraph form (minimise s subject to s ≥ |e_p(t_k)| at every tick t_k), with
    a causal forward-difference Jacobian: piece j's value changes nothing before piece j, so
    its perturbed flight starts there, from the nominal one's state (half the cost). Pieces
    ``pinned`` keep their value in ``u0``."""
    pinned = np.zeros(u0.size, dtype=bool) if pinned is None else pinned
    cache: dict[bytes, tuple] = {}

    def nominal(u: np.ndarray):
        key = u.tobytes()
        if key not in cache:
            cache.clear()
            base = prob.run(prob.commands(u))
            cache[key] = (base, prob.errors(base[0]))
        return cache[key]

    def constraint(z: np.ndarray) -> np.ndarray:
        return z[-1] - nominal(z[:-1])[1]

    def jacobian(z: np.ndarray) -> np.ndarray:
        u = z[:-1]
        base, e0 = nominal(u)
        jac = np.zeros((e0.size, u.size + 1))
        jac[:, -1] = 1.0
        for j, start in enumerate(prob.starts_at):
            if pinned[j]:
                continue  # its value cannot change: its column is never used
            h = FD_STEP if u[j] + FD_STEP <= 1.0 else -FD_STEP  # stay inside the brake's range
            up = u.copy()
            up[j] += h
            states, _ = prob.run(prob.commands(up), int(start), base)
            jac[:, j] = -(prob.errors(states) - e0) / h
        return jac

    z0 = np.append(u0, nominal(u0)[1].max())
    res = scipy.optimize.minimize(
        lambda z: float(z[-1]),
        z0,
        jac=lambda z: np.eye(z.size)[-1],
        method="SLSQP",
        bounds=[(v, v) if p else (-1.0, 1.0) for v, p in zip(u0, pinned, strict=True)] + [(0.0, None)],
        constraints=[{"type": "ineq", "fun": constraint, "jac": jacobian}],
        options={"maxiter": maxiter, "ftol": 1e-4},  # 0.1 mm on the peak: far below its spread
    )
    u = np.clip(res.x[:-1], -1.0, 1.0)
    return float(nominal(u)[1].max()), u, int(res.nit), bool(res.success)


def _structured_starts(prob: _Problem, wind_ned: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The controller's own schedule, the brake held, and full brake toward the new crab angle."""
    flown = np.add.reduceat(prob.flown[:, 0], prob.starts_at) / prob.steps
    hold = np.full(prob.steps.size, prob.delta_a_at_step)
    course = prob.seg.project(prob.x0[0], prob.x0[1]).course_rad
    # The wind's push to the left of the path (e_p > 0 is left). δa > 0 turns right, so into a
    # wind pushing left the new crab angle is to the right.
    push_left = wind_ned[0] * math.sin(course) - wind_ned[1] * math.cos(course)
    side = 1.0 if push_left > 0 else -1.0
    t_piece = prob.starts_at * prob.dt
    starts = [("flown", flown), ("hold", hold)]
    for t1 in CRAB_BRAKE_S:
        starts.append((f"crab brake {t1:g} s", np.where(t_piece < t1 - 1e-9, side, hold)))
    return starts


def controller_bound(
    scenario: Scenario, controller: str, rng: np.random.Generator, search: Search | None = None
) -> dict:
    """One controller: its flight, and the best peak |e_p| any brake schedule reaches from its
    state at the step; the random starts drawn from ``rng``."""
    search = search or Search()
    setup = scenario.setup(controller)
    metrics, log = scenario.run(controller)
    tick = setup.flight.dt_s
    horizon_s = min(search.horizon_s, scenario.duration_s - scenario.wind_time_s)  # what was flown
    steps = piece_steps(horizon_s, search.piece_s, search.fine_s, search.coarse_piece_s, setup.dt_s)
    commands = np.repeat(log["commands"], round(tick / setup.dt_s), axis=0)
    prob = _Problem(setup, scenario.wind_time_s, commands, steps)
    wind = np.asarray(scenario.wind_ned_m_s, dtype=float)
    candidates = _structured_starts(prob, wind)
    candidates += [(f"random {i + 1}", rng.uniform(-1.0, 1.0, steps.size)) for i in range(search.starts)]
    # Reacting late: until reaction_s the brake is what the controller flew (one mean per piece).
    pinned = prob.starts_at * prob.dt < search.reaction_s - 1e-9
    flown_u = candidates[0][1]
    results = []
    for name, u0 in candidates:
        u0 = np.where(pinned, flown_u, u0)
        start_m = prob.peak(prob.commands(u0))
        found_m, u, nit, converged = _optimise(prob, u0, search.maxiter, pinned)
        if start_m < found_m:  # SLSQP may end worse than it began: the start is a schedule too
            found_m, u = start_m, np.clip(u0, -1.0, 1.0)
        results.append(
            {
                "start": name,
                "start_m": start_m,
                "found_m": found_m,
                "iterations": nit,
                "converged": converged,
                "_u": u,
            }
        )
    # The flown schedule exactly (per tick, not per piece), replayed open-loop: it reproduces the
    # flight over the horizon, so with it among the candidates the bound is ≤ the controller's
    # own peak after the wind by construction (the peak over the horizon ≤ over the whole rest).
    replayed_m = prob.peak(prob.flown)
    best = min(results, key=lambda r: r["found_m"])
    if search.reaction_s > 0:  # the per-tick replay is not pinned the same way: leave it out
        replayed_m = math.inf
    bound = min(best["found_m"], replayed_m)
    flown_m = metrics["lateral_max_after_wind_m"]
    return {
        "bound_lateral_max_after_wind_m": bound,
        "lateral_max_after_wind_m": flown_m,
        "ratio_to_bound": flown_m / bound if bound > 0 else math.inf,
        "lateral_max_in_horizon_m": replayed_m if math.isfinite(replayed_m) else None,
        "best_start": best["start"] if best["found_m"] <= replayed_m else "flown, per tick",
        "best_delta_a": [round(float(v), 3) for v in best["_u"]] if best["found_m"] <= replayed_m else None,
        "starts": [{k: v for k, v in r.items() if k != "_u"} for r in results],
        "delta_a_at_step": prob.delta_a_at_step,
        "reaction_s": search.reaction_s,
    }


def wind_step_bound(
    scenario: Scenario | None = None,
    controllers: tuple[str, ...] = ("smc", "ladrc"),
    search: Search | None = None,
    seed: int = 0,
) -> dict:
    """Each controller's bound (from its own state at the step) next to its flown peak.

    Every controller's random starts come from a fresh ``numpy.random.default_rng(seed)``, so a
    controller's figures do not depend on which others are computed with it."""
    scenario = scenario or circle()
    search = search or Search()
    if scenario.wind_ned_m_s is None:
        raise ValueError("wind-bound: the scenario has no wind step")
    if scenario.duration_s <= scenario.wind_time_s:
        raise ValueError("wind-bound: the flight ends before the wind step")
    per = {c: controller_bound(scenario, c, np.random.default_rng(seed), search) for c in controllers}
    horizon_s = min(search.horizon_s, scenario.duration_s - scenario.wind_time_s)
    w = scenario.wind_ned_m_s
    return {
        "wind_m_s": math.hypot(w[0], w[1]),
        "actuators": scenario.actuators,
        "horizon_s": horizon_s,
        "piece_s": search.piece_s,
        "fine_s": min(search.fine_s, horizon_s),
        "coarse_piece_s": search.coarse_piece_s,
        "controllers": per,
        "paper_m": PAPER_M,
    }


def reaction_sweep(
    scenario: Scenario, controller: str, delays_s: tuple[float, ...], search: Search | None = None
) -> list[dict]:
    """What reaction time costs: the bound from ``controller``'s state when the brake stays the
    controller's own for the first ``delay`` seconds after the step (no random starts: the
    structured ones decide it, see the module docstring), for each delay."""
    search = replace(search or Search(), starts=0)
    out = []
    for d in delays_s:
        r = controller_bound(scenario, controller, np.random.default_rng(0), replace(search, reaction_s=d))
        out.append({"reaction_s": d, "bound_lateral_max_after_wind_m": r["bound_lateral_max_after_wind_m"]})
    return out
