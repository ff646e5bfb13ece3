"""Tracking metrics, computed from the simulated truth trajectory (defined once, here).

All times are sim seconds from the start of the run (t = 0 at the paper's initial state),
as on the paper's plots. Inputs are per-control-tick arrays from :class:`FlightLog`.

- ``lateral_max_after_wind_m``: max |e_p| over t_wind ≤ t ≤ end (circle).
- ``altitude_settling_s``: the first t after which |h − h_target| ≤ band (1.4 m = 2 % of the
  70 m step) holds until ``until`` (the wind time for the circle, else the end).
- ``lateral_settling_s`` (S-path): per corner, from the segment switch until |e_p| stays
  ≤ 1 m for the rest of that leg; reported per corner and as the max. ``lateral_peak_m``:
  the largest |e_p| after the first corner.
- ``altitude_overshoot_m``: the largest excursion below h_target after first reaching it.
- RMS e_p and RMS altitude error over t ≥ ``steady_from_s``; per channel the saturation
  fraction and the chattering (mean |Δu| per control step) over the same window; the final
  errors (max over the last 10 s) used for the convergence checks; ``tracking_max_m``, the
  largest |e_p| over the last 100 s (steady tracking, what the tuning protocol scores).
"""

from __future__ import annotations

import math

import numpy as np

STEADY_FROM_S = 100.0
ALT_BAND_M = 1.4
LATERAL_BAND_M = 1.0
FINAL_WINDOW_S = 10.0
TRACKING_WINDOW_S = 100.0


def settling_time(t: np.ndarray, error: np.ndarray, band: float, until: float | None = None) -> float:
    """First time after which |error| ≤ band holds up to ``until`` (nan if it never settles)."""
    mask = t <= (until if until is not None else t[-1]) + 1e-9
    t, err = t[mask], np.abs(error[mask])
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return math.nan
    return float(t[outside[-1] + 1])


def altitude_overshoot(t: np.ndarray, h: np.ndarray, h_target: np.ndarray) -> float:
    """Largest excursion below the target after first reaching it (m, ≥ 0)."""
    below = h - h_target
    reached = np.flatnonzero(below <= 0.0)
    if reached.size == 0:
        return 0.0
    return float(max(0.0, -np.min(below[reached[0] :])))


def corner_settling(
    t: np.ndarray, e_p: np.ndarray, segment: np.ndarray, band: float = LATERAL_BAND_M
) -> list[float]:
    """Per segment switch: time until |e_p| stays within band for the rest of that leg."""
    switches = np.flatnonzero(np.diff(segment) > 0) + 1
    result = []
    for i, k in enumerate(switches):
        end = switches[i + 1] if i + 1 < len(switches) else len(t)
        leg_t, leg_e = t[k:end], np.abs(e_p[k:end])
        outside = np.flatnonzero(leg_e > band)
        if outside.size == 0:
            result.append(0.0)
        elif outside[-1] == len(leg_t) - 1:
            result.append(math.nan)
        else:
            result.append(float(leg_t[outside[-1] + 1] - t[k]))
    return result


def compute(
    log: dict[str, np.ndarray],
    thrust_max_N: float,
    wind_time_s: float | None = None,
    steady_from_s: float = STEADY_FROM_S,
) -> dict[str, float | list[float]]:
    """All metrics of one flight (see the module docstring)."""
    t = log["t_s"]
    e_p = log["cross_track_m"]
    h = -log["states"][:, 2]
    h_target = log["alt_target_m"]
    finite = np.isfinite(h_target)
    # Before control starts there is no target; a flight too short to start has none at all.
    h_target = (
        np.where(finite, h_target, h_target[finite][0]) if finite.any() else np.full_like(h_target, np.nan)
    )
    u = log["commands"]
    steady = t >= steady_from_s
    if not steady.any():  # a flight shorter than the steady window: score all of it
        steady = np.ones_like(t, dtype=bool)
    final = t >= t[-1] - FINAL_WINDOW_S
    m: dict[str, float | list[float]] = {
        "altitude_settling_s": settling_time(t, h - h_target, ALT_BAND_M, until=wind_time_s),
        "altitude_overshoot_m": altitude_overshoot(t, h, h_target),
        "rms_cross_track_m": float(np.sqrt(np.mean(e_p[steady] ** 2))),
        "rms_altitude_error_m": float(np.sqrt(np.mean((h - h_target)[steady] ** 2))),
        "final_cross_track_m": float(np.max(np.abs(e_p[final]))),
        "tracking_max_m": float(np.max(np.abs(e_p[t >= t[-1] - TRACKING_WINDOW_S]))),
        "final_altitude_error_m": float(np.max(np.abs((h - h_target)[final]))),
        "saturation_fraction_lateral": float(np.mean(np.abs(u[steady, 0]) >= 1.0 - 1e-9)),
        "saturation_fraction_thrust": float(
            np.mean((u[steady, 2] <= 1e-9) | (u[steady, 2] >= thrust_max_N * (1 - 1e-9)))
        ),
        "chattering_lateral": float(np.mean(np.abs(np.diff(u[steady, 0])))),
        "chattering_thrust_N": float(np.mean(np.abs(np.diff(u[steady, 2])))),
    }
    if wind_time_s is not None:
        after = t >= wind_time_s
        m["lateral_max_after_wind_m"] = float(np.max(np.abs(e_p[after])))
        before = (t >= steady_from_s) & (t < wind_time_s)
        m["lateral_max_before_wind_m"] = float(np.max(np.abs(e_p[before]))) if before.any() else math.nan
    segments = log["segment"]
    if segments.max() > 0:
        corners = corner_settling(t, e_p, segments)
        m["lateral_settling_s"] = corners
        m["lateral_settling_max_s"] = float(max(corners)) if corners else math.nan
        first = np.flatnonzero(np.diff(segments) > 0)[0] + 1
        m["lateral_peak_m"] = float(np.max(np.abs(e_p[first:])))
    return m


def converged(m: dict) -> bool:
    """The convergence criterion: final |e_p| ≤ 1 m and |h − h_d| ≤ 1.4 m (docs/control.md §14)."""
    return m["final_cross_track_m"] <= LATERAL_BAND_M and m["final_altitude_error_m"] <= ALT_BAND_M
