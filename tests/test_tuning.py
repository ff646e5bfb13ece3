"""The tuning protocol is reproducible and the shipped defaults are its choice."""

from __future__ import annotations

import pytest

from ppf.experiments.tuning import GRID, cost, defaults_match, full_grid, laws_at, local_grid, tune


@pytest.mark.parametrize("gains", ["50hz", "1hz"])
def test_each_gain_set_is_the_protocols_choice_among_its_grid_neighbours(gains):
    """The fixed point, locally: on the set and every grid value one step from it (one axis at
    a time), the protocol chooses the set. The full grid is ``ppf experiment tune --gains NAME``
    (the 50hz-gps1hz set too: its 50 Hz flights make its star a minute more of the suite)."""
    grid = local_grid(gains)
    result = tune(workers=2, grid=grid, gains=gains)
    assert defaults_match(result["choice"], gains) == {"lateral": True, "longitudinal": True}
    lateral = grid["lateral"]
    # Every axis is tried on both sides where the grid has a value there, and every crab source.
    assert {s[3] for s in lateral["settings"]} == set(GRID[gains]["lateral"]["crab"])
    for channel, g in grid.items():
        flown = sum(1 for e in result["evaluated"] if e["job"][0] == channel)
        assert flown == sum(len(p) + len(w) for p, w in (laws_at(g, s) for s in g["settings"]))


@pytest.mark.parametrize("gains", list(GRID))
def test_the_local_grid_is_part_of_the_full_grid(gains):
    full, local = full_grid(gains), local_grid(gains)
    for channel in GRID[gains]:
        assert set(local[channel]["settings"]) <= set(full[channel]["settings"])
        assert set(local[channel]["smc"]) <= set(full[channel]["smc"])
        assert set(local[channel]["omega_c"]) <= set(full[channel]["omega_c"])


def test_cost_punishes_non_convergence_and_limit_cycles():
    good = {"rms_cross_track_m": 0.5, "lateral_max_after_wind_m": 4.0, "saturation_fraction_lateral": 0.0,
            "chattering_lateral": 0.001, "final_cross_track_m": 0.3, "tracking_max_m": 0.5,
            "lateral_max_before_wind_m": 0.05}  # fmt: skip
    assert cost("lateral", good) < cost("lateral", {**good, "tracking_max_m": 2.0}) - 50
    assert cost("lateral", good) < cost("lateral", {**good, "saturation_fraction_lateral": 0.3}) - 5
    # A limit cycle in calm air costs what it measures.
    assert cost("lateral", {**good, "lateral_max_before_wind_m": 0.4}) == pytest.approx(
        cost("lateral", good) + 0.35
    )
