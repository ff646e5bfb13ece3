"""The compiled flight computer: :class:`~ppf.autopilot.flight.FlightComputer`'s control step
in numba, behind the same interface.

Owns :class:`CompiledFlightComputer` and the compiled step (:func:`step_kernel`) it runs: the
whole of ``FlightComputer.step`` — GPS freshness, the lateral measurement and crab, the wind
estimate, both channels (LESO, sliding mode or LADRC, rate limit, input lag), the prefilter,
guidance on a line/arc path, the startup delay, mission progress, "mission complete: holding",
the GPS and altitude-floor failsafes — on flat arrays. :mod:`.flight` stays the readable
reference: this file follows it line for line, in the same floating-point order, and
``tests/test_compiled.py`` holds the two to 1e-9 in every output over whole flights. Set
``PPF_FLIGHT_COMPUTER=reference`` (or ``--reference-fc`` on ``ppf autopilot``/``ppf experiment``)
to fly the reference instead (:func:`make_flight_computer`).

Only the per-tick step is compiled. Everything else a flight computer does is rare (a mission
uploaded, a mode commanded, a parameter set, a reboot) and is done by the reference itself:
the compiled computer keeps a reference :class:`FlightComputer` beside its arrays, copies the
arrays into it (:meth:`CompiledFlightComputer._pull`), calls the reference method, and copies
the result back (:meth:`CompiledFlightComputer._push`). So there is one implementation of
every rule but the step, and the step's is checked against it.

Layout. The configuration is a float vector (``C_*`` indices, each channel's block at
``C_LAT``/``C_LON`` + ``K_*``); the state is a float vector (``S_*``; channels at ``S_LAT``/
``S_LON`` + ``H_*``; the mission's and the own loiter's guidance at ``S_GM``/``S_GO`` + ``G_*``);
a path is an (n, 8) array, one row per segment (:func:`pack_path`). Absent values (``None`` in the
reference) are a flag beside the value. Events are codes (:mod:`.events`) in a buffer of
(t_s, code, argument) rows, read as text when asked for.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np
from numba import float64, int64, njit, types

from ppf.missions.geo import Home
from ppf.missions.geometry import Arc, Line, Path
from ppf.missions.model import MissionItem
from ppf.protocol.modes import Mode

from . import events as ev
from .channel import Channel
from .config import FlightConfig
from .control import SlidingMode
from .flight import Command, FlightComputer, Measurement
from .guidance import Guidance, GuidanceOutput

__all__ = ["CompiledFlightComputer", "make_flight_computer", "pack_config", "pack_path", "step_kernel"]

TWO_PI = 2.0 * math.pi
MODES = (Mode.IDLE, Mode.AUTO, Mode.HOLD, Mode.RTL)
_MODE_CODE = {mode: i for i, mode in enumerate(MODES)}
IDLE, AUTO, HOLD = 0, 1, 2
EVENT_CAPACITY = 64  # events between two reads; more are counted, not kept (one tick says ≤ 5)
REACHED_CAPACITY = 64

# ---- configuration vector ------------------------------------------------------------------------
(C_DT, C_STARTUP, C_COURSE_FEEDBACK, C_CRAB_COMP, C_CRAB_WIND, C_CRAB_ALPHA, C_AIRSPEED, C_WIND_FILTER,
 C_CRAB_RATE_COMP, C_CRAB_RATE_FILTER, C_KE, C_UNIT, C_TMAX, C_PF_W2, C_PF_C, C_PF_RATE, C_PF_N, C_PF_H,
 C_HOLD_R, C_FS_GPS_TIMEOUT, C_FS_LEVEL, C_FS_FLOOR, C_FS_HYST, C_LAT) = range(24)  # fmt: skip
# One channel's block: LESO, limits, lag, the law (SMC or LADRC).
(K_OMEGA_O, K_B0, K_L1, K_L2, K_L3, K_BETA2, K_DU_MAX, K_LAG_ALPHA, K_U_MIN, K_U_MAX, K_SMC, K_C0, K_K1,
 K_K2, K_KS, K_PAPER, K_BL, K_BL_E1, K_KP, K_KD, K_SIZE) = range(21)  # fmt: skip
C_LON = C_LAT + K_SIZE
C_SIZE = C_LON + K_SIZE

# ---- state vector ---------------------------------------------------------------------------------
# One channel: observer, applied/effective input, last error and raw law output, the law's state.
(H_Z1, H_Z2, H_Z3, H_INNOVATION, H_TICKS, H_U_APPLIED, H_U_EFFECTIVE, H_E1, H_U_RAW, H_STARTED,
 H_INTEGRAL, H_SIGMA, H_SIZE) = range(13)  # fmt: skip
# One guidance: its path's segment count, the segment flown, finished, progress (and whether set).
G_NSEG, G_SEGMENT, G_FINISHED, G_PROGRESS, G_HAS_PROGRESS, G_SIZE = range(6)
# The last guidance output (GuidanceOutput's fields, in order).
(L_SEGMENT, L_ALONG, L_CROSS, L_PATH_COURSE, L_COURSE_CMD, L_COURSE_RATE, L_ALT_REF, L_SWITCHED,
 L_FINISHED, L_SIZE) = range(10)  # fmt: skip
(S_MODE, S_HAS_T0, S_T0, S_CONTROL_STARTED, S_HAS_XI, S_XI, S_CRAB, S_CRAB_RATE, S_WIND_N, S_WIND_E,
 S_HAS_GPS_TIME, S_GPS_TIME_MS, S_GPS_TICKS, S_ALT_REF, S_ALT_REF_DOT, S_ALT_REF_DDOT, S_HAS_ALT_TARGET,
 S_ALT_TARGET, S_CMD_LEFT, S_CMD_RIGHT, S_CMD_THRUST, S_FS_ACTIVE, S_MISSION_ITEM, S_MISSION_DONE,
 S_HAS_MISSION, S_HAS_OWN, S_FS_GPS_LOST, S_FS_BELOW, S_FS_HAS_FIX, S_FS_LAST_FIX_MS, S_FS_REANCHOR,
 S_PF_R, S_PF_RD, S_PF_RDD, S_N_EVENTS, S_N_REACHED, S_HAS_LAST, S_LAST) = range(38)  # fmt: skip
S_GM = S_LAST + L_SIZE  # the mission's guidance
S_GO = S_GM + G_SIZE  # HOLD's or RTL's own guidance
S_LAT = S_GO + G_SIZE
S_LON = S_LAT + H_SIZE
S_SIZE = S_LON + H_SIZE

# ---- paths ------------------------------------------------------------------------------------------
LINE, ARC = 0.0, 1.0
PATH_COLUMNS = (
    8  # kind, then a line's (n0, e0, n1, e1, alt0, alt1) or an arc's (cn, ce, R, b0, sweep, alt0, alt1)
)
OWN_PATH_ROWS = 2  # RTL: a line and a loiter


def pack_path(path: Path | None, rows: int = 0) -> np.ndarray:
    """A path as an (n, 8) array (at least ``rows`` rows: room for a path made in flight)."""
    segments = path.segments if path is not None else ()
    out = np.zeros((max(rows, len(segments), 1), PATH_COLUMNS))
    for i, seg in enumerate(segments):
        if isinstance(seg, Line):
            out[i] = (LINE, *seg.start_ne, *seg.end_ne, seg.start_alt_m, seg.end_alt_m, 0.0)
        else:
            out[i] = (ARC, *seg.center_ne, seg.radius_m, seg.start_bearing_rad, seg.sweep_rad,
                      seg.start_alt_m, seg.end_alt_m)  # fmt: skip
    return out


def unpack_path(rows: np.ndarray, n: int) -> Path:
    """The inverse of :func:`pack_path` for the first ``n`` rows."""
    segments: list[Line | Arc] = []
    for r in rows[:n].tolist():
        if r[0] == LINE:
            segments.append(Line((r[1], r[2]), (r[3], r[4]), r[5], r[6]))
        else:
            segments.append(Arc((r[1], r[2]), r[3], r[4], r[5], r[6], r[7]))
    return Path(tuple(segments))


def _pack_channel(out: np.ndarray, base: int, ch: Channel) -> None:
    """One channel's constants, read from a reference channel (so they are its numbers exactly)."""
    law = ch.law
    smc = isinstance(law, SlidingMode)
    g = law.g
    out[base : base + K_SIZE] = (
        ch.leso.omega_o, ch.leso.b0, ch.leso.l1, ch.leso.l2, ch.leso.l3, ch.leso.beta2, ch.du_max,
        ch.lag_alpha, ch.u_min, ch.u_max, float(smc),
        g.c0 if smc else 0.0, g.k1 if smc else 0.0, g.k2 if smc else 0.0, g.ks if smc else 0.0,
        float(smc and g.law == "paper"), g.boundary_layer if smc else 0.0,
        g.boundary_layer_e1 if smc else 0.0, 0.0 if smc else g.kp, 0.0 if smc else g.kd,
    )  # fmt: skip


