"""The tuning protocol, as code: ``ppf experiment tune``.

Rules (the same for both controllers, so the comparison is fair):
1. Only the law differs. Both controllers share each channel's observer (bandwidth ω_o and
   modelled input lag), guidance, prefilter and actuator limits; the SMC's law gains are the
   paper's Table 2 and are never searched.
2. The tuning flights are not acceptance scenarios: a straight line 40 m east of the start,
   flown north, and a 200 m circle centred 200 m west of it, flown counter-clockwise; both at
   160 m with a wind step of (−1.5, 1, 0) m/s at 150 s, 300 s long — so no gain is fitted to
   the paper's circle, the S-path or their numbers.
3. Per channel, on a grid: for every shared setting (observer ω_o and input lag; laterally also
   the crab compensation: measured course − heading, or the wind triangle from a wind estimate,
   with or without its rate in the heading-rate reference), fly the SMC and LADRC at each ω_c;
   the setting chosen minimises SMC cost + best LADRC cost (neither law gets the observer
   that suits only it); LADRC's ω_c is then its best on that setting. Each channel is tuned
   with the other at its defaults; the shipped defaults are a fixed point (re-running the
   protocol returns them: ``ppf experiment tune`` on the full grid; the test on the star of
   grid values next to the defaults, :func:`local_grid`).
4. Costs (from each flight's metrics, summed over the two flights): lateral = RMS e_p +
   ½ max|e_p| after the wind + max|e_p| over the last 100 s + 20 × saturation fraction +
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

from ppf.autopilot.control import LadrcGains
from ppf.autopilot.flight import FlightConfig
from ppf.missions.geometry import Line, Path, circle_entry

from .scenarios import REFERENCE_ALT_M, Scenario

_TUNING_WIND = {"duration_s": 300.0, "wind_ned_m_s": (-1.5, 1.0, 0.0), "wind_time_s": 150.0}
TUNING = (
    Scenario(
        "tuning-line",
        Path((Line((0.0, 40.0), (6000.0, 40.0), REFERENCE_ALT_M, REFERENCE_ALT_M),)),
        **_TUNING_WIND,
    ),
    Scenario(
        "tuning-circle",
        Path((circle_entry((0.0, -200.0), 200.0, False, REFERENCE_ALT_M, from_ne=(0.0, 0.0)),)),
        **_TUNING_WIND,
    ),
)

#: Lateral crab-compensation settings: (crab_source, crab_rate_compensation).
CRAB = {"measured": ("measured", False), "wind": ("wind", False), "wind+rate": ("wind", True)}

GRID = {
    "lateral": {
        "omega_o": (2.5, 4.0, 6.0),
        "input_lag_s": (0.0, 0.5),
        "omega_c": (0.3, 0.5, 0.7, 1.0, 1.5),
        "crab": tuple(CRAB),
    },
    "longitudinal": {
        "omega_o": (5.0, 10.0, 20.0),
        "input_lag_s": (0.5, 1.0),
        "omega_c": (0.1, 0.2, 0.3, 0.5),
        "crab": (None,),  # the lateral defaults
    },
}


def cost(channel: str, m: dict) -> float:
    if channel == "lateral":
        c = (
            m["rms_cross_track_m"]
            + 0.5 * m["lateral_max_after_wind_m"]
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


def _config(
    base: FlightConfig, channel: str, omega_o: float, lag: float, crab: str | None, omega_c: float | None
) -> FlightConfig:
    ch = base.lateral if channel == "lateral" else base.longitudinal
    ch = replace(ch, omega_o=omega_o, input_lag_s=lag)
    if omega_c is not None:
        ch = replace(ch, ladrc=LadrcGains(omega_c))
    changes: dict = {channel: ch}
    if crab is not None:
        changes["crab_source"], changes["crab_rate_compensation"] = CRAB[crab]
    return replace(base, **changes)


def _flight(job: tuple) -> tuple[FlightConfig, str]:
    """The configuration and controller a job flies."""
    channel, omega_o, lag, crab, controller, omega_c = job
    return _config(FlightConfig(), channel, omega_o, lag, crab, omega_c), controller


def _metrics(flight: tuple[FlightConfig, str]) -> list[dict]:
    """Both tuning flights' metrics for one configuration and controller."""
    config, controller = flight
    return [replace(s, flight=config).run(controller)[0] for s in TUNING]


Setting = tuple[float, float, str | None]  # (ω_o, input lag, crab) shared by both laws


