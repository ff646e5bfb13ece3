"""The tuning protocol, as code: ``ppf experiment tune [--gains NAME]``.

One protocol for every gain set (:data:`ppf.autopilot.config.GAIN_SETS`), flown at that set's
control and GPS rates. Rules (the same for both controllers, so the comparison is fair):
1. Only the law differs. Both controllers share each channel's observer (bandwidth ω_o,
   nominal gain b0 and modelled input lag), guidance, prefilter and actuator limits.
2. Each law's own gains are searched on a grid of the same kind: LADRC's ω_c, and the SMC's
   law gains where the set's grid lists them. At 50 Hz the SMC's are the paper's Table 2 and
   are not searched (a single point); at 1 Hz the manifold gain c0 and the integral gain k_s
   are, k1 and k2 stay Table 2's.
3. The tuning flights are not acceptance scenarios: a line 40 m east of the start, flown north
   450 m, then on after a 110° right corner, and a 200 m circle centred 200 m west of the start,
   flown counter-clockwise; both at 160 m with a wind step of (−1.5, 1, 0) m/s at 150 s, 300 s
   long — so no gain is fitted to the paper's circle, the S-path or their numbers.
4. Per channel, on the set's grid: for every shared setting (ω_o, input lag, b0; laterally also
   the crab compensation: measured course − heading, or the wind triangle from a wind
   estimate, with or without its rate in the heading-rate reference), fly the SMC at each of
   its grid points and LADRC at each ω_c; the setting chosen minimises best SMC cost + best
   LADRC cost (neither law gets the observer that suits only it); each law's gains are then
   its best on that setting. Each channel is tuned with the other at the set's values; the
   shipped sets are fixed points (re-running the protocol returns them: ``ppf experiment
   tune`` on the full grid; the tests on the star of grid values next to the set,
   :func:`local_grid`). Costs within 1 % of the best are a tie (:data:`TIE`), which the set's own
   value wins.
5. Costs (from each flight's metrics, summed over the two flights): lateral = RMS e_p +
   ½ max|e_p| after the wind + max|e_p| from 100 s to the wind (calm air: a limit cycle shows
   there) + max|e_p| over the last 100 s + 20 × saturation fraction +
   50 × brake chattering + 100 if that last-100 s max exceeds 1 m (not converged); longitudinal =
   RMS altitude error + settling/100 + 20 × saturation fraction + chattering (N)/10 + 100 if
   not converged. Saturation and chattering terms punish limit cycles.
"""

from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

from ppf.autopilot.config import GAIN_SETS, FlightConfig
from ppf.autopilot.control import LadrcGains
from ppf.missions.geometry import Line, Path, circle_entry

from .scenarios import REFERENCE_ALT_M, Scenario

_TUNING_WIND = {"duration_s": 300.0, "wind_ned_m_s": (-1.5, 1.0, 0.0), "wind_time_s": 150.0}
# The line's corner: 450 m north, then 110° to the right, reached at ~57 s: its overshoot is over
# before the scored windows begin (100 s), its settling is not — a loop that takes a minute to
# settle after a corner pays in the calm-air window (100 s to the wind). A mission is lines and
# corners; 110° is not the S-path's 90°.
_CORNER_NE = (450.0, 40.0)
_AFTER_CORNER_NE = (
    760.0 + 5000.0 * math.cos(math.radians(110.0)),
    40.0 + 5000.0 * math.sin(math.radians(110.0)),
)
TUNING = (
    Scenario(
        "tuning-line",
        Path(
            (
                Line((0.0, 40.0), _CORNER_NE, REFERENCE_ALT_M, REFERENCE_ALT_M),
                Line(_CORNER_NE, _AFTER_CORNER_NE, REFERENCE_ALT_M, REFERENCE_ALT_M),
            )
        ),
        **_TUNING_WIND,
    ),
    Scenario(
        "tuning-circle",
        Path((circle_entry((0.0, -200.0), 200.0, False, REFERENCE_ALT_M, from_ne=(0.0, 0.0)),)),
        **_TUNING_WIND,
    ),
)

#: Lateral crab-compensation settings: (crab_source, crab_rate_compensation).
CRAB = {
    "measured": ("measured", False),
    "measured+rate": ("measured", True),
    "wind": ("wind", False),
    "wind+rate": ("wind", True),
}

TABLE_2 = ({},)  # the SMC's law gains as the set has them: not searched


