"""Linear closed-loop stability of each control channel, at any control rate.

The 8-DOF model is linearised at level flight (:func:`sitl.model.linear.linearize`) and
discretised exactly (zero-order hold) at the controller's sample time; the controller is the
real :class:`autopilot.flight` channel (LESO, input-lag model, law), stepped once per sample.
The one-tick map of the joint state (plant deviations, observer, lag state, last input, SMC
integral) is taken by finite differences about the equilibrium, where the loop is linear
apart from the k2·sgn(σ) relay, which is set to zero here (a relay is analysed by its describing
function, not by eigenvalues). Its spectral radius decides stability: < 1 stable.

Lateral: a straight path north, ψ_d = ψ_r + atan(e_p/k_e) linearised, with the crab
compensation (e1 = course − ψ_d). Longitudinal: altitude hold, thrust through the engine lag.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.linalg

from ppf.autopilot.channel import Channel
from ppf.autopilot.config import FlightConfig
from ppf.sitl.model import Params, default_params
from ppf.sitl.model.linear import linearize
from ppf.sitl.model.trim import level_trim


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def _plant(
    channel: str, params: Params, T: float, unit: float
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(Φ, Γ, ground speed, continuous A) of the channel's plant at level trim."""
    trim = level_trim(params)
    A, B = linearize(params, np.array(trim.state), (0.0, 0.0, trim.thrust_N))
    speed = trim.horizontal_speed_m_s
    if channel == "lateral":
        Phi, Gam = _zoh(A, B[:, [0]], T)
        return Phi, Gam[:, 0], speed, A
    tau = params.thrust_lag_s  # engine lag as one more state
    Ac = np.zeros((17, 17))
    Ac[:16, :16], Ac[:16, 16] = A, B[:, 2]
    Bc = np.zeros((17, 1))
    if tau > 0:
        Ac[16, 16], Bc[16, 0] = -1.0 / tau, unit / tau
    else:  # no lag: the thrust state follows the command within the sample
        Ac[16, 16], Bc[16, 0] = -1e3, 1e3 * unit
    Phi, Gam = _zoh(Ac, Bc, T)
    return Phi, Gam[:, 0], speed, A


def spectral_radius(
    channel: str, flight: FlightConfig | None = None, params: Params | None = None
) -> tuple[float, float]:
    """(spectral radius, frequency of the dominant mode in rad/s) of one channel's closed loop."""
    if channel not in ("lateral", "longitudinal"):
        raise ValueError(f"channel: lateral or longitudinal, got {channel!r}")
    flight = flight or FlightConfig()
    params = params or default_params()
    T = flight.dt_s
    cfg = flight.lateral if channel == "lateral" else flight.longitudinal
    cfg = replace(cfg, smc=replace(cfg.smc, k2=0.0))
    unit = 1.0 if channel == "lateral" else flight.thrust_unit_N
    Phi, Gam, speed, A_lin = _plant(channel, params, T, unit)
    npl = Phi.shape[0]
    ch = Channel(cfg, flight.controller, T, -math.inf, math.inf, math.inf)
    ch.started = True

    def tick(s: np.ndarray) -> np.ndarray:
        xp = s[:npl]
        ch.leso.z1, ch.leso.z2, ch.leso.z3 = s[npl : npl + 3]
        ch.u_effective, ch.u_applied = s[npl + 3], s[npl + 4]
        if hasattr(ch.law, "integral"):
            ch.law.integral = s[npl + 5]
        xp = Phi @ xp + Gam * ch.u_applied
        if channel == "lateral":
            v_east = A_lin[1, :] @ xp[:16]
            psi_d, psi_d_rate = -xp[1] / flight.k_e_m, -v_east / flight.k_e_m
            y = xp[5]
            course = v_east / speed
            e1 = (course if flight.crab_compensation else y) - psi_d
            ch.observe(y)
            ch.control(y, e1, psi_d_rate, 0.0)
        else:
            y = -xp[2]
            ch.observe(y)
            ch.control(y, y, 0.0, 0.0)
        integral = getattr(ch.law, "integral", 0.0)
        return np.concatenate(
            [xp, [ch.leso.z1, ch.leso.z2, ch.leso.z3, ch.u_effective, ch.u_applied, integral]]
        )

    n = npl + 6
    eps = 1e-7
    M = np.column_stack([(tick(eps * e) - tick(-eps * e)) / (2 * eps) for e in np.eye(n)])
    ev = np.linalg.eigvals(M)
    # Positions and heading not fed back in this channel are pure integrators (eigenvalue 1).
    ev = ev[np.abs(ev - 1.0) > 1e-6]
    k = int(np.argmax(np.abs(ev)))
    return float(np.abs(ev[k])), float(abs(np.angle(ev[k])) / T)
