"""Checks 3 and 8: the trim tables of docs/model.md §7 and the glide from the paper's initial state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ppf.sitl.model import simulate
from ppf.sitl.model.dynamics import velocity_ned
from ppf.sitl.model.trim import glide_trim, level_trim, steady_turn

SPEED_REL = 0.01  # ±1 % on speeds and thrust (issue check 3)
ANGLE_DEG = 0.2  # ±0.2° on angles


def test_unpowered_glide_table_7_1(params):
    g = glide_trim(params)
    assert g.airspeed_m_s == pytest.approx(8.13, rel=SPEED_REL)
    assert g.horizontal_speed_m_s == pytest.approx(7.98, rel=SPEED_REL)
    assert g.sink_m_s == pytest.approx(1.50, rel=SPEED_REL)
    assert g.glide_ratio == pytest.approx(5.31, rel=SPEED_REL)
    assert g.alpha_deg == pytest.approx(8.20, abs=ANGLE_DEG)
    assert g.theta_deg == pytest.approx(-0.73, abs=ANGLE_DEG)
    assert g.theta_r_deg == pytest.approx(5.26, abs=ANGLE_DEG)


@pytest.mark.parametrize(
    ("thrust", "climb", "airspeed", "alpha", "theta"),
    [
        (0.0, -1.505, 8.13, 8.20, -0.73),
        (50.0, -1.004, 8.07, 8.48, 3.10),
        (100.0, -0.502, 8.00, 8.76, 6.95),
        (200.0, 0.485, 7.79, 9.37, 14.76),
        (272.7, 1.176, 7.59, 9.86, 20.63),
    ],
)
def test_thrust_table_7_3(params, thrust, climb, airspeed, alpha, theta):
    t = glide_trim(params, thrust_N=thrust)
    assert t.climb_m_s == pytest.approx(climb, rel=SPEED_REL)
    assert t.airspeed_m_s == pytest.approx(airspeed, rel=SPEED_REL)
    assert t.alpha_deg == pytest.approx(alpha, abs=ANGLE_DEG)
    assert t.theta_deg == pytest.approx(theta, abs=ANGLE_DEG)


def test_level_flight_7_3(params):
    lv = level_trim(params)
    assert lv.thrust_N == pytest.approx(150.5, rel=SPEED_REL)
    assert abs(lv.climb_m_s) < 1e-8
    assert lv.airspeed_m_s == pytest.approx(7.91, rel=SPEED_REL)
    assert lv.alpha_deg == pytest.approx(9.06, abs=ANGLE_DEG)
    assert lv.theta_deg == pytest.approx(10.87, abs=ANGLE_DEG)
    assert params.thrust_max == pytest.approx(272.7, rel=1e-3)


@pytest.mark.parametrize(
    ("delta_s", "airspeed", "sink", "glide_ratio", "alpha"),
    [(0.25, 7.31, 1.80, 3.94, 11.7), (0.50, 6.76, 1.98, 3.26, 14.5), (1.00, 6.02, 2.19, 2.56, 18.8)],
)
def test_symmetric_brake_table_7_2(params, delta_s, airspeed, sink, glide_ratio, alpha):
    b = glide_trim(params, delta_s=delta_s)
    assert b.airspeed_m_s == pytest.approx(airspeed, rel=SPEED_REL)
    assert b.sink_m_s == pytest.approx(sink, rel=SPEED_REL)
    assert b.glide_ratio == pytest.approx(glide_ratio, rel=SPEED_REL)
    assert b.alpha_deg == pytest.approx(alpha, abs=ANGLE_DEG)


@pytest.mark.parametrize(
    ("delta_a", "rate", "bank", "sink", "airspeed", "radius_table"),
    [
        (0.05, 0.99, 0.80, 1.54, 8.02, 463),
        (0.10, 1.97, 1.56, 1.58, 7.93, 231),
        (0.25, 4.76, 3.69, 1.68, 7.68, 92),
        (0.50, 9.12, 6.73, 1.84, 7.34, 46),
        (0.75, 13.23, 9.44, 1.98, 7.06, 31),
        (1.00, 17.20, 11.95, 2.12, 6.83, 23),
    ],
)
def test_turn_table_7_4(params, delta_a, rate, bank, sink, airspeed, radius_table):
    t = steady_turn(params, delta_a)
    assert t.rate_deg_s == pytest.approx(rate, rel=SPEED_REL)
    assert t.bank_deg == pytest.approx(bank, abs=ANGLE_DEG)
    assert t.sink_m_s == pytest.approx(sink, rel=SPEED_REL)
    assert t.airspeed_m_s == pytest.approx(airspeed, rel=SPEED_REL)
    # docs/model.md §7.4's V/ψ̇ column is airspeed / turn rate (rounded to 1 m); ours is the ground
    # track's (horizontal speed / rate, checked by a circle fit below), which differs by ≤ 2 %.
    assert t.airspeed_m_s / math.radians(t.rate_deg_s) == pytest.approx(radius_table, rel=0.01, abs=0.6)
    assert t.radius_m == pytest.approx(radius_table, rel=0.025)


def test_turn_radius_is_the_ground_track_radius(params):
    """Fit a circle to the settled track: it must have the reported radius."""
    turn = steady_turn(params, 0.25)
    x0 = np.array(glide_trim(params).state)
    tr = simulate(params, x0, 90.0, command=(0.25, 0.0, 0.0))
    ne = tr.states[6000:, 0:2]  # after 60 s
    A = np.column_stack([2 * ne, np.ones(len(ne))])
    (cx, cy, c), *_ = np.linalg.lstsq(A, (ne**2).sum(axis=1), rcond=None)
    radius = math.sqrt(c + cx * cx + cy * cy)
    assert radius == pytest.approx(turn.radius_m, rel=0.002)  # the track still spirals down slightly
    assert turn.rate_deg_s > 0 and np.all(np.diff(np.unwrap(tr.states[:, 5])) > 0)  # δa > 0 turns right


def test_glide_from_paper_initial_state_7_7(params, paper_ic):
    tr = simulate(params, paper_ic, 120.0)
    h = -tr.states[:, 2]
    assert h[6000] == pytest.approx(139.7, abs=0.05)  # docs/model.md prints one decimal
    assert h[12000] == pytest.approx(49.4, abs=0.05)
    v = velocity_ned(tr.states)
    speed, sink = np.linalg.norm(v, axis=1), v[:, 2]
    # Settled: |ΔV| and |Δsink| stay below 0.05 m/s after 13.4 s (docs/model.md §7.7).
    off = (np.abs(speed - speed[-1]) >= 0.05) | (np.abs(sink - sink[-1]) >= 0.05)
    settle_s = tr.t_s[np.flatnonzero(off)[-1] + 1]
    assert 12.0 <= settle_s <= 15.0
    assert np.ptp(sink[6000:]) < 1e-3  # stable: no oscillation left after 60 s
    # The payload swings: θ from −5.8° to +2.8°, θr up to 8.4° within the first seconds.
    early = tr.states[:300]
    assert np.degrees(early[:, 4].min()) == pytest.approx(-5.8, abs=0.3)
    assert np.degrees(early[:, 6].max()) == pytest.approx(8.4, abs=0.3)