def pack_config(fc: FlightComputer) -> np.ndarray:
    """The configuration vector of a reference flight computer (its config and channels)."""
    c = fc.config
    out = np.zeros(C_SIZE)
    pf = fc.prefilter
    pf_n = max(1, math.ceil(c.dt_s / pf.max_substep_s - 1e-9))
    crab_alpha = 1.0 if c.crab_filter_s <= 0 else min(1.0, c.dt_s / c.crab_filter_s)
    out[:C_LAT] = (
        c.dt_s, c.startup_delay_s, float(c.lateral_feedback == "course"), float(c.crab_compensation),
        float(c.crab_source == "wind"), crab_alpha, c.airspeed_m_s, c.wind_filter_s,
        float(c.crab_rate_compensation), c.crab_rate_filter_s, c.k_e_m, c.thrust_unit_N, c.thrust_max_N,
        pf.omega**2, 2.0 * pf.zeta * pf.omega, pf.rate_max, pf_n, c.dt_s / pf_n, c.hold_radius_m,
        c.fs_gps_timeout_s, c.fs_level_thrust_N, c.fs_alt_floor_m, c.fs_alt_hysteresis_m,
    )  # fmt: skip
    _pack_channel(out, C_LAT, fc.lateral)
    _pack_channel(out, C_LON, fc.longitudinal)
    return out


# ---- the compiled step -------------------------------------------------------------------------------
# Each function mirrors the reference method named in its docstring.


@njit(cache=True)
def _wrap_pi(a):
    """geometry.wrap_pi"""
    w = np.fmod(a + math.pi, TWO_PI)  # C fmod, as math.fmod (which numba lacks)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


@njit(cache=True)
def _norm(x, y):
    """geometry.norm"""
    return math.sqrt(x * x + y * y)


@njit(cache=True)
def _sign(x, boundary_layer):
    """control.smc.sign"""
    if boundary_layer > 0.0:
        return max(-1.0, min(1.0, x / boundary_layer))
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True)
def _length(path, i):
    """Line.length_m / Arc.length_m"""
    if path[i, 0] == LINE:
        return _norm(path[i, 3] - path[i, 1], path[i, 4] - path[i, 2])
    return abs(path[i, 5]) * path[i, 3]


@njit(cache=True)
def project_segment(path, i, north_m, east_m, progress_m, has_progress):
    """Line.project / Arc.project: (along, cross, course, alt)."""
    r = path[i]
    if r[0] == LINE:
        L = _norm(r[3] - r[1], r[4] - r[2])
        un, ue = (r[3] - r[1]) / L, (r[4] - r[2]) / L
        dn, de = north_m - r[1], east_m - r[2]
        along = dn * un + de * ue
        cross = dn * ue - de * un
        frac = min(1.0, max(0.0, along / L))
        return along, cross, math.atan2(ue, un), r[5] + frac * (r[6] - r[5])
    radius, start_bearing, sweep = r[3], r[4], r[5]
    dn, de = north_m - r[1], east_m - r[2]
    dist = _norm(dn, de)
    bearing = math.atan2(de, dn)
    sign = 1.0 if sweep > 0 else -1.0
    turned = (sign * (bearing - start_bearing)) % TWO_PI
    along = turned * radius
    if has_progress:
        circumference = TWO_PI * radius
        along += circumference * round((progress_m - along) / circumference)
    cross = (dist - radius) * sign
    course = bearing + sign * math.pi / 2
    if math.isfinite(sweep):
        frac = min(1.0, max(0.0, along / (abs(sweep) * radius)))
        alt = r[6] + frac * (r[7] - r[6])
    else:
        alt = r[7]
    return along, cross, _wrap_pi(course), alt


