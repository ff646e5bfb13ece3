"""The 8-DOF right-hand side: ``derivatives(t, x, u, wind_ned, params) -> xdot``.

Owns: the compiled equations of motion of docs/model.md §2–§4 and their public, validated entry
points. State x (16, SI, rad) is docs/model.md §2.1:

    [x_N, y_E, z_D, φ, θ, ψ, θr, ψr, u_p, v_p, w_p, p_p, q_p, r_p, θ̇r, ψ̇r]

Controls are u = (δa, δs, T_N); the wind is NED air velocity over ground (m/s).

How the 17 unknowns X = [V̇p, ω̇p, V̇c, ω̇c, Fc, m_x, m_z] are found: row 16 gives m_z; the
twelve body rows give each body's accelerations explicitly in terms of λ = (Fc, m_x), with
constant inverse mass matrices; substituting them into the four constraint rows (Om
acceleration match, no relative roll) leaves a 4×4 system G λ = r (a Schur complement),
solved by Gaussian elimination. The result equals the dense solve of
:mod:`sitl.model.reference` to rounding (tests prove it), at ~100× less cost.

Forces are computed per component (canopy aerodynamics, apparent mass, payload drag,
gravity, thrust, joint laws); the integrator lives in :mod:`sitl.model.integrator`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from .params import Params
from .vec3 import add, cross, dot, madd, mat, mm, mtv, mv, norm, scale, sub, transpose, vec

STATE_NAMES = (
    "x_N_m",
    "y_E_m",
    "z_D_m",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "theta_r_rad",
    "psi_r_rad",
    "u_p_m_s",
    "v_p_m_s",
    "w_p_m_s",
    "p_p_rad_s",
    "q_p_rad_s",
    "r_p_rad_s",
    "theta_r_dot_rad_s",
    "psi_r_dot_rad_s",
)
CONTROL_NAMES = ("delta_a", "delta_s", "thrust_N")
# Canopy quantities written by the right-hand side next to xdot (docs/model.md §2.1, §2.2, §6).
AUX_NAMES = (
    "V_c_x_m_s",
    "V_c_y_m_s",
    "V_c_z_m_s",
    "w_c_x_rad_s",
    "w_c_y_rad_s",
    "w_c_z_rad_s",
    "alpha_rad",
    "beta_rad",
    "airspeed_m_s",
    "line_tension_N",
)
N_STATE, N_UNKNOWN, N_AUX = 16, 17, len(AUX_NAMES)
#: The paper's initial state (docs/model.md §7.7): h = 230 m, heading north, V_p = [8, 0, 1.5] m/s.
PAPER_INITIAL_STATE = (0.0, 0.0, -230.0, 0.0, 0.0, 0.0, 0.0, 0.0, 8.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0)

_SCALARS = (
    "m_p",
    "m_c",
    "m_ci",
    "g",
    "rho",
    "S",
    "b",
    "c",
    "S_p",
    "CD_p",
    "x_ac",
    "munk",
    "V_min",
    "k_psi",
    "c_psi",
    "k_theta",
    "c_theta",
    "CL0",
    "CLa",
    "CLds",
    "CD0",
    "CDa2",
    "CDds",
    "CYb",
    "Clb",
    "Clp",
    "Clr",
    "Clda",
    "Cm0",
    "Cma",
    "Cmq",
    "Cnb",
    "Cnp",
    "Cnr",
    "Cnda",
    "thrust_max",
    "thrust_lag",
    "thrust_slew",
    "brake_lag",
    "brake_slew",
)
_VECTORS = ("r_p", "r_c", "M_a", "Jp", "Jp_inv", "Mc_inv")
_MATRICES = ("C_cl", "Jc", "Jc_inv", "Kc", "Kp")
CONSTANTS_DTYPE = np.dtype(
    [(n, "f8") for n in _SCALARS]
    + [(n, "f8", (3,)) for n in _VECTORS]
    + [(n, "f8", (3, 3)) for n in _MATRICES]
)


def constants(p: Params) -> np.ndarray:
    """Pack the parameters into the flat record the compiled code reads (a length-1 array)."""
    rec = np.zeros(1, dtype=CONSTANTS_DTYPE)
    r = rec[0]
    a = p.aero
    scalars = {
        "m_p": p.payload_mass_kg,
        "m_c": p.canopy_mass_kg,
        "m_ci": p.canopy_inertial_mass_kg,
        "g": p.g_m_s2,
        "rho": p.rho_kg_m3,
        "S": p.area_m2,
        "b": p.span_m,
        "c": p.chord_m,
        "S_p": p.payload_area_m2,
        "CD_p": p.payload_cd,
        "x_ac": p.aero_ref_x_m,
        "munk": 1.0 if p.munk_moment else 0.0,
        "V_min": p.min_airspeed_m_s,
        "k_psi": p.twist_stiffness,
        "c_psi": p.twist_damping,
        "k_theta": p.hinge_stiffness_N_m_rad,
        "c_theta": p.hinge_damping_N_m_s_rad,
        "thrust_max": p.thrust_max,
        "thrust_lag": p.thrust_lag_s,
        "thrust_slew": p.thrust_slew_N_s,
        "brake_lag": p.brake_lag_s,
        "brake_slew": p.brake_slew_per_s,
    }
    for name in _SCALARS:
        r[name] = scalars[name] if name in scalars else getattr(a, name)
    Jp = p.payload_inertia
    Jc = p.canopy_inertia_kg_m2 + np.diag(p.apparent_inertia_kg_m2)
    Jc_inv = np.linalg.inv(Jc)
    Jp_inv = np.diag(1.0 / np.diag(Jp))
    Mc_inv = 1.0 / (p.canopy_inertial_mass_kg + p.apparent_mass_kg)
    S_rp, S_rc = _skew(p.r_p_m), _skew(p.r_c_m)
    r["r_p"] = p.r_p_m
    r["r_c"] = p.r_c_m
    r["M_a"] = p.apparent_mass_kg
    r["Jp"] = np.diag(Jp)
    r["Jp_inv"] = np.diag(Jp_inv)
    r["Mc_inv"] = Mc_inv
    c_mu, s_mu = math.cos(p.rigging_angle_rad), math.sin(p.rigging_angle_rad)
    r["C_cl"] = np.array([[c_mu, 0.0, -s_mu], [0.0, 1.0, 0.0], [s_mu, 0.0, c_mu]])
    r["Jc"] = Jc
    r["Jc_inv"] = Jc_inv
    # Constant parts of the Fc block of the Schur complement (see the module docstring).
    r["Kc"] = -np.eye(3) / p.payload_mass_kg - np.diag(Mc_inv) + S_rc @ Jc_inv @ S_rc
    r["Kp"] = S_rp @ Jp_inv @ S_rp
    return rec


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@njit(cache=True)
def _solve4(G, r):
    """Gaussian elimination with partial pivoting on a 4×4 system (in place; returns λ)."""
    for k in range(4):
        piv = k
        big = abs(G[k, k])
        for i in range(k + 1, 4):
            if abs(G[i, k]) > big:
                big = abs(G[i, k])
                piv = i
        if piv != k:
            for j in range(4):
                G[k, j], G[piv, j] = G[piv, j], G[k, j]
            r[k], r[piv] = r[piv], r[k]
        for i in range(k + 1, 4):
            f = G[i, k] / G[k, k]
            for j in range(k, 4):
                G[i, j] -= f * G[k, j]
            r[i] -= f * r[k]
    for k in range(3, -1, -1):
        s = r[k]
        for j in range(k + 1, 4):
            s -= G[k, j] * r[j]
        r[k] = s / G[k, k]
    return r


@njit(cache=True)
def rhs(x, d_left, d_right, thrust, w_n, w_e, w_d, cs, xdot, X, aux):
    """Fill xdot (16), X (17) and aux (canopy quantities) for state x and applied controls.

    d_left, d_right are the brake deflections in [0, 1]; thrust in N; wind in NED m/s.
    """
    p = cs[0]
    phi, theta, psi = x[3], x[4], x[5]
    th_r, ps_r = x[6], x[7]
    V_p = (x[8], x[9], x[10])
    w_p = (x[11], x[12], x[13])
    dth_r, dps_r = x[14], x[15]

    # Rotations (docs/model.md §1.3, §1.4).
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    C_pn = (
        (ct * cp, ct * sp, -st),
        (sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct),
        (cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct),
    )
    ctr, str_ = math.cos(th_r), math.sin(th_r)
    cpr, spr = math.cos(ps_r), math.sin(ps_r)
    C_lp = ((cpr * ctr, spr, -cpr * str_), (-spr * ctr, cpr, spr * str_), (str_, 0.0, ctr))
    C_cl = mat(p.C_cl)
    C_cp = mm(C_cl, C_lp)
    C_pc = transpose(C_cp)
    C_cn = mm(C_cp, C_pn)
    r_p, r_c = vec(p.r_p), vec(p.r_c)
    r_ac = (p.x_ac, 0.0, 0.0)

    # Canopy kinematics (docs/model.md §2.1).
    dw_l = (spr * dth_r, cpr * dth_r, dps_r)
    w_c = add(mv(C_cp, w_p), mv(C_cl, dw_l))
    V_c = sub(mv(C_cp, add(V_p, cross(w_p, r_p))), cross(w_c, r_c))

    # Air-relative velocities (docs/model.md §2.2).
    W_n = (w_n, w_e, w_d)
    W_p = mv(C_pn, W_n)
    W_c = mv(C_cn, W_n)
    Va_p = sub(V_p, W_p)
    Va_c = sub(V_c, W_c)
    v_ac = sub(add(V_c, cross(w_c, r_ac)), W_c)
    V = norm(v_ac)
    alpha = math.atan2(v_ac[2], v_ac[0])
    beta = math.asin(min(1.0, max(-1.0, v_ac[1] / V))) if V > 0.0 else 0.0
    qbar = 0.5 * p.rho * V * V
    Vr = max(V, p.V_min)

    # Canopy aerodynamics (docs/model.md §3.5).
    d_a = d_right - d_left
    d_mean = 0.5 * (d_left + d_right)
    CL = p.CL0 + p.CLa * alpha + p.CLds * d_mean
    CD = p.CD0 + p.CDa2 * alpha * alpha + p.CDds * d_mean
    CY = p.CYb * beta
    k_b = p.b / (2.0 * Vr)
    Cl = p.Clb * beta + k_b * (p.Clp * w_c[0] + p.Clr * w_c[2]) + p.Clda * d_a
    Cm = p.Cm0 + p.Cma * alpha + p.c / (2.0 * Vr) * p.Cmq * w_c[1]
    Cn = p.Cnb * beta + k_b * (p.Cnp * w_c[0] + p.Cnr * w_c[2]) + p.Cnda * d_a
    k_f = 0.5 * p.rho * V * p.S
    uu, vv, ww = v_ac
    F_aero = (k_f * (CL * ww - CD * uu), k_f * (-CD * vv) + qbar * p.S * CY, k_f * (-CL * uu - CD * ww))
    M_aero = add((qbar * p.S * p.b * Cl, qbar * p.S * p.c * Cm, qbar * p.S * p.b * Cn), cross(r_ac, F_aero))

    # Payload drag, thrust, gravity (docs/model.md §3.3, §3.4).
    F_p_aero = scale(-0.5 * p.rho * norm(Va_p) * p.S_p * p.CD_p, Va_p)
    G_p = scale(p.m_p * p.g, (C_pn[0][2], C_pn[1][2], C_pn[2][2]))
    G_c = scale(p.m_c * p.g, (C_cn[0][2], C_cn[1][2], C_cn[2][2]))

    # Joint laws and axes (docs/model.md §3.6).
    n_l = (cpr, -spr, 0.0)
    y_l = (spr, cpr, 0.0)
    z_l = (0.0, 0.0, 1.0)
    m_y = -p.k_theta * th_r - p.c_theta * dth_r
    m_z = -p.k_psi * ps_r - p.c_psi * dps_r
    nx_p = mtv(C_lp, n_l)  # C_pc C_cl n_l: roll axis in payload axes
    nx_c = mv(C_cl, n_l)  # roll axis in canopy axes

    # Right-hand sides of the body rows (docs/model.md §4.2), with the known m_y, m_z moved over.
    M_a = vec(p.M_a)
    f_p = sub(add(add(F_p_aero, G_p), (thrust, 0.0, 0.0)), scale(p.m_p, cross(w_p, V_p)))
    Jp_wp = (p.Jp[0] * w_p[0], p.Jp[1] * w_p[1], p.Jp[2] * w_p[2])
    h_p = sub(sub(scale(-1.0, cross(w_p, Jp_wp)), scale(m_y, mtv(C_lp, y_l))), scale(m_z, mtv(C_lp, z_l)))
    f_c = sub(
        sub(
            sub(add(F_aero, G_c), scale(p.m_ci, cross(w_c, V_c))),
            cross(w_c, (M_a[0] * Va_c[0], M_a[1] * Va_c[1], M_a[2] * Va_c[2])),
        ),
        (
            M_a[0] * (w_c[1] * W_c[2] - w_c[2] * W_c[1]),
            M_a[1] * (w_c[2] * W_c[0] - w_c[0] * W_c[2]),
            M_a[2] * (w_c[0] * W_c[1] - w_c[1] * W_c[0]),
        ),
    )
    Jc = mat(p.Jc)
    h_c = add(add(sub(M_aero, cross(w_c, mv(Jc, w_c))), scale(m_y, mv(C_cl, y_l))), scale(m_z, mv(C_cl, z_l)))
    if p.munk != 0.0:
        h_c = sub(h_c, cross(Va_c, (M_a[0] * Va_c[0], M_a[1] * Va_c[1], M_a[2] * Va_c[2])))
    f_con = add(
        sub(scale(-1.0, cross(w_p, V_p)), cross(w_p, cross(w_p, r_p))),
        mv(C_pc, add(cross(w_c, V_c), cross(w_c, cross(w_c, r_c)))),
    )
    f_roll = dth_r * dps_r - dot(n_l, cross(dw_l, mv(C_lp, w_p)))

    # Accelerations with λ = 0.
    Jp_inv = vec(p.Jp_inv)
    Mc_inv = vec(p.Mc_inv)
    Jc_inv = mat(p.Jc_inv)
    aVp = scale(1.0 / p.m_p, f_p)
    awp = (Jp_inv[0] * h_p[0], Jp_inv[1] * h_p[1], Jp_inv[2] * h_p[2])
    aVc = (Mc_inv[0] * f_c[0], Mc_inv[1] * f_c[1], Mc_inv[2] * f_c[2])
    awc = mv(Jc_inv, h_c)

    # Schur complement G λ = r over λ = (Fc, m_x).
    g_a = sub(sub(aVp, cross(r_p, awp)), mv(C_pc, sub(aVc, cross(r_c, awc))))
    g_b = dot(nx_c, awc) - dot(nx_p, awp)
    G_F = madd(mm(C_pc, mat(p.Kc)), mm(mat(p.Kp), C_pc))
    Jp_nx = (Jp_inv[0] * nx_p[0], Jp_inv[1] * nx_p[1], Jp_inv[2] * nx_p[2])
    Jc_nx = mv(Jc_inv, nx_c)
    G_ax = add(cross(r_p, Jp_nx), mv(C_pc, cross(r_c, Jc_nx)))
    G_bF = scale(-1.0, add(mv(C_cp, cross(r_p, Jp_nx)), cross(r_c, Jc_nx)))
    G_bx = dot(nx_p, Jp_nx) + dot(nx_c, Jc_nx)
    G = np.empty((4, 4))
    r4 = np.empty(4)
    for i in range(3):
        for j in range(3):
            G[i, j] = G_F[i][j]
        G[i, 3] = G_ax[i]
        G[3, i] = G_bF[i]
        r4[i] = f_con[i] - g_a[i]
    G[3, 3] = G_bx
    r4[3] = f_roll - g_b
    lam = _solve4(G, r4)
    Fc = (lam[0], lam[1], lam[2])
    m_x = lam[3]

    Fc_p = mv(C_pc, Fc)
    Vp_dot = sub(aVp, scale(1.0 / p.m_p, Fc_p))
    tq_p = add(cross(r_p, Fc_p), scale(m_x, nx_p))
    wp_dot = (awp[0] - Jp_inv[0] * tq_p[0], awp[1] - Jp_inv[1] * tq_p[1], awp[2] - Jp_inv[2] * tq_p[2])
    Vc_dot = (aVc[0] + Mc_inv[0] * Fc[0], aVc[1] + Mc_inv[1] * Fc[1], aVc[2] + Mc_inv[2] * Fc[2])
    wc_dot = add(awc, mv(Jc_inv, add(cross(r_c, Fc), scale(m_x, nx_c))))

    # Relative-angle accelerations (docs/model.md §4.4).
    dw_dot = add(sub(mtv(C_cl, wc_dot), mv(C_lp, wp_dot)), cross(dw_l, mv(C_lp, w_p)))
    th_r_dd = spr * dw_dot[0] + cpr * dw_dot[1]
    ps_r_dd = dw_dot[2]

    # Kinematics (docs/model.md §1.3, §2.1).
    pos_dot = mtv(C_pn, V_p)
    tt = st / ct
    xdot[0], xdot[1], xdot[2] = pos_dot[0], pos_dot[1], pos_dot[2]
    xdot[3] = w_p[0] + sf * tt * w_p[1] + cf * tt * w_p[2]
    xdot[4] = cf * w_p[1] - sf * w_p[2]
    xdot[5] = (sf * w_p[1] + cf * w_p[2]) / ct
    xdot[6], xdot[7] = dth_r, dps_r
    xdot[8], xdot[9], xdot[10] = Vp_dot[0], Vp_dot[1], Vp_dot[2]
    xdot[11], xdot[12], xdot[13] = wp_dot[0], wp_dot[1], wp_dot[2]
    xdot[14], xdot[15] = th_r_dd, ps_r_dd

    for i in range(3):
        X[i] = Vp_dot[i]
        X[3 + i] = wp_dot[i]
        X[6 + i] = Vc_dot[i]
        X[9 + i] = wc_dot[i]
        X[12 + i] = Fc[i]
        aux[i] = V_c[i]
        aux[3 + i] = w_c[i]
    X[15], X[16] = m_x, m_z
    aux[6], aux[7], aux[8] = alpha, beta, V
    # Line tension: the joint force on the canopy along the line axis z_l (Oc → Om).
    aux[9] = dot((C_cl[0][2], C_cl[1][2], C_cl[2][2]), Fc)


# ---- public, validated entry points ----------------------------------------------------------------


def check_inputs(
    x: object, u: object, wind_ned: object, params: Params
) -> tuple[np.ndarray, tuple, np.ndarray]:
    """Validate a state, controls and wind; raise ``ValueError`` naming the bad field."""
    xa = np.asarray(x, dtype=float)
    if xa.shape != (N_STATE,):
        raise ValueError(f"x: expected 16 states (docs/model.md §2.1), got shape {xa.shape}")
    bad = np.flatnonzero(~np.isfinite(xa))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"x[{i}] ({STATE_NAMES[i]}) is {xa[i]!r}: states must be finite")
    if abs(math.cos(xa[4])) < 1e-6:
        raise ValueError(f"x[4] (theta_rad) = {xa[4]!r}: Euler pitch at ±90° is singular")
    ua = np.asarray(u, dtype=float)
    if ua.shape != (3,):
        raise ValueError(f"u: expected (delta_a, delta_s, thrust_N), got shape {ua.shape}")
    for i, name in enumerate(CONTROL_NAMES):
        if not math.isfinite(ua[i]):
            raise ValueError(f"u[{i}] ({name}) is {ua[i]!r}: controls must be finite")
    d_a, d_s, thrust = (float(v) for v in ua)
    if not -1.0 <= d_a <= 1.0:
        raise ValueError(f"u[0] (delta_a) = {d_a!r} is outside [-1, 1]")
    if not 0.0 <= d_s <= 1.0 or d_s + abs(d_a) > 1.0 + 1e-12:
        raise ValueError(f"u[1] (delta_s) = {d_s!r}: need 0 <= delta_s and delta_s + |delta_a| <= 1")
    if not 0.0 <= thrust <= params.thrust_max * (1 + 1e-12):
        raise ValueError(f"u[2] (thrust_N) = {thrust!r} is outside [0, {params.thrust_max:.1f}] N")
    wa = np.asarray(wind_ned, dtype=float)
    if wa.shape != (3,) or not np.all(np.isfinite(wa)):
        raise ValueError(f"wind_ned: expected 3 finite NED components (m/s), got {wind_ned!r}")
    return xa, (d_a, d_s, thrust), wa


def brakes(delta_a: float, delta_s: float) -> tuple[float, float]:
    """(δL, δR) from (δa, δs): δR = δs + max(δa, 0), δL = δs + max(−δa, 0) (docs/model.md §3.5)."""
    return delta_s + max(-delta_a, 0.0), delta_s + max(delta_a, 0.0)


def cached_constants(params: Params) -> np.ndarray:
    """constants(params), computed once per Params object and kept on it (Params is frozen, so
    the record can never go stale; the same idiom as its cached_property fields)."""
    cs = params.__dict__.get("_constants_record")
    if cs is None:
        cs = params.__dict__["_constants_record"] = constants(params)
    return cs


def evaluate(
    x: Sequence[float] | np.ndarray,
    u: Sequence[float],
    wind_ned: Sequence[float] | np.ndarray,
    params: Params,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xdot (16), X (17), aux) for one state: X is docs/model.md §4's unknown vector, aux the canopy
    quantities named by AUX_NAMES."""
    xa, (d_a, d_s, thrust), wa = check_inputs(x, u, wind_ned, params)
    d_left, d_right = brakes(d_a, d_s)
    xdot, X, aux = np.empty(N_STATE), np.empty(N_UNKNOWN), np.empty(N_AUX)
    rhs(xa, d_left, d_right, thrust, wa[0], wa[1], wa[2], cached_constants(params), xdot, X, aux)
    return xdot, X, aux