def _smc_grid(**axes: tuple[float, ...]) -> tuple[dict, ...]:
    """Every combination of the given SMC gains, as changes to the set's SmcGains."""
    names = tuple(axes)
    return tuple(dict(zip(names, values, strict=True)) for values in itertools.product(*axes.values()))


#: The protocol's grid per gain set and channel. Shared axes: omega_o, input_lag_s, b0, crab;
#: the laws' own: smc (changes to the set's SmcGains), omega_c (LADRC).
GRID: dict[str, dict[str, dict]] = {
    "50hz": {
        "lateral": {
            "omega_o": (1.5, 2.5, 4.0),
            "input_lag_s": (0.0, 0.5, 1.0, 2.0),
            "b0": (0.8,),
            "crab": tuple(CRAB),
            "smc": _smc_grid(boundary_layer=(0.0, 0.05, 0.1, 0.2)),  # Table 2; only φ_σ searched
            "omega_c": (0.7, 1.0, 1.5, 2.0),
        },
        "longitudinal": {
            "omega_o": (5.0, 10.0, 20.0),
            "input_lag_s": (0.5, 1.0),
            "b0": (0.12,),
            "crab": (None,),  # the lateral setting of the set
            "smc": TABLE_2,
            "omega_c": (0.1, 0.2, 0.3, 0.5),
        },
    },
    "1hz": {
        "lateral": {
            "omega_o": (1.0, 2.5, 5.0),
            "input_lag_s": (0.0, 0.5),
            "b0": (0.8, 1.6),
            "crab": ("measured", "wind"),
            "smc": _smc_grid(c0=(1.0, 1.9)),
            "omega_c": (0.3, 0.5, 0.7, 1.0),
        },
        "longitudinal": {
            "omega_o": (5.0, 10.0, 20.0),
            "input_lag_s": (0.5, 1.0),
            "b0": (0.5, 1.0, 2.0, 4.0),
            "crab": (None,),
            "smc": _smc_grid(c0=(1.3, 2.0, 3.0, 4.5, 7.0), ks=(0.005, 0.01, 0.02, 0.05)),
            "omega_c": (0.7, 1.0, 1.4, 2.0),
        },
    },
    "50hz-gps1hz": {
        "lateral": {  # the heading comes at 50 Hz: near the 50 Hz observer; the crab source searched
            "omega_o": (2.5,),
            "input_lag_s": (0.5, 1.0, 2.0),
            "b0": (0.8,),
            "crab": ("measured", "wind"),
            "smc": _smc_grid(boundary_layer=(0.0, 0.1)),
            "omega_c": (1.0, 1.5, 2.0),
        },
        "longitudinal": {
            "omega_o": (5.0, 10.0, 20.0),
            "input_lag_s": (1.0,),
            "b0": (0.25, 0.5, 1.0),
            "crab": (None,),
            "smc": _smc_grid(c0=(0.6, 0.9, 1.3, 2.0), ks=(0.01, 0.02, 0.05)),
            "omega_c": (0.7, 1.0, 1.4),
        },
    },
}


def cost(channel: str, m: dict) -> float:
    if channel == "lateral":
        c = (
            m["rms_cross_track_m"]
            + 0.5 * m["lateral_max_after_wind_m"]
            + m["lateral_max_before_wind_m"]  # steady tracking in calm air: a limit cycle shows here
            + m["tracking_max_m"]
            + 20 * m["saturation_fraction_lateral"]
        )
        c += 50 * m["chattering_lateral"]
        return c + (100.0 if m["tracking_max_m"] > 1.0 else 0.0)
    settle = m["altitude_settling_s"]
    c = (
        m["rms_altitude_error_m"]
        + (3.0 if math.isnan(settle) else settle / 100)
        + 20 * m["saturation_fraction_thrust"]
    )
    c += m["chattering_thrust_N"] / 10
    return c + (100.0 if m["final_altitude_error_m"] > 1.4 else 0.0)


Setting = tuple[float, float, float, str | None]  # (ω_o, input lag, b0, crab) shared by both laws
SmcKey = tuple[tuple[str, float], ...]  # an SMC grid point, hashable


def _key(changes: dict) -> SmcKey:
    return tuple(sorted(changes.items()))


def base_config(gains: str) -> FlightConfig:
    """The configuration a set's protocol starts from: the set, at its rates."""
    g = GAIN_SETS[gains]
    return replace(FlightConfig(), control_rate_hz=g.control_rate_hz).with_gains(gains)


