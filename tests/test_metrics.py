"""The metrics' definitions on arrays whose answer is known: the convergence rule, settling
against the prefiltered reference, and a mission that ends measured up to its end, the loiter
after it apart — in-process, and rebuilt from the truth states as the full stack's summary
does (ppf.stack.summary.tracking)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ppf.autopilot.flight import FlightConfig
from ppf.experiments import metrics, montecarlo
from ppf.experiments.runner import FlightSetup, fly
from ppf.missions.geometry import Line, Path
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.stack.summary import tracking

THRUST_MAX_N = 100.0  # only the saturation fractions use it; these arrays never command thrust
T = np.arange(0.0, 400.0, 0.1)  # a 400 s flight at 10 Hz, as long as the paper's scenarios


def synthetic_log(e_p: np.ndarray, alt_error: np.ndarray | None = None, **extra) -> dict[str, np.ndarray]:
    """A log with the given lateral and altitude errors (target 160 m)."""
    alt_error = np.zeros_like(e_p) if alt_error is None else alt_error
    states = np.zeros((len(e_p), 16))
    states[:, 2] = -(160.0 + alt_error)
    return {
        "t_s": T[: len(e_p)],
        "states": states,
        "commands": np.zeros((len(e_p), 3)),
        "cross_track_m": e_p,
        "alt_target_m": np.full(len(e_p), 160.0),
        "segment": np.zeros(len(e_p), dtype=int),
        **extra,
    }


def judged(e_p: np.ndarray, alt_error: np.ndarray | None = None) -> dict:
    return metrics.compute(synthetic_log(e_p, alt_error), THRUST_MAX_N)


def test_a_steady_error_inside_the_band_has_converged():
    # 1.03 m in wind: outside the old hair-trigger bound (final |e_p| ≤ 1 m), steady, in the band.
    m = judged(np.full_like(T, 1.03))
    assert m["final_cross_track_m"] == pytest.approx(1.03)
    assert m["lateral_growth_ratio"] == pytest.approx(1.0)
    assert m["converged_lateral"] and m["converged_altitude"] and m["converged"]
    assert metrics.converged(m)


def test_a_growing_error_has_not_converged_even_inside_the_band():
    # A drift that began 100 s before the end: 2.3 m at the end (inside 3 m), 0.3 m 100 s before.
    m = judged(0.3 + 0.02 * np.maximum(0.0, T - 300.0))
    assert m["tracking_max_m"] < metrics.TRACKING_BAND_M  # (b) alone would pass it
    assert m["lateral_growth_ratio"] == pytest.approx(2.3 / 0.3, rel=0.01)  # to a 0.1 s tick
    assert not m["converged_lateral"] and not m["converged"]
    # A growing oscillation (×e^(100/80) = 3.5 per window) fails (a) as well.
    m = judged(0.5 * np.exp((T - 400.0) / 80.0) * np.sin(2 * math.pi * T / 20.0))
    assert m["lateral_growth_ratio"] > metrics.GROWTH_FACTOR and not m["converged"]
    # A drift that began long before (at t = −400 s) grows by < 25 % a window: only the band
    # catches it, past 3 m.
    m = judged(0.01 * (T + 400.0))
    assert m["lateral_growth_ratio"] < metrics.GROWTH_FACTOR
    assert m["tracking_max_m"] > metrics.TRACKING_BAND_M and not m["converged"]


def test_a_steady_oscillation_beyond_the_band_has_not_converged():
    m = judged(5.0 * np.sin(2 * math.pi * T / 30.0))
    assert m["lateral_growth_ratio"] == pytest.approx(1.0, abs=1e-3)  # not growing: (a) passes
    assert m["tracking_max_m"] == pytest.approx(5.0, abs=1e-3)
    assert not m["converged_lateral"] and not m["converged"]


def test_a_decaying_error_has_converged_in_both_channels():
    decaying = 20.0 * np.exp(-T / 40.0) * np.cos(2 * math.pi * T / 45.0)
    m = judged(decaying, alt_error=70.0 * np.exp(-T / 20.0))
    assert m["lateral_growth_ratio"] < 1.0 and m["altitude_growth_ratio"] < 1.0
    assert m["converged_lateral"] and m["converged_altitude"] and m["converged"]
    # The altitude channel alone can fail it: 4 m steady is outside the 3 m band.
    m = judged(decaying, alt_error=np.full_like(T, 4.0))
    assert m["converged_lateral"] and not m["converged_altitude"] and not m["converged"]


def test_a_record_shorter_than_the_rule_looks_at_is_not_judged():
    m = judged(np.zeros(600))  # 60 s
    assert math.isnan(m["lateral_growth_ratio"]) and not m["converged"]


def test_monte_carlo_summary_counts_the_converged_runs():
    runs = [judged(np.full_like(T, 1.03)), judged(5.0 * np.sin(T)), judged(np.zeros_like(T))]
    for r in runs:
        r["lateral_max_after_wind_m"], r["payload_mass_kg"] = 1.0, 76.5
    s = montecarlo.summary(runs)
    assert s["converged_runs"] == 2 and not s["all_converged"]


def test_altitude_settling_against_the_prefiltered_reference():
    # A prefilter ramp from 200 m (control starts at 20 s) down to 160 m at 1.2 m/s, tracked
    # 0.5 m above with one 2 m excursion at 50 s: the raw figure is the ramp's, ~53 s.
    t = T
    ref = np.where(t < 20.0, np.nan, np.maximum(160.0, 200.0 - 1.2 * (t - 20.0)))
    h = np.where(t < 20.0, 230.0 - 1.5 * t, ref + 0.5)
    h[(t > 49.95) & (t < 50.05)] = ref[(t > 49.95) & (t < 50.05)] + 2.0
    log = synthetic_log(np.zeros_like(t), alt_error=h - 160.0, alt_ref_m=ref)
    m = metrics.compute(log, THRUST_MAX_N)
    assert m["altitude_settling_ref_s"] == pytest.approx(50.1)  # the tick after the excursion
    assert m["altitude_settling_s"] == pytest.approx(20.0 + (40.0 - 1.4 + 0.5) / 1.2, abs=0.1)
    # A loop that never leaves the band reports the control start; no reference ever: NaN.
    assert metrics.reference_settling(t, ref + 0.5, ref, None) == pytest.approx(20.0)
    assert math.isnan(metrics.reference_settling(t, h, np.full_like(t, np.nan), None))


@pytest.fixture(scope="module")
def short_mission():
    """Two legs flown in-process (~0.6 s wall): north 300 m, a corner, east 200 m; the mission
    ends at ~69 s and the flight computer holds until 150 s."""
    path = Path(
        (Line((0.0, 0.0), (300.0, 0.0), 160.0, 160.0), Line((300.0, 0.0), (300.0, 200.0), 160.0, 160.0))
    )
    return path, fly(FlightSetup(path, PAPER_INITIAL_STATE, 150.0)).arrays()


def test_a_mission_that_ends_is_measured_to_its_end_and_the_loiter_apart(short_mission):
    _, log = short_mission
    t, e = log["t_s"], log["cross_track_m"]
    k = int(np.argmax(log["mission_complete"]))
    assert log["mission_complete"][k:].all() and 60.0 < t[k] < 80.0  # it ends, and stays ended
    m = metrics.compute(log, default_params().thrust_max)
    assert m["mission_complete_s"] == t[k]
    mission = (t >= t[k] - metrics.FINAL_WINDOW_S) & (t <= t[k])
    assert m["final_cross_track_m"] == np.max(np.abs(e[mission]))
    assert m["loiter_duration_s"] == pytest.approx(t[-1] - t[k])
    assert m["loiter_rms_cross_track_m"] == pytest.approx(np.sqrt(np.mean(e[k + 1 :] ** 2)))
    # After the end the error is the distance from the hold circle (through the vehicle there):
    # small, not the tens of metres from the finished leg's line the vehicle circles away from.
    assert m["loiter_max_cross_track_m"] < 10.0
    # A mission that never ends says so; a log without the key is measured whole.
    never = {**log, "mission_complete": np.zeros_like(log["mission_complete"])}
    assert metrics.compute(never, default_params().thrust_max)["mission_complete_s"] is None
    legacy = {key: v for key, v in log.items() if key != "mission_complete"}
    assert "mission_complete_s" not in metrics.compute(legacy, default_params().thrust_max)


def test_the_full_stack_summary_rebuilds_the_in_process_measurement(short_mission):
    """tracking() from the truth states alone (what the SITL logs) gives the flight computer's
    own cross-track (mission path, then hold circle), segment, mission end and prefiltered
    reference: with truth measurements they are the same numbers exactly."""
    path, log = short_mission
    cfg = FlightConfig()
    rebuilt = tracking(
        {k: log[k] for k in ("t_s", "states", "commands")}, path, cfg.k_e_m, cfg.startup_delay_s
    )
    for key in ("cross_track_m", "segment", "mission_complete", "alt_target_m", "alt_ref_m"):
        assert np.array_equal(rebuilt[key], log[key], equal_nan=key not in ("segment", "mission_complete"))