def derivatives(
    t: float,
    x: Sequence[float] | np.ndarray,
    u: Sequence[float],
    wind_ned: Sequence[float] | np.ndarray,
    params: Params,
) -> np.ndarray:
    """ẋ of the 16-state model (docs/model.md §2.1). The model is autonomous: t is accepted for the
    ``f(t, x, u, p)`` contract. Raises ``ValueError`` for non-finite or out-of-range inputs."""
    if not math.isfinite(t):
        raise ValueError(f"t is {t!r}: time must be finite")
    return evaluate(x, u, wind_ned, params)[0]


def _body_to_ned(phi, theta, psi, u, v, w, cos, sin):
    """C_pnᵀ [u, v, w] (docs/model.md §1.3), with the trig functions of the caller's number type."""
    cf, sf, ct, st, cp, sp = cos(phi), sin(phi), cos(theta), sin(theta), cos(psi), sin(psi)
    return (
        ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w,
        ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w,
        -st * u + sf * ct * v + cf * ct * w,
    )


def velocity_ned(states: np.ndarray) -> np.ndarray:
    """Payload velocity over ground in NED (m/s) for states (..., 16): C_pnᵀ V_p."""
    s = np.asarray(states, dtype=float)
    n, e, d = _body_to_ned(s[..., 3], s[..., 4], s[..., 5], s[..., 8], s[..., 9], s[..., 10], np.cos, np.sin)
    return np.stack([n, e, d], axis=-1)


