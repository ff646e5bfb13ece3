"""Linear closed-loop stability of each control channel, at any control rate.

Owns the one-tick map of a channel's closed loop about level flight and what is read from it:
its spectral radius and dominant mode (:func:`analyse`, :func:`spectral_radius`) and their
sensitivity to each gain, varied one at a time (:func:`sensitivity`).

The 8-DOF model is linearised at level flight (:func:`sitl.model.linear.linearize`) and
discretised exactly (zero-order hold) at the controller's sample time ``flight.dt_s``; the
controller is the real :class:`autopilot.channel.Channel` (LESO, input-lag model, law), stepped
once per sample. The one-tick map of the joint state (plant deviations, observer, lag state,
last input, SMC integral) is taken by finite differences about the equilibrium. The spectral
radius of its loop part (the states the controller both moves and sees; :func:`_loop`) decides
stability: < 1 stable.

The SMC's relays, k2·sgn(σ) and k_s·sgn(e1) (the latter also in the integral ∫k_s sgn(e1)):
- with a boundary layer φ > 0 the relay is sat(x/φ), linear for |x| < φ with slope gain/φ: it
  is in the map like any other gain (the finite-difference step keeps every argument inside
  its layer, and :func:`analyse` checks that the map is linear at that step);
- with φ = 0 it is a true relay, which has no linearisation at its switching point (its
  describing function 4k/(πa) grows without bound as the amplitude a → 0). It is left out of
  the map (its gain set to 0), and the result names it in ``relays_excluded``: what it does
  about the equilibrium (a limit cycle, or sliding) is a describing-function question.

Lateral: a straight path north, ψ_d = ψ_r + atan(e_p/k_e) linearised, with the crab
compensation (e1 = course − ψ_d) and heading or course feedback as configured (the crab is the
measured one, unfiltered: ``crab_source``, ``crab_filter_s`` and the crab-rate term are not
modelled). Longitudinal: altitude hold, thrust through the engine lag.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from scipy.sparse.csgraph import connected_components

from ppf.autopilot.channel import Channel
from ppf.autopilot.config import ChannelConfig, FlightConfig
from ppf.autopilot.control import LadrcGains, SlidingMode
from ppf.sitl.model import Params, default_params
from ppf.sitl.model.linear import linearize
from ppf.sitl.model.trim import level_trim

CHANNELS = ("lateral", "longitudinal")
# The gains :func:`sensitivity` varies, by their ChannelConfig / SmcGains / LadrcGains field names.
OBSERVER_GAINS = ("omega_o", "b0", "input_lag_s")
SMC_GAINS = ("c0", "k1", "k2", "ks", "boundary_layer_e1")
LADRC_GAINS = ("omega_c",)
SYMBOLS = {"omega_o": "ω_o", "b0": "b0", "input_lag_s": "τ", "c0": "c0", "k1": "k1", "k2": "k2",
           "ks": "k_s", "boundary_layer_e1": "φ_e", "omega_c": "ω_c"}  # fmt: skip
RELAY_SIGMA, RELAY_E1 = "k2 sgn σ", "k_s sgn e1"

# Finite-difference step, relative to the narrowest boundary layer in the map (or to 1 without
# one). The tick is homogeneous about the equilibrium (deviations from trim, no constant term),
# so the central difference of its linear part is exact up to rounding for any step (f(εe) has
# the same ~1e-16 relative rounding whatever ε, far from under/overflow): the step is bounded
# only by the boundary layers, each linear for |x| < φ. A unit state perturbation moves σ and e1
# by at most the map's largest gain, the LESO's l3 = (1 − β)³/T² ≤ 1/T² (2500 at 50 Hz; the
# largest entry measured is 815), so 1e-6 φ keeps every argument below 3e-3 φ at 50 Hz and
# below 1e-2 φ up to 100 Hz. Checked each time.
EPS_PER_LAYER = 1e-6
# The maps at ε and 10ε, both of the same linear function, differ by rounding only: ~1e-16 times
# the largest term summed into an entry (gains ≤ 1/T²), i.e. ≲ 1e-12 of the column. A boundary
# layer crossed at either step changes the relay's share of its column by a factor up to 10.
# 1e-8 is four orders above the rounding and far below any crossing that moves an eigenvalue.
LINEARITY_TOL = 1e-8


@dataclass(frozen=True)
class Stability:
    """One channel's linearised closed loop."""

    rho: float  # spectral radius of the one-tick map's loop part: < 1 stable
    freq_rad_s: float  # frequency of the dominant (largest-modulus) mode, |arg λ| / T
    growth_per_s: float  # its growth rate ln ρ / T (< 0 decays), comparable across control rates
    relays_excluded: tuple[str, ...]  # true relays (φ = 0) left out of the map
    eps: float  # the finite-difference step
    nonlinearity: float  # largest relative column change between the maps at ε and 10ε