def _scenarios(gains: str) -> tuple[Scenario, ...]:
    """The tuning flights at the set's control and GPS rates."""
    g = GAIN_SETS[gains]
    gps = None if g.gps_rate_hz == g.control_rate_hz else g.gps_rate_hz
    return tuple(
        replace(s, control_rate_hz=g.control_rate_hz, sensor_rate_hz=g.control_rate_hz, gps_rate_hz=gps)
        for s in TUNING
    )


def _config(gains: str, channel: str, setting: Setting, controller: str, law) -> FlightConfig:
    omega_o, lag, b0, crab = setting
    base = base_config(gains)
    ch = base.lateral if channel == "lateral" else base.longitudinal
    ch = replace(ch, omega_o=omega_o, input_lag_s=lag, b0=b0)
    if controller == "ladrc":
        ch = replace(ch, ladrc=LadrcGains(law))
    else:
        ch = replace(ch, smc=replace(ch.smc, **dict(law)))
    changes: dict = {channel: ch}
    if crab is not None:
        changes["crab_source"], changes["crab_rate_compensation"] = CRAB[crab]
    return replace(base, **changes)


Job = tuple[str, str, Setting, str, object]  # (gain set, channel, setting, controller, law gains)


def _flight(job: Job) -> tuple[str, FlightConfig, str]:
    """The set, configuration and controller a job flies."""
    gains, channel, setting, controller, law = job
    return gains, _config(gains, channel, setting, controller, law), controller


def _metrics(flight: tuple[str, FlightConfig, str]) -> list[dict]:
    """Both tuning flights' metrics for one configuration and controller."""
    gains, config, controller = flight
    return [replace(s, flight=config).run(controller)[0] for s in _scenarios(gains)]


def full_grid(gains: str = "50hz") -> dict[str, dict]:
    """The protocol's grid for a set: every shared setting, every SMC point, every LADRC ω_c."""
    return {
        channel: {
            "settings": list(itertools.product(g["omega_o"], g["input_lag_s"], g["b0"], g["crab"])),
            "smc": [_key(c) for c in g["smc"]],
            "omega_c": g["omega_c"],
        }
        for channel, g in GRID[gains].items()
    }


def _neighbours(values: tuple, value) -> tuple:
    """``value`` and its neighbours on an ordered axis of the grid (all of a categorical one)."""
    if value is None or isinstance(value, str):
        return values
    k = values.index(value)
    return values[max(0, k - 1) : k + 2]


def _crab_name(config: FlightConfig) -> str:
    return next(n for n, v in CRAB.items() if v == (config.crab_source, config.crab_rate_compensation))


def _own(gains: str, channel: str) -> tuple[Setting, SmcKey, float]:
    """The set's own shared setting, SMC grid point and LADRC ω_c for a channel."""
    d = base_config(gains)
    ch = d.lateral if channel == "lateral" else d.longitudinal
    crab = _crab_name(d) if channel == "lateral" else None
    names = sorted({n for c in GRID[gains][channel]["smc"] for n in c})
    return (
        (ch.omega_o, ch.input_lag_s, ch.b0, crab),
        _key({n: getattr(ch.smc, n) for n in names}),
        ch.ladrc.omega_c,
    )


def local_grid(gains: str = "50hz") -> dict[str, dict]:
    """The set and, one axis at a time, each grid value next to it — the shared axes with both
    laws at the set's gains, each law's own axes at the set's shared setting: re-running the
    protocol's choice on this star returns the set exactly when no single step on the grid
    improves the protocol's cost, which is what a fixed point of the full grid needs locally. A
    fraction of the full grid's flights (the full protocol stays ``ppf experiment tune``)."""
    d = base_config(gains)
    out = {}
    for channel, g in GRID[gains].items():
        ch = d.lateral if channel == "lateral" else d.longitudinal
        center, own, own_wc = _own(gains, channel)
        axes = (g["omega_o"], g["input_lag_s"], g["b0"], g["crab"])
        settings = [center]
        for axis, values in enumerate(axes):
            for v in _neighbours(values, center[axis]):
                s = tuple(v if i == axis else c for i, c in enumerate(center))
                if s not in settings:
                    settings.append(s)
        # Away from the centre each law flies its set's own gains only: one axis at a time.
        only_own = ([own], (own_wc,))
        out[channel] = {
            "settings": settings,
            "smc": _smc_star(g["smc"], ch.smc),
            "omega_c": _neighbours(g["omega_c"], own_wc),
            "per_setting": {s: only_own for s in settings[1:]},
        }
    return out


