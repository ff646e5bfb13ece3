"""The tuning protocol is reproducible and the shipped defaults are its choice."""

from __future__ import annotations

from ppf.experiments.tuning import GRID, cost, defaults_match, tune


def test_defaults_are_the_protocols_choice():
    result = tune(workers=2)
    assert defaults_match(result["choice"]) == {"lateral": True, "longitudinal": True}
    g = GRID["lateral"]
    n_lat = len(g["omega_o"]) * len(g["input_lag_s"]) * len(g["crab"]) * (1 + len(g["omega_c"]))
    assert sum(1 for e in result["evaluated"] if e["job"][0] == "lateral") == n_lat
    # The choice is interior where it matters: not at the top of the LADRC ω_c grid.
    assert result["choice"]["lateral"]["ladrc_omega_c"] < max(GRID["lateral"]["omega_c"])


def test_cost_punishes_non_convergence_and_limit_cycles():
    good = {"rms_cross_track_m": 0.5, "lateral_max_after_wind_m": 4.0, "saturation_fraction_lateral": 0.0,
            "chattering_lateral": 0.001, "final_cross_track_m": 0.3, "tracking_max_m": 0.5}  # fmt: skip
    assert cost("lateral", good) < cost("lateral", {**good, "tracking_max_m": 2.0}) - 50
    assert cost("lateral", good) < cost("lateral", {**good, "saturation_fraction_lateral": 0.3}) - 5