@njit(cache=True)
def _guidance(path, s, gb, k_e_m, north_m, east_m, vn, ve):
    """Guidance.step, its output written to the state's last-guidance block."""
    n_seg = int(s[gb + G_NSEG])
    seg = int(s[gb + G_SEGMENT])
    along, cross, course_r, alt = project_segment(
        path, seg, north_m, east_m, s[gb + G_PROGRESS], s[gb + G_HAS_PROGRESS] > 0
    )
    switched = False
    while s[gb + G_FINISHED] == 0.0 and along >= _length(path, seg):
        if seg + 1 >= n_seg:
            s[gb + G_FINISHED] = 1.0
            break
        seg += 1
        switched = True
        along, cross, course_r, alt = project_segment(path, seg, north_m, east_m, 0.0, False)
    s[gb + G_SEGMENT] = seg
    s[gb + G_PROGRESS] = along
    s[gb + G_HAS_PROGRESS] = 1.0
    speed = _norm(vn, ve)
    course = math.atan2(ve, vn) if speed > 0.5 else course_r
    rel = _wrap_pi(course - course_r)
    path_rate = 0.0
    if path[seg, 0] == ARC:
        sign = 1.0 if path[seg, 5] > 0 else -1.0
        dist = max(path[seg, 3] + sign * cross, 1.0)
        path_rate = sign * speed * math.cos(rel) / dist
    ratio = cross / k_e_m
    cross_rate = -speed * math.sin(rel)
    atan_rate = (cross_rate / k_e_m) / (1.0 + ratio * ratio)
    o = S_LAST
    s[S_HAS_LAST] = 1.0
    s[o + L_SEGMENT], s[o + L_ALONG], s[o + L_CROSS], s[o + L_PATH_COURSE] = seg, along, cross, course_r
    s[o + L_COURSE_CMD] = _wrap_pi(course_r + math.atan(ratio))
    s[o + L_COURSE_RATE] = path_rate + atan_rate
    s[o + L_ALT_REF] = alt
    s[o + L_SWITCHED] = 1.0 if switched else 0.0
    s[o + L_FINISHED] = s[gb + G_FINISHED]


@njit(cache=True)
def _leso_step(c, cb, s, sb, y, u_applied, fresh, dt):
    """Leso.step"""
    b0 = c[cb + K_B0]
    z1 = s[sb + H_Z1] + dt * s[sb + H_Z2] + 0.5 * dt * dt * (b0 * u_applied + s[sb + H_Z3])
    z2 = s[sb + H_Z2] + dt * (b0 * u_applied + s[sb + H_Z3])
    s[sb + H_TICKS] += 1.0
    if not fresh:
        s[sb + H_Z1], s[sb + H_Z2] = z1, z2
        return
    n = s[sb + H_TICKS]
    s[sb + H_TICKS] = 0.0
    if n == 1.0:
        l1, l2, l3 = c[cb + K_L1], c[cb + K_L2], c[cb + K_L3]
    else:  # Leso.gains(n)
        T = n * dt
        beta = math.exp(-c[cb + K_OMEGA_O] * T)
        l1 = 1.0 - math.pow(beta, 3.0)
        l2 = 1.5 * math.pow(1.0 - beta, 2.0) * (1.0 + beta) / T
        l3 = math.pow(1.0 - beta, 3.0) / (T * T)
    r = y - z1
    s[sb + H_INNOVATION] = r
    s[sb + H_Z1] = z1 + l1 * r
    s[sb + H_Z2] = z2 + l2 * r
    s[sb + H_Z3] = s[sb + H_Z3] + l3 * r


@njit(cache=True)
def _observe(c, cb, s, sb, y, fresh, dt):
    """Channel.observe"""
    if s[sb + H_STARTED] == 0.0:
        if not fresh:
            return
        s[sb + H_Z1], s[sb + H_Z2], s[sb + H_Z3], s[sb + H_INNOVATION], s[sb + H_TICKS] = (
            y,
            0.0,
            0.0,
            0.0,
            0.0,
        )
        s[sb + H_STARTED] = 1.0
    else:
        s[sb + H_U_EFFECTIVE] += c[cb + K_LAG_ALPHA] * (s[sb + H_U_APPLIED] - s[sb + H_U_EFFECTIVE])
        _leso_step(c, cb, s, sb, y, s[sb + H_U_EFFECTIVE], fresh, dt)


@njit(cache=True)
def _smc_law(c, cb, s, sb, e1, eps2, z3, eps1, xi_dd_ref, integral, s_e1):
    """SlidingMode._law"""
    c0 = c[cb + K_C0]
    sigma = c0 * e1 + eps2 + integral
    s[sb + H_SIGMA] = sigma
    v = (
        -c0 * eps2
        - c[cb + K_K1] * sigma
        - c[cb + K_K2] * _sign(sigma, c[cb + K_BL])
        - c[cb + K_KS] * s_e1
        - z3
        + xi_dd_ref
    )
    if c[cb + K_PAPER] > 0.0:
        v -= c[cb + K_BETA2] * eps1
    return v / c[cb + K_B0]


@njit(cache=True)
def _control_channel(c, cb, s, sb, y, e1, ref_rate, ref_accel, dt):
    """Channel.control with SlidingMode.step or Ladrc.step"""
    eps2 = s[sb + H_Z2] - ref_rate
    s[sb + H_E1] = e1
    z3, eps1 = s[sb + H_Z3], y - s[sb + H_Z1]
    u_min, u_max = c[cb + K_U_MIN], c[cb + K_U_MAX]
    if c[cb + K_SMC] > 0.0:
        s_e1 = _sign(e1, c[cb + K_BL_E1])
        integral = s[sb + H_INTEGRAL]
        candidate = integral + c[cb + K_KS] * s_e1 * dt
        u_raw = _smc_law(c, cb, s, sb, e1, eps2, z3, eps1, ref_accel, candidate, s_e1)
        winding = (u_raw > u_max and candidate < integral) or (u_raw < u_min and candidate > integral)
        if winding:
            u_raw = _smc_law(c, cb, s, sb, e1, eps2, z3, eps1, ref_accel, integral, s_e1)
        else:
            s[sb + H_INTEGRAL] = candidate
    else:
        sigma = c[cb + K_KP] * e1 + c[cb + K_KD] * eps2
        s[sb + H_SIGMA] = sigma
        u_raw = (-sigma - z3 + ref_accel) / c[cb + K_B0]
    u = min(u_max, max(u_min, u_raw))
    s[sb + H_U_RAW] = u_raw
    du = c[cb + K_DU_MAX]
    u = min(s[sb + H_U_APPLIED] + du, max(s[sb + H_U_APPLIED] - du, u))
    s[sb + H_U_APPLIED] = u
    return u


