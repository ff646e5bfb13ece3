"""Steady states of the model: glide, level flight, climb, steady turns (docs/model.md §7).

Owns: the trim computations behind ``ppf trim``. Longitudinal trims are a Newton solve
(scipy ``root``) of the symmetric equilibrium u̇ = ẇ = q̇ = θ̈r = 0 over (u_p, w_p, θ, θr), with
the thrust as a fifth unknown for level flight; steady turns are settled simulations (60 s
after a δa step from the glide trim), as docs/model.md §7.4 does. Nothing here is typed in: every
number is computed from the model each time.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.optimize

from .dynamics import evaluate
from .integrator import simulate
from .params import Params

TURN_DELTA_A = (0.1, 0.25, 0.5, 1.0)
BRAKE_DELTA_S = (0.25, 0.5, 1.0)


@dataclass(frozen=True)
class TrimPoint:
    """A steady symmetric flight condition (no wind)."""

    thrust_N: float
    delta_s: float
    airspeed_m_s: float  # at the canopy aerodynamic reference point
    horizontal_speed_m_s: float
    sink_m_s: float  # positive down
    climb_m_s: float
    glide_ratio: float | None  # horizontal speed / sink; None when not descending
    alpha_deg: float  # canopy angle of attack
    theta_deg: float  # payload pitch
    theta_r_deg: float  # relative pitch canopy/payload
    state: tuple[float, ...]

    def summary(self) -> dict[str, float]:
        d = asdict(self)
        d.pop("state")
        return d


@dataclass(frozen=True)
class TurnPoint:
    """A settled steady turn: 60 s after a δa step from the glide trim."""

    delta_a: float
    thrust_N: float
    rate_deg_s: float
    bank_deg: float
    sink_m_s: float
    airspeed_m_s: float
    radius_m: float  # of the ground track: horizontal speed / turn rate


def _state(u_p: float, w_p: float, theta: float, theta_r: float, alt_m: float = 200.0) -> np.ndarray:
    x = np.zeros(16)
    x[2] = -alt_m
    x[4], x[6], x[8], x[10] = theta, theta_r, u_p, w_p
    return x


def _trim_point(x: np.ndarray, thrust: float, delta_s: float, p: Params) -> TrimPoint:
    xdot, _, aux = evaluate(x, (0.0, delta_s, thrust), (0.0, 0.0, 0.0), p)
    horizontal = math.hypot(xdot[0], xdot[1])
    sink = float(xdot[2])
    return TrimPoint(
        thrust_N=float(thrust),
        delta_s=float(delta_s),
        airspeed_m_s=float(aux[8]),
        horizontal_speed_m_s=horizontal,
        sink_m_s=sink,
        climb_m_s=-sink,
        glide_ratio=horizontal / sink if sink > 0.01 else None,
        alpha_deg=math.degrees(aux[6]),
        theta_deg=math.degrees(x[4]),
        theta_r_deg=math.degrees(x[6]),
        state=tuple(float(v) for v in x),
    )


def _solve(fun, guess: np.ndarray, what: str) -> np.ndarray:
    sol = scipy.optimize.root(fun, guess, method="hybr", tol=1e-13)
    if not sol.success or np.max(np.abs(fun(sol.x))) > 1e-8:
        raise ValueError(f"trim: no {what} equilibrium found ({sol.message})")
    return sol.x


_GUESS = np.array([8.0, 1.5, 0.0, 0.09])


def glide_trim(p: Params, thrust_N: float = 0.0, delta_s: float = 0.0) -> TrimPoint:
    """Straight steady flight at a given thrust and symmetric brake."""

    def residual(z: np.ndarray) -> np.ndarray:
        xdot = evaluate(_state(*z), (0.0, delta_s, thrust_N), (0.0, 0.0, 0.0), p)[0]
        return np.array([xdot[8], xdot[10], xdot[12], xdot[14]])

    z = _solve(residual, _GUESS, f"straight-flight (T = {thrust_N:g} N, δs = {delta_s:g})")
    return _trim_point(_state(*z), thrust_N, delta_s, p)


def level_trim(p: Params) -> TrimPoint:
    """Level flight: the thrust for zero climb rate."""

    def residual(z: np.ndarray) -> np.ndarray:
        x = _state(*z[:4])
        thrust = float(np.clip(z[4], 0.0, p.thrust_max))
        xdot = evaluate(x, (0.0, 0.0, thrust), (0.0, 0.0, 0.0), p)[0]
        return np.array([xdot[8], xdot[10], xdot[12], xdot[14], xdot[2]])

    z = _solve(residual, np.append(_GUESS, 0.18 * p.weight_N), "level-flight")
    return _trim_point(_state(*z[:4]), float(z[4]), 0.0, p)


def steady_turn(p: Params, delta_a: float, thrust_N: float = 0.0, settle_s: float = 60.0) -> TurnPoint:
    """Fly ``settle_s`` after a δa step from the straight trim at the same thrust; report the turn."""
    x0 = np.array(glide_trim(p, thrust_N).state)
    tr = simulate(p, x0, settle_s, command=(delta_a, 0.0, thrust_N))
    x = tr.states[-1]
    xdot, _, aux = evaluate(x, (delta_a, 0.0, thrust_N), (0.0, 0.0, 0.0), p)
    rate = float(xdot[5])
    horizontal = math.hypot(xdot[0], xdot[1])
    return TurnPoint(
        delta_a=float(delta_a),
        thrust_N=float(thrust_N),
        rate_deg_s=math.degrees(rate),
        bank_deg=math.degrees(x[3]),
        sink_m_s=float(xdot[2]),
        airspeed_m_s=float(aux[8]),
        radius_m=horizontal / abs(rate) if abs(rate) > 1e-9 else math.inf,
    )


def trim_report(p: Params) -> dict:
    """Everything ``ppf trim`` prints, as a JSON-ready dict."""
    glide = glide_trim(p)
    level = level_trim(p)
    climb = glide_trim(p, thrust_N=p.thrust_max)
    return {
        "glide": glide.summary(),
        "level": level.summary(),
        "climb_full_thrust_m_s": climb.climb_m_s,
        "full_thrust": climb.summary(),
        "brake": [glide_trim(p, delta_s=ds).summary() for ds in BRAKE_DELTA_S],
        "turn": [asdict(steady_turn(p, da)) for da in TURN_DELTA_A],
        "turn_level_thrust": [asdict(steady_turn(p, da, level.thrust_N)) for da in TURN_DELTA_A[:2]],
    }


def format_report(r: dict) -> str:
    """``ppf trim``'s human-readable table."""
    g, lv, ft = r["glide"], r["level"], r["full_thrust"]
    lines = [
        "Unpowered glide (δa = δs = 0, T = 0)",
        f"  airspeed {g['airspeed_m_s']:.3f} m/s   horizontal {g['horizontal_speed_m_s']:.3f} m/s",
        f"  sink {g['sink_m_s']:.3f} m/s   glide ratio {g['glide_ratio']:.2f}",
        f"  canopy α {g['alpha_deg']:.2f}°   payload pitch θ {g['theta_deg']:.2f}°",
        f"  relative pitch θr {g['theta_r_deg']:.2f}°",
        f"Level flight: thrust {lv['thrust_N']:.1f} N   airspeed {lv['airspeed_m_s']:.3f} m/s",
        f"  canopy α {lv['alpha_deg']:.2f}°   payload pitch θ {lv['theta_deg']:.2f}°",
        f"Full thrust {ft['thrust_N']:.1f} N: climb {r['climb_full_thrust_m_s']:+.3f} m/s",
        f"  airspeed {ft['airspeed_m_s']:.3f} m/s   payload pitch θ {ft['theta_deg']:.2f}°",
        "Symmetric brake (glide)",
        "    δs   V m/s  sink m/s    L/D     α°",
    ]
    for b in r["brake"]:
        row = (b["delta_s"], b["airspeed_m_s"], b["sink_m_s"], b["glide_ratio"], b["alpha_deg"])
        lines.append("  {:4.2f}  {:6.3f}    {:6.3f}  {:5.2f}  {:5.2f}".format(*row))
    turn_header = "    δa  rate °/s  bank °  sink m/s   V m/s  radius m"
    turn_row = "  {:4.2f}   {:7.2f}  {:6.2f}   {:7.3f}  {:6.3f}   {:7.1f}"
    lines += ["Steady turns, unpowered (60 s after a δa step)", turn_header]
    for t in r["turn"]:
        row = (t["delta_a"], t["rate_deg_s"], t["bank_deg"], t["sink_m_s"], t["airspeed_m_s"], t["radius_m"])
        lines.append(turn_row.format(*row))
    lines += [f"Steady turns at level-flight thrust ({lv['thrust_N']:.1f} N)", turn_header]
    for t in r["turn_level_thrust"]:
        row = (t["delta_a"], t["rate_deg_s"], t["bank_deg"], t["sink_m_s"], t["airspeed_m_s"], t["radius_m"])
        lines.append(turn_row.format(*row))
    return "\n".join(lines)
