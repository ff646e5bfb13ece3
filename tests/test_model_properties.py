"""Checks 4–6: Galilean invariance in a constant wind, mirror symmetry in δa, RK4's order."""

from __future__ import annotations

import numpy as np
import pytest

from ppf.sitl.model import Simulator, simulate
from ppf.sitl.model.params import rot_x, rot_y, rot_z
from ppf.sitl.model.trim import glide_trim
from ppf.sitl.wind import ConstantWind

MIRRORED = [1, 3, 5, 7, 9, 11, 13, 15]  # y_E, φ, ψ, ψr, v, p, r, ψ̇r change sign under y → −y


def _galilean_pair(params, x0, wind, dt):
    x_wind = x0.copy()
    x_wind[8:11] += rot_x(x0[3]) @ rot_y(x0[4]) @ rot_z(x0[5]) @ wind  # same initial airspeed vector
    command = (0.3, 0.1, 120.0)
    calm = simulate(params, x0, 60.0, command=command, dt_s=dt)
    windy = simulate(params, x_wind, 60.0, command=command, wind=ConstantWind(wind), dt_s=dt)
    return calm, windy


def test_galilean_constant_wind(params, paper_ic):
    """Air-relative motion in a steady wind equals the calm-air motion; the track drifts by W·t.

    The right-hand side is exactly invariant; the integrated trajectories differ only by RK4's
    truncation error (the body-axis wind components rotate with the payload), so the gap must
    be small at 100 Hz and shrink ~16× when the step halves.
    """
    wind = np.array([3.0, -2.0, 0.5])
    calm, windy = _galilean_pair(params, paper_ic, wind, 0.01)
    t = calm.t_s[:, None]
    assert np.max(np.abs(windy.states[:, 0:3] - wind * t - calm.states[:, 0:3])) < 1e-6  # m
    gap = np.max(np.abs(windy.states[:, 3:8] - calm.states[:, 3:8]))
    assert gap < 1e-8  # rad
    np.testing.assert_allclose(windy.states[:, 11:16], calm.states[:, 11:16], rtol=0, atol=1e-8)
    for k in range(0, len(t), 500):
        x = windy.states[k]
        air = x[8:11] - rot_x(x[3]) @ rot_y(x[4]) @ rot_z(x[5]) @ wind
        np.testing.assert_allclose(air, calm.states[k, 8:11], rtol=0, atol=1e-8)
    calm_h, windy_h = _galilean_pair(params, paper_ic, wind, 0.005)
    assert np.max(np.abs(windy_h.states[:, 3:8] - calm_h.states[:, 3:8])) < gap / 10
    assert np.max(np.abs(windy.states[-1, 0:3] - calm.states[-1, 0:3])) > 100.0  # the wind did act


def test_mirror_symmetry_in_delta_a(params):
    x0 = np.array(glide_trim(params, thrust_N=100.0).state)
    right = simulate(params, x0, 60.0, command=(0.4, 0.0, 100.0))
    left = simulate(params, x0, 60.0, command=(-0.4, 0.0, 100.0))
    sign = np.ones(16)
    sign[MIRRORED] = -1.0
    np.testing.assert_allclose(left.states, right.states * sign, rtol=0, atol=1e-9)
    assert np.degrees(right.states[-1, 5]) > 200.0  # a real turn: over half a circle
    assert abs(right.states[-1, 7]) > 1e-4  # with twist, which must mirror as well


@pytest.mark.parametrize("command", [(0.0, 0.0, 0.0), (0.3, 0.1, 100.0)])
def test_rk4_fourth_order(params, paper_ic, command):
    """Halving dt cuts the global error 2⁴ = 16-fold (smooth inputs: controls held throughout)."""
    finals = {
        dt: simulate(params, paper_ic, 10.0, command=command, dt_s=dt).states[-1]
        for dt in (0.02, 0.01, 0.005)
    }
    err_coarse = np.linalg.norm(finals[0.02] - finals[0.01])
    err_fine = np.linalg.norm(finals[0.01] - finals[0.005])
    assert 14.0 < err_coarse / err_fine < 18.0
    assert err_fine < 1e-6  # and 100 Hz is accurate: docs/model.md §4.5 found 3e-8 over 20 s


def test_simulator_chunks_equal_one_run(params, paper_ic):
    """Advancing in 2-step control periods gives the same trajectory, bit for bit, as one call."""
    whole = simulate(params, paper_ic, 4.0, command=(0.2, 0.0, 150.0), actuators0=(0.0, 0.0, 0.0))
    sim = Simulator(params, paper_ic)
    for _ in range(200):
        sim.advance((0.2, 0.0, 150.0), 2)
    assert np.array_equal(sim.x, whole.states[-1])
    assert np.array_equal(sim.actuators, whole.actuators[-1])


def test_actuators_saturate_slew_and_lag(params, paper_ic):
    sim = Simulator(params, paper_ic)
    tr = sim.advance((5.0, 0.0, 1e4), 300)  # out-of-range commands saturate like a real servo
    left, right, thrust = tr.actuators.T
    assert np.all(left == 0.0)
    assert np.max(np.diff(np.r_[0.0, right])) <= params.brake_slew_per_s * sim.dt_s + 1e-15
    assert right[99] == pytest.approx(1.0) and right.max() <= 1.0  # full travel in 1 s
    assert np.max(np.diff(np.r_[0.0, thrust])) <= params.thrust_slew_N_s * sim.dt_s + 1e-12
    assert thrust.max() <= params.thrust_max
    # Slew-limited at first (3 N a step), then the 0.3 s lag governs: the gap to T_max shrinks
    # by exactly e^(−dt/τ) a step.
    np.testing.assert_allclose(np.diff(thrust[:40]), 3.0, rtol=1e-12)
    gap = params.thrust_max - thrust[150:]
    np.testing.assert_allclose(gap[1:] / gap[:-1], np.exp(-sim.dt_s / params.thrust_lag_s), rtol=1e-9)
