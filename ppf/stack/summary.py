"""What a full-stack flight did, from the SITL's truth log: the per-tick arrays, the tracking
errors against the mission's path, and the experiments' metrics under their names.

The path is built from the mission as the autopilot builds it (from where the vehicle was at
the first tick), and guidance is stepped along the truth positions from when control starts,
so the cross-track error and the segment are those the autopilot flew against. When guidance
reports the path's last segment finished, the autopilot holds: from that tick on the error is
measured from the hold circle it flies (:func:`ppf.autopilot.flight.hold_path`, placed from the
truth state at that tick), and ``mission_complete`` marks the ticks, so the metrics
(:func:`ppf.experiments.metrics.compute`) cover the mission and report the loiter apart, as
for an in-process flight.

The truth log has no altitude reference, so the prefiltered one (``alt_ref_m``) is rebuilt:
a :class:`~ppf.autopilot.control.Prefilter` with the flight computer's settings, reset at
control start to the altitude and climb rate there and stepped each tick toward the altitude
target. The flight computer resets it to its observer's climb-rate estimate instead; both
clamp to the prefilter's 1.2 m/s, and the paper's start descends faster than that at 20 s
(1.5 m/s), so there the rebuilt reference differs only by the measurement's quantisation (under
1 mm over MAVLink or NMEA); from a start climbing or sinking slower than 1.2 m/s it would also
carry the observer's rate error at that tick, decaying with the prefilter (ω 0.15 rad/s).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ppf.autopilot.config import FlightConfig
from ppf.autopilot.control import Prefilter
from ppf.autopilot.flight import hold_path
from ppf.autopilot.guidance import Guidance
from ppf.experiments import metrics
from ppf.missions.geo import Home
from ppf.missions.geometry import Path as FlightPath
from ppf.missions.model import MissionItem, mission_path
from ppf.protocol import topics
from ppf.sitl.model import default_params
from ppf.sitl.model.dynamics import STATE_NAMES, velocity_ned_of
from ppf.telemetry import LogFile


def truth_arrays(sitl_log: str | Path) -> dict[str, np.ndarray]:
    """Per tick: time, truth state (16), and the command (δa, 0, T) from the SITL's log."""
    truth = LogFile(sitl_log).columns(
        topics.SITL_TRUTH, ("t_s", *STATE_NAMES, "command_delta_a", "command_thrust_N")
    )
    if not len(truth):
        raise ValueError(f"{sitl_log}: no truth records")
    states = np.column_stack([truth[n] for n in STATE_NAMES])
    commands = np.column_stack([truth["command_delta_a"], np.zeros(len(truth)), truth["command_thrust_N"]])
    return {"t_s": truth["t_s"], "states": states, "commands": commands}


def tracking(
    arrays: dict[str, np.ndarray],
    path: FlightPath,
    k_e_m: float,
    startup_s: float,
    config: FlightConfig | None = None,
) -> dict:
    """Per tick from the truth states, with the autopilot's segment switching (guidance
    stepped from when control starts): the cross-track error (from the hold circle once the
    mission is complete), the altitude target, the segment, ``mission_complete`` and the
    prefiltered altitude reference ``alt_ref_m`` (NaN before control starts). ``config`` gives
    the hold radius and the prefilter (default: FlightConfig())."""
    cfg = config or FlightConfig()
    t_s = arrays["t_s"]
    dt_s = round(float(np.median(np.diff(t_s))), 6) if len(t_s) > 1 else cfg.dt_s  # the control period
    g = Guidance(path, k_e_m)
    prefilter: Prefilter | None = None
    hold: Guidance | None = None
    e_p, alt, seg, ref, complete = [], [], [], [], []
    for t, x in zip(t_s, arrays["states"], strict=True):
        if t < startup_s - 1e-9:
            e_p.append(path.segments[0].project(x[0], x[1]).cross_track_m)
            alt.append(math.nan)
            seg.append(0)
            ref.append(math.nan)
            complete.append(False)
            continue
        velocity = velocity_ned_of(x)
        if hold is None:
            out = g.step(x[0], x[1], 0.0, 0.0)
            if out.finished:  # the flight computer holds from here, where it is now
                hold_alt = alt[-1] if alt and math.isfinite(alt[-1]) else -x[2]
                hold = Guidance(hold_path(x[:3], velocity, cfg.hold_radius_m, hold_alt), k_e_m)
        else:
            out = hold.step(x[0], x[1], 0.0, 0.0)
        if prefilter is None:
            prefilter = Prefilter(cfg.prefilter_omega, 1.0, cfg.prefilter_rate_max_m_s)
            prefilter.reset(-x[2], -velocity[2])
        e_p.append(out.cross_track_m)
        alt.append(out.alt_ref_m)
        seg.append(out.segment)
        ref.append(prefilter.step(out.alt_ref_m, dt_s)[0])
        complete.append(hold is not None)
    return {
        **arrays,
        "cross_track_m": np.array(e_p),
        "alt_target_m": np.array(alt),
        "segment": np.array(seg),
        "alt_ref_m": np.array(ref),
        "mission_complete": np.array(complete, dtype=bool),
    }


def truth_metrics(
    sitl_log: str | Path, items: list[MissionItem], home: Home, wind_time_s: float | None = 200.0
) -> tuple[dict, dict, FlightPath]:
    """(metrics, per-tick arrays with tracking errors, path) of a flight's truth log."""
    arrays = truth_arrays(sitl_log)
    x0 = arrays["states"][0]
    path, _ = mission_path(items, home, start_ne=(float(x0[0]), float(x0[1])))
    cfg = FlightConfig()
    log = tracking(arrays, path, cfg.k_e_m, cfg.startup_delay_s, cfg)
    # compute() drops the after-wind figures when the wind steps after the flight or its mission.
    return metrics.compute(log, default_params().thrust_max, wind_time_s), log, path
