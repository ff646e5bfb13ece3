"""Tracking metrics, computed from the simulated truth trajectory (defined once, here).

All times are sim seconds from the start of the run (t = 0 at the paper's initial state),
as on the paper's plots. Inputs are per-control-tick arrays from :class:`FlightLog`.

A mission that ends (guidance reports its last segment finished: the log's
``mission_complete`` turns true) is measured up to and including that tick only: after it the
flight computer holds, on a loiter circle through where it was, not on the mission's path.
``mission_complete_s`` is that tick's time (None for a mission that never ends, such as a
loiter-for-ever circle), and the loiter after it is reported apart: ``loiter_duration_s``,
the RMS and peak distance from the hold circle (``loiter_rms_cross_track_m``,
``loiter_max_cross_track_m``) and ``loiter_rms_altitude_error_m``. All else is over the mission.

- ``lateral_max_after_wind_m``: max |e_p| over t_wind ≤ t ≤ end (circle).
- ``altitude_settling_s``: the first t after which |h − h_target| ≤ band (1.4 m = 2 % of the
  70 m step) holds until ``until`` (the wind time for the circle, else the end). The paper's
  definition, against the step's target. The reference prefilter's ramp (rate limited to
  1.2 m/s, ω 0.15 rad/s) dominates it: control starts near 200 m at 20 s, and the reference
  itself does not enter the band before ~63 s.
- ``altitude_settling_ref_s``: the same rule against the prefiltered reference h_d that the
  altitude loop tracks (``alt_ref_m``; its ticks before control starts, NaN, are skipped): how
  well the loop follows its reference, without the ramp. A loop that never leaves the band
  reports the control start (20 s).
- ``lateral_settling_s`` (S-path): per corner, from the segment switch until |e_p| stays
  ≤ 1 m for the rest of that leg; reported per corner and as the max (NaN if a corner has not
  settled by the end of its leg). ``lateral_peak_m``: the largest |e_p| after the first corner.
- ``altitude_overshoot_m``: the largest excursion below h_target after first reaching it.
- RMS e_p and RMS altitude error over t ≥ ``steady_from_s``; per channel the saturation
  fraction and the chattering (mean |Δu| per control step) over the same window; the final
  errors ``final_cross_track_m`` and ``final_altitude_error_m`` (max over the last 10 s);
  ``tracking_max_m``, the largest |e_p| over the last 100 s (steady tracking, what the tuning
  protocol scores), and ``altitude_tracking_max_m``, the same for |h − h_target|.

Convergence (:func:`converged`) is judged per channel — lateral e_p, altitude h − h_target —
against the steady tracking error, over the whole flight's tracked error (the mission's, then,
for a mission that ends, the hold loiter's: what the vehicle is tracking at each moment):

(a) the error has stopped growing: the peak |error| over the last 100 s is at most 1.25 × the
    peak over the 100 s before that, plus 0.1 m (a diverging or growing oscillation fails);
(b) what it settled to is within a tracking band: the peak over the last 100 s is at most
    3 m (GPS grade, about twice a 1.5 m GPS σ; the settling band of 1.4 m, 2 % of the step, is
    finer than a GPS resolves in altitude, and a 1 Hz loop in wind holds ±1.6 m).

The windows are longer than a lap of the paper's circle (94 s), so an error that peaks once a
lap peaks in both. A flight shorter than 200 s cannot be judged and has not converged. The
figures the rule uses are in the metrics, so a JSON report shows why: ``lateral_recent_peak_m``,
``lateral_earlier_peak_m`` (the two windows), ``lateral_growth_ratio`` (recent/earlier); the same
for altitude; and the verdicts ``converged_lateral``, ``converged_altitude``, ``converged``. What
(a) cannot tell: a linear drift that began long before the end grows by less than 25 % per
window, so only (b) catches it, once it leaves the band.
"""

from __future__ import annotations

import math

import numpy as np

STEADY_FROM_S = 100.0
ALT_BAND_M = 1.4  # the paper's settling band: 2 % of the 70 m step (230 m → 160 m)
LATERAL_BAND_M = 1.0  # corner settling: the paper's 1 m lateral band
FINAL_WINDOW_S = 10.0
TRACKING_WINDOW_S = 100.0  # steady tracking: the last 100 s (the circle's last half of its wind leg)