@dataclass(frozen=True)
class Case:
    """One gain of one channel scaled by one factor, the others at their values."""

    gain: str  # field name: omega_o, b0, input_lag_s, c0, k1, k2, ks, boundary_layer_e1, omega_c
    factor: float
    value: float  # the gain's value in this case
    rho: float
    freq_rad_s: float
    growth_per_s: float
    note: str  # why the case is the base loop again ("" when it is not)


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


@functools.lru_cache(maxsize=8)
def _level(params: Params) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, B, ground speed) at level trim: the trim is the slow part (~0.2 s), shared by all cases."""
    trim = level_trim(params)
    A, B = linearize(params, np.array(trim.state), (0.0, 0.0, trim.thrust_N))
    A.setflags(write=False)
    B.setflags(write=False)
    return A, B, trim.horizontal_speed_m_s


def _plant(
    channel: str, params: Params, T: float, unit: float
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """(Φ, Γ, ground speed, continuous A) of the channel's plant at level trim."""
    A, B, speed = _level(params)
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


def _linear_part(cfg: ChannelConfig, controller: str) -> tuple[ChannelConfig, tuple[str, ...], list[float]]:
    """(the channel with its true relays zeroed, their names, the boundary layers in the map)."""
    if controller != "smc":
        return cfg, (), []
    smc, excluded, layers = cfg.smc, [], []
    if smc.k2 > 0:
        if smc.boundary_layer > 0:
            layers.append(smc.boundary_layer)
        else:
            smc, excluded = replace(smc, k2=0.0), [*excluded, RELAY_SIGMA]
    if smc.ks > 0:
        if smc.boundary_layer_e1 > 0:
            layers.append(smc.boundary_layer_e1)
        else:  # the term k_s sgn(e1) and the integral ∫k_s sgn(e1) both go
            smc, excluded = replace(smc, ks=0.0), [*excluded, RELAY_E1]
    return replace(cfg, smc=smc), tuple(excluded), layers


def _tick(channel: str, flight: FlightConfig, cfg: ChannelConfig, params: Params) -> tuple[Callable, int]:
    """(one control tick of the joint state, the state's size)."""
    T = flight.dt_s
    unit = 1.0 if channel == "lateral" else flight.thrust_unit_N
    Phi, Gam, speed, A_lin = _plant(channel, params, T, unit)
    npl = Phi.shape[0]
    # No saturation and no rate limit: about the equilibrium the loop is inside both.
    ch = Channel(cfg, flight.controller, T, -math.inf, math.inf, math.inf)
    ch.started = True
    smc = isinstance(ch.law, SlidingMode)

    def tick(s: np.ndarray) -> np.ndarray:
        xp = s[:npl]
        ch.leso.z1, ch.leso.z2, ch.leso.z3 = s[npl : npl + 3]
        ch.u_effective, ch.u_applied = s[npl + 3], s[npl + 4]
        if smc:
            ch.law.integral = s[npl + 5]
        xp = Phi @ xp + Gam * ch.u_applied
        if channel == "lateral":
            v_east = A_lin[1, :] @ xp[:16]
            psi_d, psi_d_rate = -xp[1] / flight.k_e_m, -v_east / flight.k_e_m
            course = v_east / speed
            course_fed = flight.lateral_feedback == "course"
            y = course if course_fed else xp[5]
            e1 = (course if course_fed or flight.crab_compensation else y) - psi_d
            ch.observe(y)  # positional: later keyword options keep their defaults
            ch.control(y, e1, psi_d_rate, 0.0)
        else:
            y = -xp[2]
            ch.observe(y)
            ch.control(y, y, 0.0, 0.0)
        integral = ch.law.integral if smc else 0.0
        return np.concatenate(
            [xp, [ch.leso.z1, ch.leso.z2, ch.leso.z3, ch.u_effective, ch.u_applied, integral]]
        )

    return tick, npl + 6


def _jacobian(tick: Callable, n: int, eps: float) -> np.ndarray:
    return np.column_stack([(tick(eps * e) - tick(-eps * e)) / (2 * eps) for e in np.eye(n)])


def _nonlinearity(J1: np.ndarray, J10: np.ndarray) -> float:
    """Largest change of a column between two steps, relative to the column (0 for 0 = 0)."""
    change = np.abs(J1 - J10).max(axis=0)
    scale = np.abs(J1).max(axis=0)
    return float(np.max(np.where(scale > 0, change / np.where(scale > 0, scale, 1.0), change)))


def _loop(M: np.ndarray, seed: int) -> np.ndarray:
    """The states of the closed loop through state ``seed`` (the observer's z1): the strongly
    connected component of M's influence graph that holds it. Ordered by components, M is block
    triangular; every other block is made of plant states alone (the controller's gains sit in
    its own rows), so its eigenvalues are open-loop modes no gain can move: the other channel's
    subsystem (exactly decoupled at symmetric level trim: its modes, e.g. the lateral pendulum
    at 1.15 rad/s in the altitude map, would otherwise mask the loop's), pure integrators (the
    positions and headings not fed back) and the slots left constant. An influence is a nonzero
    entry: structural zeros are exact (no arithmetic path, and 0·x = 0), while real couplings
    can be small (2.5e-11 in the altitude map at 50 Hz), so no tolerance is applied."""
    _, labels = connected_components(M != 0, directed=True, connection="strong")
    return np.flatnonzero(labels == labels[seed])