def full_grid() -> dict[str, dict]:
    """The protocol's grid: every shared setting of :data:`GRID`, and every LADRC ω_c."""
    return {
        channel: {
            "settings": list(itertools.product(g["omega_o"], g["input_lag_s"], g["crab"])),
            "omega_c": g["omega_c"],
        }
        for channel, g in GRID.items()
    }


def _neighbours(values: tuple, value) -> tuple:
    """``value`` and its neighbours on an ordered axis of the grid (all of a categorical one)."""
    if value is None or isinstance(value, str):
        return values
    k = values.index(value)
    return values[max(0, k - 1) : k + 2]


def local_grid() -> dict[str, dict]:
    """The defaults and, one axis at a time, each grid value next to them: re-running the
    protocol's choice on this star returns the defaults exactly when no single step on the grid
    improves the protocol's cost, which is what a fixed point of the full grid needs locally.
    A tenth of the full grid's flights (the full protocol stays ``ppf experiment tune``)."""
    d = FlightConfig()
    crab = next(name for name, v in CRAB.items() if v == (d.crab_source, d.crab_rate_compensation))
    out = {}
    for channel, g in GRID.items():
        ch = d.lateral if channel == "lateral" else d.longitudinal
        center = (ch.omega_o, ch.input_lag_s, crab if channel == "lateral" else None)
        axes = (g["omega_o"], g["input_lag_s"], g["crab"])
        settings = [center]
        for axis, values in enumerate(axes):
            for v in _neighbours(values, center[axis]):
                s = tuple(v if i == axis else c for i, c in enumerate(center))
                if s not in settings:
                    settings.append(s)
        out[channel] = {"settings": settings, "omega_c": _neighbours(g["omega_c"], ch.ladrc.omega_c)}
    return out


def tune(workers: int | None = None, grid: dict[str, dict] | None = None) -> dict:
    """Run the protocol on ``grid`` (default: :func:`full_grid`); returns the choice per channel
    and every evaluated cost."""
    grid = grid or full_grid()
    jobs = []
    for channel, g in grid.items():
        for omega_o, lag, crab in g["settings"]:
            jobs.append((channel, omega_o, lag, crab, "smc", None))
            jobs += [(channel, omega_o, lag, crab, "ladrc", wc) for wc in g["omega_c"]]
    # A job whose configuration another job flies too (each channel's defaults, say) is flown
    # once: the flights are deterministic, and each channel's cost comes from the same metrics.
    flights = list(dict.fromkeys(_flight(job) for job in jobs))
    workers = workers or os.cpu_count() or 1
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            flown = dict(zip(flights, pool.map(_metrics, flights), strict=True))
    else:
        flown = {f: _metrics(f) for f in flights}
    results = [(job, sum(cost(job[0], m) for m in flown[_flight(job)])) for job in jobs]
    costs = {job: c for job, c in results}
    choice = {}
    for channel, g in grid.items():
        best = None
        for omega_o, lag, crab in g["settings"]:
            smc = costs[(channel, omega_o, lag, crab, "smc", None)]
            ladrc = [(wc, costs[(channel, omega_o, lag, crab, "ladrc", wc)]) for wc in g["omega_c"]]
            wc, lad = min(ladrc, key=lambda p: p[1])
            if best is None or smc + lad < best[0]:
                best = (smc + lad, omega_o, lag, crab, wc, smc, lad)
        _, omega_o, lag, crab, wc, smc, lad = best
        choice[channel] = {
            "omega_o": omega_o,
            "input_lag_s": lag,
            "crab": crab,
            "ladrc_omega_c": wc,
            "cost_smc": smc,
            "cost_ladrc": lad,
        }
    return {"choice": choice, "evaluated": [{"job": list(j), "cost": c} for j, c in results]}


def defaults_match(choice: dict) -> dict[str, bool]:
    """Whether FlightConfig's defaults are the protocol's choice, per channel."""
    d = FlightConfig()
    out = {}
    for channel, c in choice.items():
        ch = d.lateral if channel == "lateral" else d.longitudinal
        same = (ch.omega_o, ch.input_lag_s, ch.ladrc.omega_c) == (
            c["omega_o"],
            c["input_lag_s"],
            c["ladrc_omega_c"],
        )
        if c["crab"] is not None:
            same = same and (d.crab_source, d.crab_rate_compensation) == CRAB[c["crab"]]
        out[channel] = same
    return out