@njit(cache=True)
def _idle(s, sb):
    """Channel.idle"""
    s[sb + H_U_APPLIED] = 0.0
    s[sb + H_E1] = 0.0
    s[sb + H_U_RAW] = 0.0


@njit(cache=True)
def _fresh_channel(s, sb, applied):
    """channels(config) anew, the applied and effective input at ``applied``."""
    s[sb : sb + H_SIZE] = 0.0
    s[sb + H_U_APPLIED] = applied
    s[sb + H_U_EFFECTIVE] = applied


@njit(cache=True)
def _event(s, events, t_s, code, arg):
    k = int(s[S_N_EVENTS])
    if k < events.shape[0]:
        events[k, 0], events[k, 1], events[k, 2] = t_s, code, arg
    s[S_N_EVENTS] = k + 1


@njit(cache=True)
def _position_fresh(s, t_s, age_s):
    """FlightComputer._position_fresh"""
    s[S_GPS_TICKS] += 1.0
    if not math.isfinite(age_s):
        return True
    sampled_ms = float(round((t_s - age_s) * 1000.0))
    if s[S_HAS_GPS_TIME] > 0.0 and sampled_ms == s[S_GPS_TIME_MS]:
        return False
    s[S_GPS_TIME_MS] = sampled_ms
    s[S_HAS_GPS_TIME] = 1.0
    return True


@njit(cache=True)
def _lateral_measurement(c, s, vn, ve, yaw, fresh):
    """FlightComputer._lateral_measurement"""
    course = math.atan2(ve, vn)
    if c[C_COURSE_FEEDBACK] > 0.0:
        raw = course
    elif not fresh:
        raw = yaw
    else:
        raw = yaw
        previous = s[S_CRAB]
        s[S_CRAB] += c[C_CRAB_ALPHA] * (_wrap_pi(course - yaw) - s[S_CRAB])
        if s[S_HAS_XI] > 0.0:
            interval_s = max(1.0, s[S_GPS_TICKS]) * c[C_DT]
            beta = min(1.0, interval_s / c[C_CRAB_RATE_FILTER])
            rate = _wrap_pi(s[S_CRAB] - previous) / interval_s
            s[S_CRAB_RATE] += beta * (rate - s[S_CRAB_RATE])
    if s[S_HAS_XI] == 0.0:
        s[S_XI] = raw
        s[S_HAS_XI] = 1.0
    else:
        s[S_XI] += _wrap_pi(raw - s[S_XI])
    return s[S_XI]


@njit(cache=True)
def _estimate_wind(c, s, vn, ve, yaw):
    """FlightComputer._estimate_wind"""
    va = c[C_AIRSPEED]
    interval_s = s[S_GPS_TICKS] * c[C_DT]
    s[S_GPS_TICKS] = 0.0
    a = min(1.0, interval_s / c[C_WIND_FILTER])
    wn, we = s[S_WIND_N], s[S_WIND_E]
    s[S_WIND_N] = wn + a * (vn - va * math.cos(yaw) - wn)
    s[S_WIND_E] = we + a * (ve - va * math.sin(yaw) - we)


@njit(cache=True)
def _wind_crab(c, s):
    """FlightComputer._wind_crab, for the last guidance output."""
    chi = s[S_LAST + L_COURSE_CMD]
    wn, we = s[S_WIND_N], s[S_WIND_E]
    va = c[C_AIRSPEED]
    w_right = -wn * math.sin(chi) + we * math.cos(chi)
    w_along = wn * math.cos(chi) + we * math.sin(chi)
    crab = math.asin(max(-0.9, min(0.9, w_right / va)))
    return crab, -w_along * s[S_LAST + L_COURSE_RATE] / (va * math.cos(crab))


@njit(cache=True)
def _hold_here(c, s, own, pn, pe, pd, vn, ve):
    """FlightComputer.set_mode(HOLD): hold_path through the position, as the own guidance."""
    alt = s[S_ALT_TARGET] if s[S_HAS_ALT_TARGET] > 0.0 else -pd
    course = math.atan2(ve, vn)
    r = c[C_HOLD_R]
    cn, ce = pn + r * math.cos(course + math.pi / 2), pe + r * math.sin(course + math.pi / 2)
    own[0, 0], own[0, 1], own[0, 2], own[0, 3] = ARC, cn, ce, r
    own[0, 4], own[0, 5], own[0, 6], own[0, 7] = math.atan2(pe - ce, pn - cn), math.inf, alt, alt
    own[1:] = 0.0
    s[S_GO + G_NSEG], s[S_GO + G_SEGMENT], s[S_GO + G_FINISHED], s[S_GO + G_HAS_PROGRESS] = 1.0, 0.0, 0.0, 0.0
    s[S_HAS_OWN] = 1.0
    s[S_MODE] = HOLD