def analyse(
    channel: str, flight: FlightConfig | None = None, params: Params | None = None, eps: float | None = None
) -> Stability:
    """One channel's closed loop linearised about level flight, at ``flight``'s control rate.

    ``eps`` overrides the finite-difference step (for tests). Raises ``ArithmeticError`` if the
    map at ``eps`` and at 10 ``eps`` differ: then the step left a boundary layer's linear range.
    """
    if channel not in CHANNELS:
        raise ValueError(f"channel: lateral or longitudinal, got {channel!r}")
    flight = flight or FlightConfig()
    params = params or default_params()
    cfg = flight.lateral if channel == "lateral" else flight.longitudinal
    cfg, excluded, layers = _linear_part(cfg, flight.controller)
    tick, n = _tick(channel, flight, cfg, params)
    if eps is None:
        eps = EPS_PER_LAYER * min([1.0, *layers])
    M = _jacobian(tick, n, eps)
    nonlinearity = _nonlinearity(M, _jacobian(tick, n, 10 * eps))
    if not nonlinearity <= LINEARITY_TOL:
        raise ArithmeticError(
            f"{channel}: the one-tick map is not linear at the step {eps:g} (its columns change by "
            f"{nonlinearity:.2g} between ε and 10ε): a boundary layer is crossed"
        )
    loop = _loop(M, n - 6)  # z1
    ev = np.linalg.eigvals(M[np.ix_(loop, loop)])
    k = int(np.argmax(np.abs(ev)))
    T = flight.dt_s
    rho = float(np.abs(ev[k]))
    growth = math.log(rho) / T if rho > 0 else -math.inf
    return Stability(rho, float(abs(np.angle(ev[k])) / T), growth, excluded, eps, nonlinearity)


def spectral_radius(
    channel: str, flight: FlightConfig | None = None, params: Params | None = None
) -> tuple[float, float]:
    """(spectral radius, frequency of the dominant mode in rad/s) of one channel's closed loop."""
    s = analyse(channel, flight, params)
    return s.rho, s.freq_rad_s


def gains(controller: str) -> tuple[str, ...]:
    """The gains :func:`sensitivity` varies for a controller."""
    return OBSERVER_GAINS + (SMC_GAINS if controller == "smc" else LADRC_GAINS)


def _value(cfg: ChannelConfig, gain: str) -> float:
    if gain in OBSERVER_GAINS:
        return getattr(cfg, gain)
    return getattr(cfg.smc, gain) if gain in SMC_GAINS else cfg.ladrc.omega_c


def _scaled(cfg: ChannelConfig, gain: str, value: float) -> ChannelConfig:
    if gain in OBSERVER_GAINS:
        return replace(cfg, **{gain: value})
    if gain in SMC_GAINS:
        return replace(cfg, smc=replace(cfg.smc, **{gain: value}))
    return replace(cfg, ladrc=LadrcGains(value))


def _unchanged(cfg: ChannelConfig, gain: str) -> str:
    """Why scaling ``gain`` leaves the linear map as it is ("" if it does not)."""
    if _value(cfg, gain) == 0:
        return "0: scaled, still 0"
    if gain == "k2" and cfg.smc.boundary_layer <= 0:
        return "relay (φ_σ = 0): not in the linear map"
    if gain in ("ks", "boundary_layer_e1") and cfg.smc.boundary_layer_e1 <= 0:
        return "relay (φ_e = 0): not in the linear map"
    return ""


def sensitivity(
    flight: FlightConfig, channel: str, factors: Sequence[float] = (0.5, 2.0), params: Params | None = None
) -> list[Case]:
    """Each of one channel's gains (:func:`gains` of ``flight.controller``) scaled by each factor,
    one at a time: one :class:`Case` per gain × factor, in that order."""
    if channel not in CHANNELS:
        raise ValueError(f"channel: lateral or longitudinal, got {channel!r}")
    for f in factors:
        if not (math.isfinite(f) and f > 0):
            raise ValueError(f"factors: must be > 0, got {f!r}")
    field = "lateral" if channel == "lateral" else "longitudinal"
    cfg = getattr(flight, field)
    cases = []
    for gain in gains(flight.controller):
        note = _unchanged(cfg, gain)
        for f in factors:
            value = _value(cfg, gain) * f
            s = analyse(channel, replace(flight, **{field: _scaled(cfg, gain, value)}), params)
            cases.append(Case(gain, float(f), value, s.rho, s.freq_rad_s, s.growth_per_s, note))
    return cases
