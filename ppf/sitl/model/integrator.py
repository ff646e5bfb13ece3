"""Fixed-step RK4 integration of the 8-DOF model, with the actuator dynamics between steps.

Owns: the actuator model (docs/model.md §9: saturation, first-order lag, slew limit), the compiled
RK4 loop, and :class:`Simulator`, the small stateful driver that the SITL and the experiments
advance by one control period at a time.

Timing convention: at the start of step k (time t_k) the actuators move toward command k
(saturated, lagged, slew-limited over dt); the resulting brake and thrust values are then
held over [t_k, t_k + dt] while RK4 integrates the body states. The wind is held over the
step as well (sampled at t_k). So a trajectory of n steps has n + 1 states and n applied
actuator samples.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .dynamics import N_AUX, N_STATE, N_UNKNOWN, STATE_NAMES, brakes, cached_constants, check_inputs, rhs
from .params import Params

WindFn = Callable[[float, np.ndarray], np.ndarray]


class LinesSlackWarning(RuntimeWarning):
    """The joint force along the suspension lines dropped to zero or below (docs/model.md §6)."""


class SimulationDivergedError(ValueError):
    """The integrated state became non-finite (or left the model's domain)."""


@njit(cache=True)
def _approach(current, target, lag_s, slew_per_s, dt):
    """Move ``current`` toward ``target``: exact first-order lag over dt, then the slew limit."""
    desired = target if lag_s <= 0.0 else current + (target - current) * (1.0 - math.exp(-dt / lag_s))
    step = slew_per_s * dt
    return current + min(step, max(-step, desired - current))


@njit(cache=True)
def actuator_step(act, delta_a, delta_s, thrust, dt, cs):
    """Actuator state (δL, δR, T) after one step toward command (δa, δs, T): in place."""
    p = cs[0]
    left = min(1.0, max(0.0, delta_s + max(-delta_a, 0.0)))
    right = min(1.0, max(0.0, delta_s + max(delta_a, 0.0)))
    t_cmd = min(p.thrust_max, max(0.0, thrust))
    act[0] = _approach(act[0], left, p.brake_lag, p.brake_slew, dt)
    act[1] = _approach(act[1], right, p.brake_lag, p.brake_slew, dt)
    act[2] = _approach(act[2], t_cmd, p.thrust_lag, p.thrust_slew, dt)


@njit(cache=True)
def rk4_step(x, act, wind, dt, cs, work, x_next, X, aux):
    """One RK4 step of the body states with actuators ``act`` and wind held; X, aux at x."""
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    Xs, auxs = work[5, :N_UNKNOWN], work[6, :N_AUX]
    dl, dr, th = act[0], act[1], act[2]
    wn, we, wd = wind[0], wind[1], wind[2]
    rhs(x, dl, dr, th, wn, we, wd, cs, k1, X, aux)
    for i in range(N_STATE):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    rhs(xt, dl, dr, th, wn, we, wd, cs, k2, Xs, auxs)
    for i in range(N_STATE):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    rhs(xt, dl, dr, th, wn, we, wd, cs, k3, Xs, auxs)
    for i in range(N_STATE):
        xt[i] = x[i] + dt * k3[i]
    rhs(xt, dl, dr, th, wn, we, wd, cs, k4, Xs, auxs)
    for i in range(N_STATE):
        x_next[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def integrate(x0, act0, commands, winds, dt, cs, states, applied, tension):
    """Integrate len(commands) steps: commands (n, 3) = (δa, δs, T) per step, winds (n, 3) NED.

    Writes states (n+1, 16), applied (n, 3) = (δL, δR, T) held over each step, and the line
    tension at the start of each step (n,). Returns the number of steps done: it stops early
    at the first non-finite state.
    """
    n = commands.shape[0]
    work = np.empty((7, 17))
    X = np.empty(N_UNKNOWN)
    aux = np.empty(N_AUX)
    act = act0.copy()
    states[0, :] = x0
    for k in range(n):
        actuator_step(act, commands[k, 0], commands[k, 1], commands[k, 2], dt, cs)
        applied[k, :] = act
        rk4_step(states[k], act, winds[k], dt, cs, work, states[k + 1], X, aux)
        tension[k] = aux[9]
        for i in range(N_STATE):
            if not math.isfinite(states[k + 1, i]):
                return k
    return n


@dataclass(frozen=True)
class Trajectory:
    """The output of :meth:`Simulator.advance`: n steps, n + 1 states."""

    t_s: np.ndarray  # (n+1,)
    states: np.ndarray  # (n+1, 16), docs/model.md §2.1
    actuators: np.ndarray  # (n, 3): (δL, δR, T_N) held over each step
    wind_ned_m_s: np.ndarray  # (n, 3): wind held over each step
    line_tension_N: np.ndarray  # (n,): at the start of each step

    def column(self, name: str) -> np.ndarray:
        return self.states[:, STATE_NAMES.index(name)]


class Simulator:
    """Advances the model in fixed RK4 steps; holds time, body state and actuator state.

    The wind is a callable ``(t_s, position_ned_m) -> wind_ned_m_s``, sampled at every step
    start (at the position of the start of each :meth:`advance` chunk).
    """

    def __init__(
        self,
        params: Params,
        x0: Sequence[float] | np.ndarray,
        wind: WindFn | None = None,
        dt_s: float = 0.01,
        t0_s: float = 0.0,
        actuators0: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s: must be a positive step, got {dt_s!r}")
        if not math.isfinite(t0_s):
            raise ValueError(f"t0_s: must be finite, got {t0_s!r}")
        self.params = params
        self.dt_s = float(dt_s)
        self._cs = cached_constants(params)
        x, _, _ = check_inputs(x0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), params)
        act = np.asarray(actuators0, dtype=float)
        if act.shape != (3,) or not np.all(np.isfinite(act)):
            raise ValueError(f"actuators0: expected 3 finite values (δL, δR, T_N), got {actuators0!r}")
        self.x = x.copy()
        self.actuators = act.copy()
        self.t_s = self._t0 = float(t0_s)
        self.steps = 0
        self._buffers: dict[int, tuple] = {}
        self.wind = wind
        self._slack = False

    def advance(self, command: Sequence[float], n_steps: int = 1) -> Trajectory:
        """Hold ``command`` = (δa, δs, T_N) for n_steps steps. Out-of-range commands saturate
        (as a real actuator does); a non-finite one is a ``ValueError``."""
        cmd = np.asarray(command, dtype=float)
        if cmd.shape != (3,) or not np.all(np.isfinite(cmd)):
            raise ValueError(
                f"command: expected 3 finite values (delta_a, delta_s, thrust_N), got {command!r}"
            )
        if n_steps < 1:
            raise ValueError(f"n_steps: must be >= 1, got {n_steps!r}")
        commands = np.broadcast_to(cmd, (n_steps, 3)).copy()
        return self.advance_commands(commands)

    def hold(self, command: tuple[float, float, float], n_steps: int) -> None:
        """Like :meth:`advance` but returns nothing and reuses its buffers: the closed-loop fast
        path (the caller logs what it needs from :attr:`x` and :attr:`actuators`)."""
        if not (n_steps >= 1 and all(map(math.isfinite, command))):
            raise ValueError(
                f"command: expected 3 finite values and n_steps >= 1, got {command!r}, {n_steps!r}"
            )
        buf = self._buffers.get(n_steps)
        if buf is None:
            buf = self._buffers[n_steps] = self._allocate(n_steps)
        buf[0][:] = command
        self._run(*buf)

    def advance_commands(self, commands: np.ndarray) -> Trajectory:
        """Integrate one step per row of ``commands`` (n, 3)."""
        n = commands.shape[0]
        times = self.t_s + self.dt_s * np.arange(n + 1)
        _, winds, states, applied, tension = buf = self._allocate(n)
        buf[0][:] = commands
        self._run(*buf)
        return Trajectory(times, states, applied, winds, tension)

    @staticmethod
    def _allocate(n: int) -> tuple[np.ndarray, ...]:
        """(commands, winds, states, applied, tension) arrays for n steps."""
        return (np.empty((n, 3)), np.zeros((n, 3)), np.empty((n + 1, N_STATE)), np.empty((n, 3)), np.empty(n))

    def _run(self, commands, winds, states, applied, tension) -> None:
        """Sample the wind, integrate len(commands) steps into the arrays, check, and advance."""
        n = commands.shape[0]
        if self.wind is not None:
            pos = self.x[0:3].copy()
            for k in range(n):
                winds[k] = self.wind(self.t_s + k * self.dt_s, pos)
            if not np.isfinite(winds).all():
                raise ValueError(f"wind: the wind field returned a non-finite value near t={self.t_s:.3f} s")
        done = integrate(
            self.x, self.actuators, commands, winds, self.dt_s, self._cs, states, applied, tension
        )
        if done < n:
            t_bad = self.t_s + (done + 1) * self.dt_s
            raise SimulationDivergedError(
                f"the state became non-finite at t = {t_bad:.3f} s (step {self.steps + done + 1})"
            )
        if self._slack or tension.min() <= 0.0:
            self._note_tension(tension, self.t_s + self.dt_s * np.arange(n))
        self.x = states[-1].copy()
        self.actuators = applied[-1].copy()
        self.steps += n
        self.t_s = self._t0 + self.steps * self.dt_s

    def _note_tension(self, tension: np.ndarray, times: np.ndarray) -> None:
        slack = tension <= 0.0
        if slack.any() and not self._slack:
            k = int(np.flatnonzero(slack)[0])
            warnings.warn(
                f"suspension lines slack at t = {times[k]:.2f} s (line tension {tension[k]:.1f} N): "
                "the model does not represent slack lines",
                LinesSlackWarning,
                stacklevel=3,
            )
        self._slack = bool(slack[-1])


def simulate(
    params: Params,
    x0: Sequence[float] | np.ndarray,
    duration_s: float,
    command: Sequence[float] = (0.0, 0.0, 0.0),
    wind: WindFn | None = None,
    dt_s: float = 0.01,
    actuators0: Sequence[float] | None = None,
) -> Trajectory:
    """Open-loop run: hold ``command`` for ``duration_s`` from x0 (actuators start at the command
    unless ``actuators0`` is given)."""
    n = round(duration_s / dt_s)
    if n < 1:
        raise ValueError(f"duration_s: must cover at least one step of {dt_s} s, got {duration_s!r}")
    if actuators0 is None:
        d_a, d_s, thrust = (float(v) for v in command)
        left, right = brakes(d_a, d_s)
        actuators0 = (
            min(1.0, max(0.0, left)),
            min(1.0, max(0.0, right)),
            min(params.thrust_max, max(0.0, thrust)),
        )
    sim = Simulator(params, x0, wind=wind, dt_s=dt_s, actuators0=actuators0)
    return sim.advance(command, n)