@njit(cache=True)
def _control(c, s, mission, own, events, t_s, pn, pe, pd, vn, ve, yaw, age_s, finite):
    """FlightComputer._control: (δL, δR, T_N)."""
    if not finite:
        _event(s, events, t_s, ev.NOT_FINITE, 0)
        return 0.0, 0.0, 0.0
    if s[S_HAS_T0] == 0.0:
        s[S_T0], s[S_HAS_T0] = t_s, 1.0
    dt = c[C_DT]
    fresh = _position_fresh(s, t_s, age_s)
    xi_lat = _lateral_measurement(c, s, vn, ve, yaw, fresh)
    if fresh:
        _estimate_wind(c, s, vn, ve, yaw)
    _observe(c, C_LAT, s, S_LAT, xi_lat, True, dt)
    _observe(c, C_LON, s, S_LON, -pd, fresh, dt)
    h = -pd if fresh else s[S_LON + H_Z1]

    mode = int(s[S_MODE])
    active = mode != IDLE and t_s - s[S_T0] >= c[C_STARTUP] - 1e-9
    if not active:
        _idle(s, S_LAT)
        _idle(s, S_LON)
        return 0.0, 0.0, 0.0
    if (mode == AUTO and s[S_HAS_MISSION] == 0.0) or (mode != AUTO and s[S_HAS_OWN] == 0.0):
        _event(s, events, t_s, ev.NO_MISSION, 0)
        s[S_MODE] = IDLE
        _idle(s, S_LAT)
        _idle(s, S_LON)
        return 0.0, 0.0, 0.0
    n, e = pn, pe
    if 0.0 < age_s < math.inf:
        n, e = n + vn * age_s, e + ve * age_s
    if mode == AUTO:
        _guidance(mission, s, S_GM, c[C_KE], n, e, vn, ve)
    else:
        _guidance(own, s, S_GO, c[C_KE], n, e, vn, ve)
    g = S_LAST
    if s[g + L_SWITCHED] > 0.0:
        _event(s, events, t_s, ev.SEGMENT_STARTED, s[g + L_SEGMENT])
    if s[g + L_FINISHED] > 0.0 and mode == AUTO:
        _event(s, events, t_s, ev.MISSION_COMPLETE, 0)
        _hold_here(c, s, own, pn, pe, pd, vn, ve)
    if s[S_CONTROL_STARTED] == 0.0:
        rate_max = c[C_PF_RATE]
        s[S_PF_R] = h
        s[S_PF_RD] = max(-rate_max, min(rate_max, s[S_LON + H_Z2]))
        s[S_PF_RDD] = 0.0
        s[S_CONTROL_STARTED] = 1.0
        _event(s, events, t_s, ev.CONTROL_ACTIVE, 0)
    s[S_ALT_TARGET], s[S_HAS_ALT_TARGET] = s[g + L_ALT_REF], 1.0

    course_cmd = s[g + L_COURSE_CMD]
    rate_cmd = s[g + L_COURSE_RATE]
    if c[C_COURSE_FEEDBACK] == 0.0 and c[C_CRAB_COMP] > 0.0:
        if c[C_CRAB_WIND] > 0.0:
            crab, crab_rate = _wind_crab(c, s)
        else:
            crab, crab_rate = s[S_CRAB], s[S_CRAB_RATE]
        course_cmd -= crab
        if c[C_CRAB_RATE_COMP] > 0.0:
            rate_cmd -= crab_rate
    e1_lat = _wrap_pi(xi_lat - course_cmd)
    delta_a = _control_channel(c, C_LAT, s, S_LAT, xi_lat, e1_lat, rate_cmd, 0.0, dt)

    # Prefilter.step
    target = s[g + L_ALT_REF]
    w2, damping, rate_max, h_sub = c[C_PF_W2], c[C_PF_C], c[C_PF_RATE], c[C_PF_H]
    for _ in range(int(c[C_PF_N])):
        acc = w2 * (target - s[S_PF_R]) - damping * s[S_PF_RD]
        rd = s[S_PF_RD] + h_sub * acc
        rd_limited = max(-rate_max, min(rate_max, rd))
        s[S_PF_RDD] = acc if rd == rd_limited else 0.0
        s[S_PF_RD] = rd_limited
        s[S_PF_R] += h_sub * s[S_PF_RD]
    s[S_ALT_REF], s[S_ALT_REF_DOT], s[S_ALT_REF_DDOT] = s[S_PF_R], s[S_PF_RD], s[S_PF_RDD]
    u_thrust = _control_channel(c, C_LON, s, S_LON, h, h - s[S_PF_R], s[S_PF_RD], s[S_PF_RDD], dt)
    return max(-delta_a, 0.0), max(delta_a, 0.0), u_thrust * c[C_UNIT]


@njit(cache=True)
def _progress(s, owners, reached):
    """FlightComputer._progress"""
    if s[S_HAS_LAST] == 0.0 or owners.shape[0] == 0:
        return
    item = owners[min(int(s[S_LAST + L_SEGMENT]), owners.shape[0] - 1)]
    if item > s[S_MISSION_ITEM] and s[S_MODE] == AUTO:
        for k in range(int(s[S_MISSION_ITEM]), item):
            _reach(s, reached, k)
        s[S_MISSION_ITEM] = item
    if s[S_LAST + L_FINISHED] > 0.0 and s[S_MISSION_DONE] == 0.0:
        s[S_MISSION_DONE] = 1.0
        _reach(s, reached, owners[owners.shape[0] - 1])


@njit(cache=True)
def _reach(s, reached, item):
    k = int(s[S_N_REACHED])
    if k < reached.shape[0]:
        reached[k] = item
    s[S_N_REACHED] = k + 1


@njit(cache=True)
def _gps_ok(c, s, events, t_ms, fix_type, age_ms, finite):
    """Failsafes.gps_ok"""
    if s[S_FS_REANCHOR] > 0.0:
        s[S_FS_REANCHOR] = 0.0
        if s[S_FS_HAS_FIX] > 0.0:
            s[S_FS_LAST_FIX_MS] = t_ms
    timeout_ms = 1000.0 * c[C_FS_GPS_TIMEOUT]
    if fix_type >= 3 and age_ms <= timeout_ms and finite:
        s[S_FS_LAST_FIX_MS], s[S_FS_HAS_FIX] = t_ms, 1.0
        if s[S_FS_GPS_LOST] > 0.0:
            s[S_FS_GPS_LOST] = 0.0
            _event(s, events, math.nan, ev.GPS_BACK, 0)
        return True
    if s[S_FS_HAS_FIX] == 0.0:
        return True
    if s[S_FS_GPS_LOST] == 0.0 and t_ms - s[S_FS_LAST_FIX_MS] > timeout_ms:
        s[S_FS_GPS_LOST] = 1.0
        _event(s, events, math.nan, ev.GPS_LOST, 0)
    return s[S_FS_GPS_LOST] == 0.0


