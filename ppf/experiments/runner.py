"""Closed-loop, in-process flights: the model (``ppf.sitl``) and the flight computer
(``ppf.autopilot``) joined by a sensor model, on sim time.

Owns the loop. The sensors are the SITL's own (:class:`ppf.sitl.sensors.Sensors`: truth sampled
at the sensor rate and held, optional seeded GPS noise); with ``mavlink_home`` set, measurements
and commands also take MAVLink's quantisation, through the same codecs the SITL and the
autopilot use (:mod:`ppf.protocol`). At each control tick k the flight computer sees the latest
sensor sample, and its command is held over the model steps to the next tick (zero-order hold,
RK4 at 100 Hz inside). A GPS outage holds the last position, with no fix and a growing age, as
the autopilot sees it over MAVLink: the flight computer's GPS failsafe flies it.

Flown with the compiled flight computer (the default), a flight without MAVLink's path is
compiled end to end (:mod:`.loop`): the same numbers, bit for bit, at the model's speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ppf.autopilot.compiled import CompiledFlightComputer, make_flight_computer
from ppf.autopilot.flight import Command, FlightComputer, FlightConfig, Measurement
from ppf.missions.geo import Home
from ppf.missions.geometry import Path
from ppf.protocol import actuators
from ppf.protocol.nmea import NmeaFix, NmeaReader, sentences
from ppf.protocol.sensors import (
    GPS_NO_FIX,
    attitude_fields,
    attitude_from,
    global_position_fields,
    position_from_global_int,
    time_boot_ms,
)
from ppf.sitl.model import Params, Simulator, default_params
from ppf.sitl.sensors import SensorConfig, Sensors, SensorSample
from ppf.sitl.vehicle import command_from_controls
from ppf.sitl.wind import WindField

from . import loop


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
    # From the tick guidance reported the path's last segment finished (the flight computer
    # then holds, on a loiter circle; cross_track_m is the distance from that circle after it).
    mission_complete: list[bool] = field(default_factory=list)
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
            "mission_complete": np.asarray(self.mission_complete, dtype=bool),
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
    # Set: measurements and commands take MAVLink's path about this home (1e-7° lat/lon, mm,
    # cm/s, float32 attitude and controls, ms stamps), exactly as ``ppf fly`` carries them.
    mavlink_home: Home | None = None
    # With mavlink_home: position and velocity come as NMEA GGA + RMC instead (the semi-physical
    # rig: 1e-6 minutes, mm, 0.001 kn, 0.01°, no vertical velocity), the heading from ATTITUDE.
    nmea: bool = False
    # [start, end) sim seconds without a GPS fix: the position is held, as ``ppf sitl --gps-outage``.
    gps_outages: tuple[tuple[float, float], ...] = ()
    # The flight computer: the compiled one (False), the readable reference (True), or as the
    # PPF_FLIGHT_COMPUTER environment variable says (None; ppf.autopilot.compiled).
    reference_fc: bool | None = None


def fly(setup: FlightSetup) -> FlightLog:
    """Fly ``setup`` in-process and return the per-tick log."""
    cfg = setup.flight
    steps_per_tick = round(cfg.dt_s / setup.dt_s)
    if abs(steps_per_tick * setup.dt_s - cfg.dt_s) > 1e-9 or steps_per_tick < 1:
        raise ValueError(f"control period {cfg.dt_s} s must be a multiple of the model step {setup.dt_s} s")
    sim = Simulator(setup.params, np.array(setup.x0), wind=setup.wind, dt_s=setup.dt_s)
    fc = make_flight_computer(cfg, setup.path, setup.reference_fc)
    sensors = Sensors(setup.sensors)
    log = FlightLog()
    if isinstance(fc, CompiledFlightComputer) and loop.can_fly(setup):
        loop.fly_compiled(setup, fc, sim, sensors, log)  # the same flight, compiled end to end
    else:
        _fly_ticks(setup, fc, sim, sensors, log)
    log.final_internals = fc.internals()
    return log


def _fly_ticks(
    setup: FlightSetup,
    fc: FlightComputer | CompiledFlightComputer,
    sim: Simulator,
    sensors: Sensors,
    log: FlightLog,
) -> None:
    """The loop, one tick at a time in Python."""
    cfg = setup.flight
    steps_per_tick = round(cfg.dt_s / setup.dt_s)
    home = setup.mavlink_home
    n_ticks = round(setup.duration_s / cfg.dt_s)
    thrust_max = setup.params.thrust_max
    last_fix: Measurement | None = None  # the last measurement with a GPS fix
    outages = setup.gps_outages
    complete = False
    for _ in range(n_ticks):
        t = sim.t_s
        sample = sensors.sample(t, sim.x)
        m: Measurement | None
        if home is None:
            m = Measurement(t, sample.position_ned_m, sample.velocity_ned_m_s, sample.attitude_rad)
        else:
            m = nmea_measurement(sample, home) if setup.nmea else mavlink_measurement(sample, home)
        if math.isfinite(sample.gps_t_s):  # a GPS slower than the attitude: its sample's age
            age_s = (time_boot_ms(t) - time_boot_ms(sample.gps_t_s)) / 1000.0 if home else t - sample.gps_t_s
            m = m._replace(position_age_s=age_s)
        if not (outages and any(start <= t < end for start, end in outages)):
            last_fix = m
        elif last_fix is not None:  # no fix: the position and velocity stop where they were
            m = m._replace(
                position_ned_m=last_fix.position_ned_m,
                velocity_ned_m_s=last_fix.velocity_ned_m_s,
                gps_fix=GPS_NO_FIX,
                position_age_s=m.t_s - (last_fix.t_s - last_fix.position_age_s),
            )
        else:  # no fix yet at all: no measurement, as the autopilot has none (neutral, no step)
            m = None
        if m is None:
            delta_a, thrust = 0.0, 0.0
        elif home is None:
            cmd: Command = fc.step(m)
            delta_a, thrust = cmd.delta_a, min(thrust_max, cmd.thrust_N)
        else:
            delta_a, thrust = _mavlink_step(fc, m, setup.params.thrust_max)
        log.t_s.append(t)
        log.states.append(sim.x)
        log.commands.append((delta_a, 0.0, thrust))
        g = fc.last_guidance
        log.cross_track_m.append(g.cross_track_m if g else _cross_track_before_control(setup.path, sim.x))
        log.alt_ref_m.append(fc.alt_ref[0])
        log.alt_target_m.append(fc.alt_target_m if fc.alt_target_m is not None else math.nan)
        log.segment.append(g.segment if g else 0)
        complete = complete or (g is not None and g.finished)
        log.mission_complete.append(complete)
        sim.hold((delta_a, 0.0, thrust), steps_per_tick)


def mavlink_measurement(sample: SensorSample, home: Home) -> Measurement:
    """What the autopilot measures from the SITL's ATTITUDE and GLOBAL_POSITION_INT."""
    t_ms = time_boot_ms(sample.t_s)
    fields = global_position_fields(t_ms, sample.position_ned_m, sample.velocity_ned_m_s, home)
    position, velocity = position_from_global_int(fields, home)
    attitude = attitude_from(attitude_fields(t_ms, sample.attitude_rad, sample.rates_rad_s))
    return Measurement(t_ms / 1000.0, position, velocity, attitude)


