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
   protocol on them returns them, which the test checks).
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


def _evaluate(job: tuple) -> tuple:
    channel, omega_o, lag, crab, controller, omega_c = job
    flight = _config(FlightConfig(), channel, omega_o, lag, crab, omega_c)
    return job, sum(cost(channel, replace(s, flight=flight).run(controller)[0]) for s in TUNING)


def tune(workers: int | None = None) -> dict:
    """Run the protocol; returns the choice per channel and every evaluated cost."""
    jobs = []
    for channel, g in GRID.items():
        for omega_o, lag, crab in itertools.product(g["omega_o"], g["input_lag_s"], g["crab"]):
            jobs.append((channel, omega_o, lag, crab, "smc", None))
            jobs += [(channel, omega_o, lag, crab, "ladrc", wc) for wc in g["omega_c"]]
    workers = workers or os.cpu_count() or 1
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_evaluate, jobs))
    else:
        results = [_evaluate(j) for j in jobs]
    costs = {job: c for job, c in results}
    choice = {}
    for channel, g in GRID.items():
        best = None
        for omega_o, lag, crab in itertools.product(g["omega_o"], g["input_lag_s"], g["crab"]):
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
