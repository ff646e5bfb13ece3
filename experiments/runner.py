"""Closed-loop, in-process flights: the model (``sitl``) and the flight computer (``autopilot``)
joined by a sensor model, on sim time.

Owns: the sensor sampling (position, velocity and attitude from the truth state at the
sensor rate, held between samples, optional seeded GPS noise) and the loop. At each control
tick k the flight computer sees the latest sensor sample, and its command is held over the
model steps to the next tick (zero-order hold, RK4 at 100 Hz inside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.flight import Command, FlightComputer, FlightConfig, Measurement
from missions.geometry import Path
from sitl.model import Params, Simulator, default_params
from sitl.model.dynamics import velocity_ned_of
from sitl.wind import WindField


@dataclass(frozen=True)
class SensorConfig:
    rate_hz: float = 50.0  # sample rate of position, velocity and attitude
    gps_noise_m: float = 0.0  # 1-σ horizontal and vertical position noise
    gps_velocity_noise_m_s: float = 0.0
    seed: int = 0


@dataclass
class FlightLog:
    """Per control tick: time, truth state, command, guidance output and references."""

    t_s: list[float] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)
    cross_track_m: list[float] = field(default_factory=list)
    alt_ref_m: list[float] = field(default_factory=list)
    alt_target_m: list[float] = field(default_factory=list)
    segment: list[int] = field(default_factory=list)
    final_internals: dict[str, float] = field(default_factory=dict)  # the flight computer's, at the end

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t_s": np.asarray(self.t_s),
            "states": np.asarray(self.states),
            "commands": np.asarray(self.commands),
            "cross_track_m": np.asarray(self.cross_track_m),
            "alt_ref_m": np.asarray(self.alt_ref_m),
            "alt_target_m": np.asarray(self.alt_target_m),
            "segment": np.asarray(self.segment),
        }


@dataclass(frozen=True)
class FlightSetup:
    path: Path
    x0: tuple[float, ...]
    duration_s: float
    flight: FlightConfig = field(default_factory=FlightConfig)
    params: Params = field(default_factory=default_params)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    wind: WindField | None = None
    dt_s: float = 0.01


class _Sensors:
    def __init__(self, cfg: SensorConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.period = 1.0 / cfg.rate_hz
        self.next_t = -math.inf
        self.last: Measurement | None = None

    def sample(self, t: float, x: np.ndarray) -> Measurement:
        if self.last is None or t >= self.next_t - 1e-9:
            v = velocity_ned_of(x)
            pos = (float(x[0]), float(x[1]), float(x[2]))
            if self.cfg.gps_noise_m > 0:
                pos = tuple(pos + self.rng.normal(0.0, self.cfg.gps_noise_m, 3))
            if self.cfg.gps_velocity_noise_m_s > 0:
                v = tuple(v + self.rng.normal(0.0, self.cfg.gps_velocity_noise_m_s, 3))
            self.last = Measurement(t, pos, v, (float(x[3]), float(x[4]), float(x[5])))
            self.next_t = (self.next_t if math.isfinite(self.next_t) else t) + self.period
        return self.last


def fly(setup: FlightSetup) -> FlightLog:
    """Fly ``setup`` in-process and return the per-tick log."""
    cfg = setup.flight
    steps_per_tick = round(cfg.dt_s / setup.dt_s)
    if abs(steps_per_tick * setup.dt_s - cfg.dt_s) > 1e-9 or steps_per_tick < 1:
        raise ValueError(f"control period {cfg.dt_s} s must be a multiple of the model step {setup.dt_s} s")
    sim = Simulator(setup.params, np.array(setup.x0), wind=setup.wind, dt_s=setup.dt_s)
    fc = FlightComputer(cfg, setup.path)
    sensors = _Sensors(setup.sensors)
    log = FlightLog()
    n_ticks = round(setup.duration_s / cfg.dt_s)
    thrust_max = setup.params.thrust_max
    for _ in range(n_ticks):
        t = sim.t_s
        m = sensors.sample(t, sim.x)
        cmd: Command = fc.step(m)
        delta_a = cmd.delta_a
        thrust = min(thrust_max, cmd.thrust_N)
        log.t_s.append(t)
        log.states.append(sim.x)
        log.commands.append((delta_a, 0.0, thrust))
        g = fc.last_guidance
        log.cross_track_m.append(g.cross_track_m if g else _cross_track_before_control(setup.path, sim.x))
        log.alt_ref_m.append(fc.alt_ref[0])
        log.alt_target_m.append(fc.alt_target_m if fc.alt_target_m is not None else math.nan)
        log.segment.append(g.segment if g else 0)
        sim.hold((delta_a, 0.0, thrust), steps_per_tick)
    log.final_internals = fc.internals()
    return log


def _cross_track_before_control(path: Path, x: np.ndarray) -> float:
    return path.segments[0].project(x[0], x[1]).cross_track_m