def nmea_measurement(sample: SensorSample, home: Home) -> Measurement:
    """What the autopilot measures from NMEA GGA + RMC (``--gps-nmea``) and the SITL's ATTITUDE."""
    t_ms = time_boot_ms(sample.t_s)
    reader = NmeaReader(home, NmeaFix())
    reader.feed("".join(sentences(sample.t_s, sample.position_ned_m, sample.velocity_ned_m_s, home)))
    vn, ve = reader.fix.velocity_ne_m_s
    attitude = attitude_from(attitude_fields(t_ms, sample.attitude_rad, sample.rates_rad_s))
    return Measurement(t_ms / 1000.0, reader.fix.position_ned_m, (vn, ve, 0.0), attitude)


def _mavlink_step(fc: FlightComputer | CompiledFlightComputer, m: Measurement, thrust_max_N: float):
    """The command as the SITL applies it after HIL_ACTUATOR_CONTROLS carried it (float32)."""
    cmd = fc.step(m)
    controls = actuators.sanitize(cmd.delta_left, cmd.delta_right, cmd.thrust_N / fc.config.thrust_max_N)
    (delta_a, _, thrust), _ = command_from_controls(actuators.hil_wire(controls), thrust_max_N)
    return delta_a, thrust


def _cross_track_before_control(path: Path, x: np.ndarray) -> float:
    return path.segments[0].project(x[0], x[1]).cross_track_m