@njit(cache=True)
def _below(c, s, events, height_m):
    """Failsafes.below"""
    floor = c[C_FS_FLOOR]
    if floor <= 0 or not math.isfinite(height_m):
        return False
    if s[S_FS_BELOW] == 0.0 and height_m < floor:
        s[S_FS_BELOW] = 1.0
        _event(s, events, math.nan, ev.BELOW_FLOOR, 0)
    elif s[S_FS_BELOW] > 0.0 and height_m > floor + c[C_FS_HYST]:
        s[S_FS_BELOW] = 0.0
        _event(s, events, math.nan, ev.ABOVE_FLOOR, 0)
    return s[S_FS_BELOW] > 0.0


# The step's one signature, compiled (or loaded from the on-disk cache) when this module is imported,
# so a first tick never waits for the compiler, and a caller's ints are taken as the floats they
# stand for: (config, state, mission path, owners, own path, events, reached, then the measurement:
# t_s, position NED, velocity NED, roll, pitch, yaw, GPS fix type, position age).
_F1, _F2, _I1 = float64[::1], float64[:, ::1], int64[::1]
STEP_SIGNATURE = types.UniTuple(float64, 3)(
    _F1, _F1, _F2, _I1, _F2, _F2, _I1, *[float64] * 10, int64, float64
)


@njit(STEP_SIGNATURE, cache=True)
def step_kernel(c, s, mission, owners, own, events, reached, t_s, pn, pe, pd, vn, ve, vd, roll, pitch, yaw,
                gps_fix, age_s):  # fmt: skip
    """FlightComputer.step: the command (δL, δR, T_N) for this tick, also left in the state."""
    finite = (
        math.isfinite(t_s) and math.isfinite(pn) and math.isfinite(pe) and math.isfinite(pd)
        and math.isfinite(vn) and math.isfinite(ve) and math.isfinite(vd)
        and math.isfinite(roll) and math.isfinite(pitch) and math.isfinite(yaw)
    )  # fmt: skip
    flying = s[S_CONTROL_STARTED] > 0.0 and s[S_MODE] != IDLE
    if not flying or not math.isfinite(t_s):
        left, right, thrust = _control(
            c, s, mission, own, events, t_s, pn, pe, pd, vn, ve, yaw, age_s, finite
        )
    else:
        t_ms = float(round(t_s * 1000.0))
        age_ms = float(round(age_s * 1000.0)) if math.isfinite(age_s) else math.inf
        if not _gps_ok(c, s, events, t_ms, gps_fix, age_ms, finite):
            left, right, thrust = 0.0, 0.0, min(c[C_TMAX], max(0.0, c[C_FS_LEVEL]))
            s[S_FS_ACTIVE] = 1.0
        else:
            if s[S_FS_ACTIVE] > 0.0:  # FlightComputer.restart_channels(self.command)
                _fresh_channel(s, S_LAT, s[S_CMD_RIGHT] - s[S_CMD_LEFT])
                _fresh_channel(s, S_LON, s[S_CMD_THRUST] / c[C_UNIT])
                s[S_HAS_XI] = 0.0
                s[S_FS_ACTIVE] = 0.0
            left, right, thrust = _control(
                c, s, mission, own, events, t_s, pn, pe, pd, vn, ve, yaw, age_s, finite
            )
        if c[C_FS_FLOOR] > 0 and _below(c, s, events, -pd):
            left, right, thrust = 0.0, 0.0, c[C_TMAX]
            s[S_FS_ACTIVE] = 1.0
    s[S_CMD_LEFT], s[S_CMD_RIGHT], s[S_CMD_THRUST] = left, right, thrust
    _progress(s, owners, reached)
    return left, right, thrust


# ---- the flight computer -------------------------------------------------------------------------------


class _Failsafes:
    """A view of the compiled failsafes' state (the reference's :class:`Failsafes` attributes)."""

    def __init__(self, s: np.ndarray) -> None:
        self._s = s

    @property
    def gps_lost(self) -> bool:
        return bool(self._s[S_FS_GPS_LOST])

    @property
    def below_floor(self) -> bool:
        return bool(self._s[S_FS_BELOW])