# The convergence rule (module docstring): two windows back to back, each longer than a lap of
# the paper's circle (2π·120 m at 8 m/s = 94 s), so a steady once-a-lap peak falls in both.
GROWTH_WINDOW_S = 100.0
# The recent peak may exceed the earlier one by 25 %: room for where a steady oscillation's
# peaks fall in each window (SMC on the paper's circle: 1.18); a growing one gains more.
GROWTH_FACTOR = 1.25
# Below 0.1 m a ratio means nothing (chattering, MAVLink's 1 mm and 1 cm/s steps): 0.1 m is
# 7 % of the altitude band and 3 % of the lateral one.
GROWTH_FLOOR_M = 0.1
# The tracking band, both channels: GPS grade, about twice a 1.5 m (1σ) GPS horizontal error, what
# a real flight could resolve (a GPS's vertical error is larger still, so for altitude it is strict).
TRACKING_BAND_M = 3.0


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


Metrics = dict[str, float | bool | list[float] | None]


def window_peaks(t: np.ndarray, error: np.ndarray) -> tuple[float, float, float]:
    """(recent, earlier, band) peaks of |error| for the convergence rule: over the last
    GROWTH_WINDOW_S, the GROWTH_WINDOW_S before that, and the last TRACKING_WINDOW_S. All NaN
    if the record does not cover all three (too short to judge)."""
    end = t[-1]
    if t[0] > end - max(TRACKING_WINDOW_S, 2 * GROWTH_WINDOW_S) + 1e-9:
        return math.nan, math.nan, math.nan
    err = np.abs(error)
    recent = t >= end - GROWTH_WINDOW_S
    earlier = (t >= end - 2 * GROWTH_WINDOW_S) & ~recent
    band = t >= end - TRACKING_WINDOW_S
    return float(np.max(err[recent])), float(np.max(err[earlier])), float(np.max(err[band]))


def growth_ratio(recent: float, earlier: float) -> float:
    """recent / earlier peak, for the report (inf if only the recent one is nonzero; NaN if
    not judged). The rule itself also has the floor: :func:`channel_converged`."""
    if math.isnan(recent) or math.isnan(earlier):
        return math.nan
    if earlier > 0.0:
        return recent / earlier
    return math.inf if recent > 0.0 else 0.0