def velocity_ned_of(x: Sequence[float]) -> tuple[float, float, float]:
    """:func:`velocity_ned` for one state, in plain floats (cheap in a per-tick loop)."""
    return _body_to_ned(x[3], x[4], x[5], x[8], x[9], x[10], math.cos, math.sin)


def canopy_outputs(
    x: Sequence[float] | np.ndarray,
    u: Sequence[float],
    wind_ned: Sequence[float] | np.ndarray,
    params: Params,
) -> dict[str, float | np.ndarray]:
    """Canopy quantities for logging: V_c, ω_c (canopy axes), α, β, airspeed, joint force F_c
    (c-axes, on the canopy), m_x, m_z, line tension, and whether the lines are slack."""
    _, X, aux = evaluate(x, u, wind_ned, params)
    return {
        "V_c_m_s": aux[0:3].copy(),
        "omega_c_rad_s": aux[3:6].copy(),
        "alpha_rad": float(aux[6]),
        "beta_rad": float(aux[7]),
        "airspeed_m_s": float(aux[8]),
        "joint_force_c_N": X[12:15].copy(),
        "m_x_N_m": float(X[15]),
        "m_z_N_m": float(X[16]),
        "line_tension_N": float(aux[9]),
        "lines_slack": bool(aux[9] <= 0.0),
    }
