"""The tuning protocol is reproducible and the shipped defaults are its choice."""

from __future__ import annotations

from ppf.experiments.tuning import GRID, cost, defaults_match, full_grid, local_grid, tune


def test_defaults_are_the_protocols_choice_among_their_grid_neighbours():
    """The fixed point, locally: on the defaults and every grid value one step from them (one
    axis at a time), the protocol chooses the defaults. The full grid is ``ppf experiment tune``."""
    grid = local_grid()
    result = tune(workers=2, grid=grid)
    assert defaults_match(result["choice"]) == {"lateral": True, "longitudinal": True}
    lateral = grid["lateral"]
    assert sum(1 for e in result["evaluated"] if e["job"][0] == "lateral") == len(lateral["settings"]) * (
        1 + len(lateral["omega_c"])
    )
    # Every axis is tried on both sides where the grid has a value there, and every crab source.
    assert {s[2] for s in lateral["settings"]} == set(GRID["lateral"]["crab"])
    assert {s[0] for s in grid["longitudinal"]["settings"]} == {10.0, 20.0}
    # The choice is interior where it matters: not at the top of the LADRC ω_c grid.
    assert result["choice"]["lateral"]["ladrc_omega_c"] < max(GRID["lateral"]["omega_c"])


def test_the_local_grid_is_part_of_the_full_grid():
    full, local = full_grid(), local_grid()
    for channel in GRID:
        assert set(local[channel]["settings"]) <= set(full[channel]["settings"])
        assert set(local[channel]["omega_c"]) <= set(full[channel]["omega_c"])


def test_cost_punishes_non_convergence_and_limit_cycles():
    good = {"rms_cross_track_m": 0.5, "lateral_max_after_wind_m": 4.0, "saturation_fraction_lateral": 0.0,
            "chattering_lateral": 0.001, "final_cross_track_m": 0.3, "tracking_max_m": 0.5}  # fmt: skip
    assert cost("lateral", good) < cost("lateral", {**good, "tracking_max_m": 2.0}) - 50
    assert cost("lateral", good) < cost("lateral", {**good, "saturation_fraction_lateral": 0.3}) - 5
