"""Check 2: with no air, no gravity and no joint springs the two-body system conserves kinetic
energy and linear momentum, and the relative-roll constraint holds (docs/model.md §4.5)."""

from __future__ import annotations

import warnings

import numpy as np

from ppf.sitl.model import LinesSlackWarning, canopy_outputs, default_params, simulate
from ppf.sitl.model.params import rot_x, rot_y, rot_z

FREE = default_params(rho_kg_m3=0.0, g_m_s2=0.0, twist_stiffness_N_m_rad=0.0, twist_damping_N_m_s_rad=0.0)

# Violent rates: the canopy spins through five turns of twist and the hinge swings to 90°. The
# payload pitch stays below ~75°: a free tumble through θ = ±90° would test the Euler-angle
# kinematics' singularity (the state of docs/model.md §2.1), not the dynamics.
X0 = np.array([0, 0, -230, 0.1, 0.05, 0.3, 0.2, -0.1, 8, 1, 1.5, 0.7, -1.75, 1.35, 2.83, 2.03])


def invariants(x: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Kinetic energy (J), inertial linear momentum (kg m/s, NED), relative-roll rate residual."""
    p = FREE
    C_pn = rot_x(x[3]) @ rot_y(x[4]) @ rot_z(x[5])
    C_lp = rot_z(x[7]) @ rot_y(x[6])
    C_cl = rot_y(p.rigging_angle_rad)
    C_cn = C_cl @ C_lp @ C_pn
    out = canopy_outputs(x, (0, 0, 0), (0, 0, 0), p)
    V_c, w_c = out["V_c_m_s"], out["omega_c_rad_s"]
    V_p, w_p = x[8:11], x[11:14]
    m_p, m_c = p.payload_mass_kg, p.canopy_inertial_mass_kg
    energy = 0.5 * (m_p * V_p @ V_p + w_p @ p.payload_inertia @ w_p + m_c * V_c @ V_c)
    energy += 0.5 * w_c @ p.canopy_inertia_kg_m2 @ w_c
    momentum = m_p * C_pn.T @ V_p + m_c * C_cn.T @ V_c
    n_l = np.array([np.cos(x[7]), -np.sin(x[7]), 0.0])
    roll_residual = float(n_l @ (C_cl.T @ w_c - C_lp @ w_p))
    return float(energy), momentum, roll_residual


def test_free_two_body_conserves_energy_and_momentum():
    assert FREE.apparent_mass_kg.max() == 0.0 and FREE.enclosed_air_mass_kg == 0.0
    with warnings.catch_warnings():
        # Without gravity or air nothing tensions the lines; the slack warning is expected here.
        warnings.simplefilter("ignore", LinesSlackWarning)
        tr = simulate(FREE, X0, 20.0, dt_s=0.002)
    assert np.degrees(np.abs(tr.states[:, 4]).max()) < 80.0
    assert np.degrees(np.ptp(tr.states[:, 7])) > 1000.0  # it really is violent
    e0, p0, _ = invariants(tr.states[0])
    for x in tr.states[::50]:
        e, mom, roll = invariants(x)
        assert abs(e - e0) <= 1e-8 * e0
        assert np.max(np.abs(mom - p0)) <= 1e-6  # kg m/s, out of |P| ≈ 700
        assert abs(roll) <= 1e-12


def test_energy_is_not_trivially_constant():
    """The invariant check can fail: with gravity on, energy moves by far more than 1e-8."""
    p = FREE.replace(g_m_s2=9.81)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LinesSlackWarning)
        tr = simulate(p, X0, 2.0, dt_s=0.002)
    e0, _, _ = invariants(tr.states[0])
    e1, _, _ = invariants(tr.states[-1])
    assert abs(e1 - e0) > 1e-3 * e0
