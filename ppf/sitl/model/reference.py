"""Reference implementation of the 8-DOF equations: docs/model.md §2–§4 written out literally in numpy.

Owns: nothing the simulator runs on. It fills the dense 17×17 system M·X = F exactly as the
tables of docs/model.md §4.1–§4.2 print it and solves it with ``numpy.linalg.solve``. It is slow
(~0.2 ms a call) and exists so that the compiled block-elimination path in
:mod:`sitl.model.dynamics` can be checked against an independent, readable transcription.
"""

from __future__ import annotations

import math

import numpy as np

from .params import Params, rot_x, rot_y, rot_z


def skew(a: np.ndarray) -> np.ndarray:
    """S(a), so that a × b = S(a) b (docs/model.md §1.5)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def reference_accelerations(
    x: np.ndarray, u: tuple[float, float, float], wind_ned: np.ndarray, p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """Solve docs/model.md §4 densely. Returns (X (17,), xdot (16,))."""
    x = np.asarray(x, dtype=float)
    delta_a, delta_s, thrust_N = u
    phi, theta, psi, th_r, ps_r = x[3], x[4], x[5], x[6], x[7]
    V_p, w_p = x[8:11], x[11:14]
    dth_r, dps_r = x[14], x[15]

    C_pn = rot_x(phi) @ rot_y(theta) @ rot_z(psi)
    C_lp = rot_z(ps_r) @ rot_y(th_r)
    C_cl = rot_y(p.rigging_angle_rad)
    C_cp = C_cl @ C_lp
    C_pc = C_cp.T
    C_cn = C_cp @ C_pn

    r_p, r_c = p.r_p_m, p.r_c_m
    r_ac = np.array([p.aero_ref_x_m, 0.0, 0.0])
    dw_l = np.array([math.sin(ps_r) * dth_r, math.cos(ps_r) * dth_r, dps_r])
    w_c = C_cp @ w_p + C_cl @ dw_l
    V_c = C_cp @ (V_p + np.cross(w_p, r_p)) - np.cross(w_c, r_c)

    W_n = np.asarray(wind_ned, dtype=float)
    W_p, W_c = C_pn @ W_n, C_cn @ W_n
    Va_p = V_p - W_p
    Va_c = V_c - W_c
    v_ac = V_c + np.cross(w_c, r_ac) - W_c
    V = float(np.linalg.norm(v_ac))
    alpha = math.atan2(v_ac[2], v_ac[0])
    beta = math.asin(v_ac[1] / V) if V > 0 else 0.0
    qbar = 0.5 * p.rho_kg_m3 * V * V
    Vr = max(V, p.min_airspeed_m_s)

    # Brake mixing (docs/model.md §3.5).
    d_right = delta_s + max(delta_a, 0.0)
    d_left = delta_s + max(-delta_a, 0.0)
    d_mean = 0.5 * (d_left + d_right)
    a = p.aero
    b, c, S = p.span_m, p.chord_m, p.area_m2
    CL = a.CL0 + a.CLa * alpha + a.CLds * d_mean
    CD = a.CD0 + a.CDa2 * alpha**2 + a.CDds * d_mean
    CY = a.CYb * beta
    Cl = a.Clb * beta + b / (2 * Vr) * (a.Clp * w_c[0] + a.Clr * w_c[2]) + a.Clda * delta_a
    Cm = a.Cm0 + a.Cma * alpha + c / (2 * Vr) * a.Cmq * w_c[1]
    Cn = a.Cnb * beta + b / (2 * Vr) * (a.Cnp * w_c[0] + a.Cnr * w_c[2]) + a.Cnda * delta_a
    uu, vv, ww = v_ac
    F_aero = 0.5 * p.rho_kg_m3 * V * S * np.array([CL * ww - CD * uu, -CD * vv, -CL * uu - CD * ww])
    F_aero += qbar * S * np.array([0.0, CY, 0.0])
    M_aero = qbar * S * np.array([b * Cl, c * Cm, b * Cn]) + np.cross(r_ac, F_aero)

    F_p_aero = -0.5 * p.rho_kg_m3 * np.linalg.norm(Va_p) * p.payload_area_m2 * p.payload_cd * Va_p
    G_p = p.payload_mass_kg * C_pn @ np.array([0.0, 0.0, p.g_m_s2])
    G_c = p.canopy_mass_kg * C_cn @ np.array([0.0, 0.0, p.g_m_s2])
    T_p = np.array([thrust_N, 0.0, 0.0])

    n_l = np.array([math.cos(ps_r), -math.sin(ps_r), 0.0])
    y_l = np.array([math.sin(ps_r), math.cos(ps_r), 0.0])
    z_l = np.array([0.0, 0.0, 1.0])
    m_y = -p.hinge_stiffness_N_m_rad * th_r - p.hinge_damping_N_m_s_rad * dth_r
    m_p, m_ci = p.payload_mass_kg, p.canopy_inertial_mass_kg
    J_p, J_c = p.payload_inertia, p.canopy_inertia_kg_m2
    M_a, I_a = np.diag(p.apparent_mass_kg), np.diag(p.apparent_inertia_kg_m2)
    I3 = np.eye(3)

    M = np.zeros((17, 17))
    M[0:3, 0:3] = m_p * I3
    M[0:3, 12:15] = C_pc
    M[3:6, 3:6] = J_p
    M[3:6, 12:15] = skew(r_p) @ C_pc
    M[3:6, 15] = C_pc @ C_cl @ n_l
    M[3:6, 16] = C_pc @ C_cl @ z_l
    M[6:9, 6:9] = m_ci * I3 + M_a
    M[6:9, 12:15] = -I3
    M[9:12, 9:12] = J_c + I_a
    M[9:12, 12:15] = -skew(r_c)
    M[9:12, 15] = -C_cl @ n_l
    M[9:12, 16] = -C_cl @ z_l
    M[12:15, 0:3] = I3
    M[12:15, 3:6] = -skew(r_p)
    M[12:15, 6:9] = -C_pc
    M[12:15, 9:12] = C_pc @ skew(r_c)
    M[15, 3:6] = -n_l @ C_lp
    M[15, 9:12] = n_l @ C_cl.T
    M[16, 16] = 1.0

    F = np.zeros(17)
    F[0:3] = F_p_aero + G_p + T_p - m_p * np.cross(w_p, V_p)
    F[3:6] = -np.cross(w_p, J_p @ w_p) - C_pc @ C_cl @ y_l * m_y
    F[6:9] = F_aero + G_c - m_ci * np.cross(w_c, V_c) - np.cross(w_c, M_a @ Va_c) - M_a @ np.cross(w_c, W_c)
    F[9:12] = M_aero - np.cross(w_c, (J_c + I_a) @ w_c) + C_cl @ y_l * m_y
    if p.munk_moment:
        F[9:12] -= np.cross(Va_c, M_a @ Va_c)
    F[12:15] = (
        -np.cross(w_p, V_p)
        - np.cross(w_p, np.cross(w_p, r_p))
        + C_pc @ (np.cross(w_c, V_c) + np.cross(w_c, np.cross(w_c, r_c)))
    )
    F[15] = dth_r * dps_r - n_l @ np.cross(dw_l, C_lp @ w_p)
    F[16] = -p.twist_stiffness * ps_r - p.twist_damping * dps_r

    X = np.linalg.solve(M, F)

    dw_dot_l = C_cl.T @ X[9:12] - C_lp @ X[3:6] + np.cross(dw_l, C_lp @ w_p)
    th_r_dd = math.sin(ps_r) * dw_dot_l[0] + math.cos(ps_r) * dw_dot_l[1]
    ps_r_dd = dw_dot_l[2]

    euler_rates = (
        np.array(
            [
                [1.0, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
                [0.0, math.cos(phi), -math.sin(phi)],
                [0.0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
            ]
        )
        @ w_p
    )
    xdot = np.concatenate([C_pn.T @ V_p, euler_rates, [dth_r, dps_r], X[0:3], X[3:6], [th_r_dd, ps_r_dd]])
    return X, xdot