def channel_converged(recent: float, earlier: float, band_peak: float, band: float) -> bool:
    """The rule for one channel: (a) not growing, recent ≤ GROWTH_FACTOR × earlier +
    GROWTH_FLOOR_M, and (b) band_peak ≤ band. False when not judged (NaN figures)."""
    not_growing = recent <= GROWTH_FACTOR * earlier + GROWTH_FLOOR_M
    return bool(not_growing and band_peak <= band)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def compute(
    log: dict[str, np.ndarray],
    thrust_max_N: float,
    wind_time_s: float | None = None,
    steady_from_s: float = STEADY_FROM_S,
) -> Metrics:
    """All metrics of one flight (see the module docstring): over the mission's ticks (up to
    and including the tick ``log["mission_complete"]`` first turns true, if it does), the
    loiter after it apart."""
    complete = log.get("mission_complete")
    done = complete is not None and bool(complete.any())
    n = int(np.argmax(complete)) + 1 if done else len(log["t_s"])
    h_target = log["alt_target_m"]
    finite = np.isfinite(h_target)
    # Before control starts there is no target; a flight too short to start has none at all.
    h_target = (
        np.where(finite, h_target, h_target[finite][0]) if finite.any() else np.full_like(h_target, np.nan)
    )
    h_all = -log["states"][:, 2]
    e_all, h_err_all = log["cross_track_m"], h_all - h_target
    t, e_p, h, h_err = log["t_s"][:n], e_all[:n], h_all[:n], h_err_all[:n]
    u = log["commands"][:n]
    if wind_time_s is not None and t[-1] <= wind_time_s:
        wind_time_s = None  # the flight (or its mission) ended before the wind stepped
    steady = t >= steady_from_s
    if not steady.any():  # a flight shorter than the steady window: score all of it
        steady = np.ones_like(t, dtype=bool)
    final = t >= t[-1] - FINAL_WINDOW_S
    tracked = t >= t[-1] - TRACKING_WINDOW_S
    # The rule's figures over all that was tracked: the mission, then the loiter after it.
    lat_recent, lat_earlier, lat_band = window_peaks(log["t_s"], e_all)
    alt_recent, alt_earlier, alt_band = window_peaks(log["t_s"], h_err_all)
    m: Metrics = {
        "altitude_settling_s": settling_time(t, h_err, ALT_BAND_M, until=wind_time_s),
        "altitude_overshoot_m": altitude_overshoot(t, h, h_target[:n]),
        "rms_cross_track_m": _rms(e_p[steady]),
        "rms_altitude_error_m": _rms(h_err[steady]),
        "final_cross_track_m": float(np.max(np.abs(e_p[final]))),
        "tracking_max_m": float(np.max(np.abs(e_p[tracked]))),
        "final_altitude_error_m": float(np.max(np.abs(h_err[final]))),
        "altitude_tracking_max_m": float(np.max(np.abs(h_err[tracked]))),
        "lateral_recent_peak_m": lat_recent,
        "lateral_earlier_peak_m": lat_earlier,
        "lateral_growth_ratio": growth_ratio(lat_recent, lat_earlier),
        "lateral_band_peak_m": lat_band,
        "altitude_recent_peak_m": alt_recent,
        "altitude_earlier_peak_m": alt_earlier,
        "altitude_growth_ratio": growth_ratio(alt_recent, alt_earlier),
        "altitude_band_peak_m": alt_band,
        "saturation_fraction_lateral": float(np.mean(np.abs(u[steady, 0]) >= 1.0 - 1e-9)),
        "saturation_fraction_thrust": float(
            np.mean((u[steady, 2] <= 1e-9) | (u[steady, 2] >= thrust_max_N * (1 - 1e-9)))
        ),
        "chattering_lateral": float(np.mean(np.abs(np.diff(u[steady, 0])))),
        "chattering_thrust_N": float(np.mean(np.abs(np.diff(u[steady, 2])))),
    }
    m["converged_lateral"], m["converged_altitude"] = _verdicts(m)
    m["converged"] = converged(m)
    if "alt_ref_m" in log:
        m["altitude_settling_ref_s"] = reference_settling(t, h, log["alt_ref_m"][:n], wind_time_s)
    if wind_time_s is not None:
        after = t >= wind_time_s
        m["lateral_max_after_wind_m"] = float(np.max(np.abs(e_p[after])))
        before = (t >= steady_from_s) & (t < wind_time_s)
        m["lateral_max_before_wind_m"] = float(np.max(np.abs(e_p[before]))) if before.any() else math.nan
    segments = log["segment"][:n]
    if segments.max() > 0:
        corners = corner_settling(t, e_p, segments)
        m["lateral_settling_s"] = corners
        # NaN if any corner has not settled (a plain max() keeps or drops a NaN by its place).
        unsettled = not corners or any(math.isnan(c) for c in corners)
        m["lateral_settling_max_s"] = math.nan if unsettled else float(max(corners))
        first = np.flatnonzero(np.diff(segments) > 0)[0] + 1
        m["lateral_peak_m"] = float(np.max(np.abs(e_p[first:])))
    if complete is not None:
        m["mission_complete_s"] = float(t[-1]) if done else None
    if done:
        m["loiter_duration_s"] = float(log["t_s"][-1] - t[-1])
        m["loiter_rms_cross_track_m"] = _rms(e_all[n:])
        m["loiter_max_cross_track_m"] = float(np.max(np.abs(e_all[n:]))) if n < len(e_all) else math.nan
        m["loiter_rms_altitude_error_m"] = _rms(h_err_all[n:])
    return m


def reference_settling(t: np.ndarray, h: np.ndarray, alt_ref: np.ndarray, until: float | None) -> float:
    """``altitude_settling_ref_s``: :func:`settling_time` of h − h_d in ALT_BAND_M over the ticks
    where the prefiltered reference h_d exists (it is NaN before control starts; NaN if it
    never does)."""
    started = np.isfinite(alt_ref)
    if not started.any():
        return math.nan
    return settling_time(t[started], (h - alt_ref)[started], ALT_BAND_M, until)


def _verdicts(m: Metrics) -> tuple[bool, bool]:
    lateral = channel_converged(
        m["lateral_recent_peak_m"],
        m["lateral_earlier_peak_m"],
        m["lateral_band_peak_m"],
        TRACKING_BAND_M,
    )
    altitude = channel_converged(
        m["altitude_recent_peak_m"], m["altitude_earlier_peak_m"], m["altitude_band_peak_m"], TRACKING_BAND_M
    )
    return lateral, altitude


def converged(m: Metrics) -> bool:
    """Whether the flight converged, judged against its steady tracking error, per channel
    (lateral |e_p|, altitude |h − h_target|, over what was tracked: the mission, then its
    loiter): (a) not growing — the peak over the last 100 s is ≤ 1.25 × the peak over the 100 s
    before it + 0.1 m — and (b) inside the tracking band — the peak over the last 100 s is
    ≤ 3 m. False for a flight shorter than 200 s. Reads the figures :func:`compute` puts in
    ``m``."""
    lateral, altitude = _verdicts(m)
    return lateral and altitude
