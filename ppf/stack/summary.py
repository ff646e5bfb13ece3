"""What a full-stack flight did, from the SITL's truth log: the per-tick arrays, the tracking
errors against the mission's path, and the experiments' metrics under their names.

The path is built from the mission as the autopilot builds it (from where the vehicle was at
the first tick), and guidance is stepped along the truth positions from when control starts,
so the cross-track error and the segment are those the autopilot flew against.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ppf.autopilot.config import FlightConfig
from ppf.autopilot.guidance import Guidance
from ppf.experiments import metrics
from ppf.missions.geo import Home
from ppf.missions.geometry import Path as FlightPath
from ppf.missions.model import MissionItem, mission_path
from ppf.protocol import topics
from ppf.sitl.model import default_params
from ppf.sitl.model.dynamics import STATE_NAMES
from ppf.telemetry import read_log


def truth_arrays(sitl_log: str | Path) -> dict[str, np.ndarray]:
    """Per tick: time, truth state (16), and the command (δa, 0, T) from the SITL's log."""
    rows = [r.decoded for r in read_log(sitl_log).records if r.topic == topics.SITL_TRUTH]
    if not rows:
        raise ValueError(f"{sitl_log}: no truth records")
    t = np.array([r["t_s"] for r in rows])
    states = np.array([[r[n] for n in STATE_NAMES] for r in rows])
    commands = np.array([[r["command_delta_a"], 0.0, r["command_thrust_N"]] for r in rows])
    return {"t_s": t, "states": states, "commands": commands}


def tracking(arrays: dict[str, np.ndarray], path: FlightPath, k_e_m: float, startup_s: float) -> dict:
    """Cross-track error, altitude target and segment per tick from the truth positions, with
    the autopilot's segment switching (guidance stepped from when control starts)."""
    g = Guidance(path, k_e_m)
    e_p, alt, seg = [], [], []
    for t, x in zip(arrays["t_s"], arrays["states"], strict=True):
        if t < startup_s - 1e-9:
            e_p.append(path.segments[0].project(x[0], x[1]).cross_track_m)
            alt.append(math.nan)
            seg.append(0)
            continue
        out = g.step(x[0], x[1], 0.0, 0.0)
        e_p.append(out.cross_track_m)
        alt.append(out.alt_ref_m)
        seg.append(out.segment)
    return {**arrays, "cross_track_m": np.array(e_p), "alt_target_m": np.array(alt), "segment": np.array(seg)}


def truth_metrics(
    sitl_log: str | Path, items: list[MissionItem], home: Home, wind_time_s: float | None = 200.0
) -> tuple[dict, dict, FlightPath]:
    """(metrics, per-tick arrays with tracking errors, path) of a flight's truth log."""
    arrays = truth_arrays(sitl_log)
    x0 = arrays["states"][0]
    path, _ = mission_path(items, home, start_ne=(float(x0[0]), float(x0[1])))
    cfg = FlightConfig()
    log = tracking(arrays, path, cfg.k_e_m, cfg.startup_delay_s)
    wind_time = wind_time_s if wind_time_s is not None and log["t_s"][-1] > wind_time_s else None
    return metrics.compute(log, default_params().thrust_max, wind_time), log, path
