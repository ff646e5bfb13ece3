"""Check 10: bad input is a clear ValueError naming the field, never a silent NaN trajectory;
parameters load from TOML and overrides propagate to derived quantities."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ppf.sitl.model import (
    LinesSlackWarning,
    SimulationDivergedError,
    Simulator,
    default_params,
    derivatives,
    load_params,
    simulate,
)


@pytest.mark.parametrize(("index", "value", "name"), [(2, math.nan, "z_D_m"), (12, math.inf, "q_p_rad_s")])
def test_non_finite_state_names_the_field(params, paper_ic, index, value, name):
    paper_ic[index] = value
    with pytest.raises(ValueError, match=name):
        derivatives(0.0, paper_ic, (0, 0, 0), (0, 0, 0), params)


@pytest.mark.parametrize(
    ("u", "name"),
    [
        ((math.nan, 0, 0), "delta_a"),
        ((1.5, 0, 0), "delta_a"),
        ((0, -0.1, 0), "delta_s"),
        ((0.6, 0.6, 0), "delta_s"),
        ((0, 0, -1.0), "thrust_N"),
        ((0, 0, 400.0), "thrust_N"),
        ((0, 0, math.inf), "thrust_N"),
    ],
)
def test_bad_controls_name_the_field(params, paper_ic, u, name):
    with pytest.raises(ValueError, match=name):
        derivatives(0.0, paper_ic, u, (0, 0, 0), params)


def test_bad_shapes_and_wind(params, paper_ic):
    with pytest.raises(ValueError, match="16 states"):
        derivatives(0.0, paper_ic[:15], (0, 0, 0), (0, 0, 0), params)
    with pytest.raises(ValueError, match="wind_ned"):
        derivatives(0.0, paper_ic, (0, 0, 0), (0, math.nan, 0), params)
    with pytest.raises(ValueError, match="time"):
        derivatives(math.nan, paper_ic, (0, 0, 0), (0, 0, 0), params)


def test_simulator_rejects_nan_commands_and_wind(params, paper_ic):
    sim = Simulator(params, paper_ic)
    with pytest.raises(ValueError, match="command"):
        sim.advance((0.0, math.nan, 0.0))
    assert sim.steps == 0 and np.array_equal(sim.x, paper_ic)  # nothing was lost
    sim = Simulator(params, paper_ic, wind=lambda t, pos: np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="wind"):
        sim.advance((0.0, 0.0, 0.0))


def test_divergence_is_an_error_not_nan(params, paper_ic):
    """A state driven out of the model's domain stops with an error naming the time."""
    wild = paper_ic.copy()
    wild[8:11] = (1e6, 0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SimulationDivergedError, match="non-finite at t ="):
            simulate(params, wild, 5.0)


def test_slack_lines_warn(params, paper_ic):
    """Climbing fast pushes the canopy down onto the payload: the lines go slack, and we say so."""
    climbing = paper_ic.copy()
    climbing[10] = -15.0
    with pytest.warns(LinesSlackWarning, match="slack"):
        tr = simulate(params, climbing, 1.0)
    assert tr.line_tension_N.min() <= 0.0


def test_line_tension_at_trim_is_payload_weight(params, paper_ic):
    tr = simulate(params, paper_ic, 60.0)
    # Settled glide: the lines carry the payload's weight less its drag share (docs/model.md §6: 748 N).
    assert tr.line_tension_N[-1] == pytest.approx(748.7, rel=0.01)


def test_payload_mass_override_propagates():
    p = default_params(payload_mass_kg=100.0)
    base = default_params()
    assert p.payload_inertia[2, 2] == pytest.approx(base.payload_inertia[2, 2] * 100 / 76.5)
    assert p.twist_stiffness == pytest.approx(base.twist_stiffness * 100 / 76.5)
    assert p.thrust_max == pytest.approx((100 + 6.9) * 9.81 / 3)


@pytest.mark.parametrize(
    ("overrides", "name"),
    [
        ({"payload_mass_kg": -1.0}, "payload_mass_kg"),
        ({"rho_kg_m3": math.nan}, "rho_kg_m3"),
        ({"rigging_angle_rad": 2.0}, "rigging_angle_rad"),
        ({"payload_box_m": (1.0, 0.0, 1.0)}, r"payload_box_m\[1\]"),
        ({"aero": {"CL0": "big"}}, "aero.CL0"),
        ({"aero": {"CL9": 1.0}}, "CL9"),
        ({"aero_set": "Z"}, "aero_set"),
        ({"no_such": 1.0}, "no_such"),
        ({"thrust_slew_N_s": 0.0}, "thrust_slew_N_s"),
        ({"include_enclosed_air": 1}, "include_enclosed_air"),
    ],
)
def test_bad_parameters_name_the_field(overrides, name):
    with pytest.raises(ValueError, match=name):
        default_params(**overrides)


def test_load_params_from_toml(tmp_path):
    f = tmp_path / "heavy.toml"
    f.write_text('payload_mass_kg = 90.0\naero_set = "A"\n[aero]\nCnda = 0.01\n', encoding="utf-8")
    p = load_params(f)
    assert p.payload_mass_kg == 90.0 and p.aero.CL0 == 0.40 and p.aero.Cnda == 0.01


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("payload_mass_kg = ", "malformed TOML"),
        ("payload_mass_kg = 'heavy'", "payload_mass_kg"),
        ("span_m = -3.0", "span_m"),
        ("[aero]\nCL0 = nan", "aero.CL0"),
        ("wingspan = 3", "wingspan"),
    ],
)
def test_malformed_toml_is_a_clear_error(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=match) as info:
        load_params(f)
    assert str(f) in str(info.value)


def test_missing_toml_file(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        load_params(tmp_path / "nope.toml")