def _smc_star(grid: tuple[dict, ...], own) -> list[SmcKey]:
    """The SMC grid points that differ from the set's gains ``own`` in at most one gain, by at
    most one step along that gain's axis."""
    star = []
    for point in grid:
        changed = [n for n, v in point.items() if v != getattr(own, n)]
        if len(changed) > 1:
            continue
        if changed:
            name = changed[0]
            axis = tuple(sorted({c[name] for c in grid}))
            if point[name] not in _neighbours(axis, getattr(own, name)):
                continue
        star.append(_key(point))
    return star


def laws_at(g: dict, setting: tuple) -> tuple[list, tuple]:
    """The SMC grid points and LADRC ω_c flown at one shared setting of a channel's grid."""
    return g.get("per_setting", {}).get(tuple(setting), (g["smc"], g["omega_c"]))


#: Costs within 1 % of the best are a tie, and a tie goes to the set's own value: the costs do not
#: resolve finer (a settling time moves by a tick, a peak by where a sample falls), and without it
#: a flat direction of the cost (the 1 Hz altitude k_s, say) would move the choice by noise.
TIE = 0.01


def _least(scored, own, total=lambda v: v):
    """The (key, value) with the least cost (``total(value)``), or ``own``'s if it ties with it."""
    scored = list(scored)
    key, value = min(scored, key=lambda kv: total(kv[1]))
    for k, v in scored:
        if k == own and total(v) <= total(value) * (1.0 + TIE):
            return k, v
    return key, value


def tune(workers: int | None = None, grid: dict[str, dict] | None = None, gains: str = "50hz") -> dict:
    """Run the protocol for the gain set ``gains`` on ``grid`` (default: :func:`full_grid`);
    returns the choice per channel and every evaluated cost."""
    grid = grid or full_grid(gains)
    jobs: list[Job] = []
    for channel, g in grid.items():
        for setting in g["settings"]:
            smc_points, omegas = laws_at(g, setting)
            jobs += [(gains, channel, tuple(setting), "smc", p) for p in smc_points]
            jobs += [(gains, channel, tuple(setting), "ladrc", wc) for wc in omegas]
    # A job whose configuration another job flies too (each channel's set values, say) is flown
    # once: the flights are deterministic, and each channel's cost comes from the same metrics.
    flights = list(dict.fromkeys(_flight(job) for job in jobs))
    workers = workers or os.cpu_count() or 1
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            flown = dict(zip(flights, pool.map(_metrics, flights, chunksize=4), strict=True))
    else:
        flown = {f: _metrics(f) for f in flights}
    results = [(job, sum(cost(job[1], m) for m in flown[_flight(job)])) for job in jobs]
    costs = dict(results)
    choice = {}
    for channel, g in grid.items():
        own_setting, own_smc, own_wc = _own(gains, channel)
        candidates = []
        for setting in g["settings"]:
            setting = tuple(setting)
            smc_points, omegas = laws_at(g, setting)
            p, smc = _least(((p, costs[(gains, channel, setting, "smc", p)]) for p in smc_points), own_smc)
            wc, lad = _least(((wc, costs[(gains, channel, setting, "ladrc", wc)]) for wc in omegas), own_wc)
            candidates.append((setting, (p, wc, smc, lad), smc + lad))
        setting, (laws, _) = _least(((c[0], c[1:]) for c in candidates), own_setting, total=lambda v: v[1])
        (omega_o, lag, b0, crab), (p, wc, smc, lad) = setting, laws
        choice[channel] = {
            "omega_o": omega_o,
            "input_lag_s": lag,
            "b0": b0,
            "crab": crab,
            "smc": dict(p),
            "ladrc_omega_c": wc,
            "cost_smc": smc,
            "cost_ladrc": lad,
        }
    return {
        "gains": gains,
        "choice": choice,
        "evaluated": [{"job": [j[1], *j[2], j[3], j[4]], "cost": c} for j, c in results],
    }


def defaults_match(choice: dict, gains: str = "50hz") -> dict[str, bool]:
    """Whether the gain set ``gains`` is the protocol's choice, per channel."""
    d = base_config(gains)
    out = {}
    for channel, c in choice.items():
        ch = d.lateral if channel == "lateral" else d.longitudinal
        same = (ch.omega_o, ch.input_lag_s, ch.b0, ch.ladrc.omega_c) == (
            c["omega_o"],
            c["input_lag_s"],
            c["b0"],
            c["ladrc_omega_c"],
        )
        same = same and all(getattr(ch.smc, n) == v for n, v in c["smc"].items())
        if c["crab"] is not None:
            same = same and (d.crab_source, d.crab_rate_compensation) == CRAB[c["crab"]]
        out[channel] = same
    return out