class CompiledFlightComputer:
    """:class:`FlightComputer`'s interface with the step compiled (see the module docstring)."""

    def __init__(self, config: FlightConfig | None = None, path: Path | None = None) -> None:
        self._ref = FlightComputer(config, path)
        self._s = np.zeros(S_SIZE)
        self._events = np.zeros((EVENT_CAPACITY, 3))
        self._reached = np.zeros(REACHED_CAPACITY, dtype=np.int64)
        self._push()

    # ---- copying between the reference and the arrays -------------------------------------------

    def _push(self) -> None:
        """The reference's state into the arrays (after the reference changed it)."""
        r, s = self._ref, self._s
        self._c = pack_config(r)
        self._mission = pack_path(r.guidance.path if r.guidance is not None else None)
        self._owners = np.asarray(r.owners, dtype=np.int64)
        own = r._own_guidance
        self._own = pack_path(own.path if own is not None else None, OWN_PATH_ROWS)
        s[:] = 0.0
        s[S_MODE] = _MODE_CODE[r.mode]
        s[S_HAS_T0], s[S_T0] = _optional(r.t0_s)
        s[S_CONTROL_STARTED] = r.control_started
        s[S_HAS_XI], s[S_XI] = _optional(r._xi_lat)
        s[S_CRAB], s[S_CRAB_RATE] = r._crab, r._crab_rate
        s[S_WIND_N], s[S_WIND_E] = r.wind_ne_m_s
        s[S_HAS_GPS_TIME], s[S_GPS_TIME_MS] = _optional(r._gps_time_ms)
        s[S_GPS_TICKS] = r._gps_ticks
        s[S_ALT_REF : S_ALT_REF_DDOT + 1] = r.alt_ref
        s[S_HAS_ALT_TARGET], s[S_ALT_TARGET] = _optional(r.alt_target_m)
        s[S_CMD_LEFT : S_CMD_THRUST + 1] = r.command
        s[S_FS_ACTIVE] = r._failsafe_active
        s[S_MISSION_ITEM], s[S_MISSION_DONE] = r.mission_item, r.mission_done
        s[S_HAS_MISSION], s[S_HAS_OWN] = r.guidance is not None, own is not None
        fs = r.failsafes
        s[S_FS_GPS_LOST], s[S_FS_BELOW] = fs.gps_lost, fs.below_floor
        s[S_FS_HAS_FIX], s[S_FS_LAST_FIX_MS] = _optional(fs.last_fix_ms)
        s[S_FS_REANCHOR] = fs._reanchor
        s[S_PF_R], s[S_PF_RD], s[S_PF_RDD] = r.prefilter.r, r.prefilter.r_dot, r.prefilter.r_ddot
        if r.last_guidance is not None:
            s[S_HAS_LAST] = 1.0
            s[S_LAST : S_LAST + L_SIZE] = tuple(r.last_guidance)
        for base, g in ((S_GM, r.guidance), (S_GO, own)):
            if g is not None:
                s[base + G_NSEG], s[base + G_SEGMENT], s[base + G_FINISHED] = (
                    len(g.path),
                    g.segment,
                    g.finished,
                )
                s[base + G_HAS_PROGRESS], s[base + G_PROGRESS] = _optional(g._progress)
        for base, ch in ((S_LAT, r.lateral), (S_LON, r.longitudinal)):
            leso = ch.leso
            s[base : base + H_SIZE] = (
                leso.z1, leso.z2, leso.z3, leso.innovation, leso.ticks_since_sample, ch.u_applied,
                ch.u_effective, ch.e1, ch.u_raw, ch.started, getattr(ch.law, "integral", 0.0), ch.law.sigma,
            )  # fmt: skip
        # What the reference has said and reached but nobody has read yet stays with the reference.

    def _pull(self) -> None:
        """The arrays' state into the reference (before a reference method runs)."""
        r, s = self._ref, self._s
        r.mode = MODES[int(s[S_MODE])]
        r.t0_s = s[S_T0] if s[S_HAS_T0] else None
        r.control_started = bool(s[S_CONTROL_STARTED])
        r._xi_lat = s[S_XI] if s[S_HAS_XI] else None
        r._crab, r._crab_rate = float(s[S_CRAB]), float(s[S_CRAB_RATE])
        r.wind_ne_m_s = (float(s[S_WIND_N]), float(s[S_WIND_E]))
        r._gps_time_ms = int(s[S_GPS_TIME_MS]) if s[S_HAS_GPS_TIME] else None
        r._gps_ticks = int(s[S_GPS_TICKS])
        r.alt_ref = tuple(s[S_ALT_REF : S_ALT_REF_DDOT + 1].tolist())
        r.alt_target_m = float(s[S_ALT_TARGET]) if s[S_HAS_ALT_TARGET] else None
        r.command = Command(*s[S_CMD_LEFT : S_CMD_THRUST + 1].tolist())
        r._failsafe_active = bool(s[S_FS_ACTIVE])
        r.mission_item, r.mission_done = int(s[S_MISSION_ITEM]), bool(s[S_MISSION_DONE])
        fs = r.failsafes
        fs.gps_lost, fs.below_floor, fs._reanchor = (
            bool(s[S_FS_GPS_LOST]),
            bool(s[S_FS_BELOW]),
            bool(s[S_FS_REANCHOR]),
        )
        fs.last_fix_ms = int(s[S_FS_LAST_FIX_MS]) if s[S_FS_HAS_FIX] else None
        r.prefilter.r, r.prefilter.r_dot, r.prefilter.r_ddot = s[S_PF_R : S_PF_RDD + 1].tolist()
        r.last_guidance = self.last_guidance
        if s[S_HAS_OWN] and self._own_changed():  # the compiled step began a hold
            r._own_guidance = Guidance(unpack_path(self._own, int(s[S_GO + G_NSEG])), r.config.k_e_m)
        for base, g in ((S_GM, r.guidance), (S_GO, r._own_guidance)):
            if g is not None:
                g.segment, g.finished = int(s[base + G_SEGMENT]), bool(s[base + G_FINISHED])
                g._progress = float(s[base + G_PROGRESS]) if s[base + G_HAS_PROGRESS] else None
        for base, ch in ((S_LAT, r.lateral), (S_LON, r.longitudinal)):
            v = s[base : base + H_SIZE].tolist()
            leso = ch.leso
            leso.z1, leso.z2, leso.z3, leso.innovation = v[H_Z1], v[H_Z2], v[H_Z3], v[H_INNOVATION]
            leso.ticks_since_sample = int(v[H_TICKS])
            ch.u_applied, ch.u_effective, ch.e1, ch.u_raw = (
                v[H_U_APPLIED],
                v[H_U_EFFECTIVE],
                v[H_E1],
                v[H_U_RAW],
            )
            ch.started = bool(v[H_STARTED])
            if isinstance(ch.law, SlidingMode):
                ch.law.integral = v[H_INTEGRAL]
            ch.law.sigma = v[H_SIGMA]
        self._drain()

    def _own_changed(self) -> bool:
        """Whether the compiled step made a new hold circle since the reference's own guidance."""
        own = self._ref._own_guidance
        return own is None or not np.array_equal(pack_path(own.path, OWN_PATH_ROWS), self._own)

    def _drain(self) -> None:
        """The events and reached items of the compiled steps, handed to the reference."""
        s, r = self._s, self._ref
        n = int(s[S_N_EVENTS])
        if n > EVENT_CAPACITY:
            r.events.append((float("nan"), 4, f"flight computer: {n - EVENT_CAPACITY} events not kept"))
        for t_s, code, arg in self._events[: min(n, EVENT_CAPACITY)].tolist():
            severity, text = ev.text(int(code), r.config, int(arg))
            if code >= ev.FIRST_FAILSAFE:
                r.failsafes.events.append((severity, text))
            else:
                r.events.append((t_s, severity, text))
        r._reached += self._reached[: min(int(s[S_N_REACHED]), REACHED_CAPACITY)].tolist()
        s[S_N_EVENTS] = s[S_N_REACHED] = 0.0

    def _via_reference(self, method: str, *args):
        self._pull()
        try:
            return getattr(self._ref, method)(*args)
        finally:
            self._push()

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """What :func:`step_kernel` takes before the measurement, for a compiled loop that steps
        this flight computer itself (:mod:`ppf.experiments.loop`); they are its live state."""
        return self._c, self._s, self._mission, self._owners, self._own, self._events, self._reached

    # ---- the interface -----------------------------------------------------------------------------

    def step(self, m: Measurement) -> Command:
        """The command for this tick (as :meth:`FlightComputer.step`)."""
        (pn, pe, pd), (vn, ve, vd), (roll, pitch, yaw) = m.position_ned_m, m.velocity_ned_m_s, m.attitude_rad
        return Command(*step_kernel(
            self._c, self._s, self._mission, self._owners, self._own, self._events, self._reached,
            m.t_s, pn, pe, pd, vn, ve, vd, roll, pitch, yaw, m.gps_fix, m.position_age_s,
        ))  # fmt: skip

    @property
    def config(self) -> FlightConfig:
        return self._ref.config

    @property
    def path(self) -> Path | None:
        return self._ref.path

    @property
    def owners(self) -> tuple[int, ...]:
        return self._ref.owners

    @property
    def mode(self) -> Mode:
        return MODES[int(self._s[S_MODE])]

    @mode.setter
    def mode(self, mode: Mode) -> None:  # as assigning the reference's attribute (set_mode checks)
        self._s[S_MODE] = _MODE_CODE[mode]

    @property
    def mission_item(self) -> int:
        return int(self._s[S_MISSION_ITEM])

    @property
    def mission_done(self) -> bool:
        return bool(self._s[S_MISSION_DONE])

    @property
    def command(self) -> Command:
        return Command(*self._s[S_CMD_LEFT : S_CMD_THRUST + 1].tolist())

    @property
    def alt_ref(self) -> tuple[float, float, float]:
        return tuple(self._s[S_ALT_REF : S_ALT_REF_DDOT + 1].tolist())

    @property
    def alt_target_m(self) -> float | None:
        return float(self._s[S_ALT_TARGET]) if self._s[S_HAS_ALT_TARGET] else None

    @property
    def last_guidance(self) -> GuidanceOutput | None:
        s = self._s
        if not s[S_HAS_LAST]:
            return None
        v = s[S_LAST : S_LAST + L_SIZE].tolist()
        return GuidanceOutput(int(v[0]), *v[1:7], bool(v[L_SWITCHED]), bool(v[L_FINISHED]))

    @property
    def failsafes(self) -> _Failsafes:
        return _Failsafes(self._s)

    @property
    def events(self) -> list[tuple[float, int, str]]:
        """The flight computer's events not yet popped (as the reference's list)."""
        self._drain()
        return self._ref.events

    def pop_events(self) -> list[tuple[float, int, str]]:
        if self._s[S_N_EVENTS]:
            self._drain()
        return self._ref.pop_events()

    def pop_reached(self) -> list[int]:
        if self._s[S_N_REACHED]:
            self._drain()
        return self._ref.pop_reached()

    def own_loiter(self) -> Arc | None:
        """As :meth:`FlightComputer.own_loiter`, read from the arrays (a hold the compiled step
        began is there before the reference hears of it)."""
        s = self._s
        if self.mode not in (Mode.HOLD, Mode.RTL) or not s[S_HAS_OWN]:
            return None
        last = unpack_path(self._own, int(s[S_GO + G_NSEG])).segments[-1]
        return last if isinstance(last, Arc) else None

    def internals(self) -> dict[str, float]:
        """As :meth:`FlightComputer.internals`, read from the arrays."""
        s = self._s
        lat, lon = s[S_LAT : S_LAT + H_SIZE].tolist(), s[S_LON : S_LON + H_SIZE].tolist()
        values = {
            "lat_e1": lat[H_E1],
            "lat_sigma": lat[H_SIGMA],
            "lat_z3": lat[H_Z3],
            "delta_a": lat[H_U_APPLIED],
            "alt_e1": lon[H_E1],
            "alt_sigma": lon[H_SIGMA],
            "alt_z3": lon[H_Z3],
            "thrust_N": lon[H_U_APPLIED] * self._c[C_UNIT],
            "cross_track_m": float(s[S_LAST + L_CROSS]) if s[S_HAS_LAST] else math.nan,
            "alt_ref_m": float(s[S_ALT_REF]),
            "crab_rad": float(s[S_CRAB]),
            "wind_n_m_s": float(s[S_WIND_N]),
            "wind_e_m_s": float(s[S_WIND_E]),
        }
        # NaN as the reference gives it: math.nan itself, so that equal dicts compare equal.
        return {k: (math.nan if v != v else v) for k, v in values.items()}

    # The rare operations: the reference's own methods, on the arrays' state.

    def reboot(self) -> None:
        self._via_reference("reboot")

    def restart_channels(self, applied: Command) -> None:
        self._via_reference("restart_channels", applied)

    def restart_start_delay(self) -> None:
        self._via_reference("restart_start_delay")

    def reconfigure(self, config: FlightConfig) -> None:
        self._via_reference("reconfigure", config)

    def set_mission(self, path: Path | None, owners: Sequence[int] = ()) -> None:
        self._via_reference("set_mission", path, owners)

    def start_mission(self, items: Sequence[MissionItem], home: Home, first: int, m: Measurement) -> None:
        self._via_reference("start_mission", items, home, first, m)

    def set_mode(self, mode: Mode, measurement: Measurement | None = None) -> None:
        self._via_reference("set_mode", mode, measurement)


def _optional(value: float | None) -> tuple[float, float]:
    """(present, value) for a state slot that may be absent."""
    return (0.0, 0.0) if value is None else (1.0, float(value))


#: Which flight computer ``make_flight_computer`` builds unless told: "compiled" or "reference".
FLIGHT_COMPUTER_ENV = "PPF_FLIGHT_COMPUTER"


def make_flight_computer(
    config: FlightConfig | None = None, path: Path | None = None, reference: bool | None = None
) -> FlightComputer | CompiledFlightComputer:
    """The compiled flight computer, or the reference with ``reference`` (default: the
    ``PPF_FLIGHT_COMPUTER`` environment variable, "reference" or "compiled")."""
    if reference is None:
        choice = os.environ.get(FLIGHT_COMPUTER_ENV, "compiled")
        if choice not in ("compiled", "reference"):
            raise ValueError(f"{FLIGHT_COMPUTER_ENV}: compiled or reference, got {choice!r}")
        reference = choice == "reference"
    return FlightComputer(config, path) if reference else CompiledFlightComputer(config, path)
