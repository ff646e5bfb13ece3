"""The paper's scenarios (§4–5) as :class:`Scenario` values, and running them.

Shared set-up (paper §4.1): start at N = E = 0, h = 230 m, heading north, V_p = [8, 0, 1.5] m/s,
other states zero; controls zero for the first 20 s; reference altitude 160 m; 400 s; RK4 at
100 Hz; controller at 50 Hz unless stated.

- ``circle``: radius 120 m, centre 120 m east (the start lies on the circle, heading along
  it, clockwise); wind step [1, 2, 0] m/s NED at 200 s.
- ``s-path``: (0,0) → (300,0) → (300,300) → (600,300) (N, E in m), joined directly at two 90°
  corners turning opposite ways; no wind.
- ``hil``: the circle with the semi-physical rig's constraints: position, velocity and heading
  sampled at 1 Hz, the controller at 1 Hz, held between samples; optional GPS noise.
- ``monte-carlo``: the circle with wind, payload mass uniform in 76.5 kg ± 30 %, seeded
  (:mod:`experiments.montecarlo`).
- ``robust`` (beyond the paper): the circle in moderate Dryden turbulence, GPS at 1 Hz with
  1.5 m noise under 50 Hz control, over 10 seeds.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ppf.autopilot.flight import FlightConfig
from ppf.missions.geo import Home
from ppf.missions.geometry import Line, Path, circle_entry
from ppf.missions.model import MissionItem, mission_path
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.sensors import Sensors
from ppf.sitl.wind import DrydenTurbulence, StepWind, WindField, parse_wind

from . import metrics
from .runner import FlightSetup, SensorConfig, fly, mavlink_measurement, nmea_measurement

REFERENCE_ALT_M = 160.0
HIL_RATE_HZ = 1.0  # the paper's semi-physical rig: GPS and control at 1 Hz
CONTROLLERS = ("smc", "ladrc")
#: ``Scenario.actuators``: "realistic" is the model's actuators (docs/model.md §9: brake slew
#: 1/s, thrust lag 0.3 s and slew 300 N/s) and the flight computer's matching rate limits;
#: "ideal" is the paper's idealised plant: the commands act at once (no lag, no slew), and the
#: flight computer limits no command rate.
ACTUATORS = ("realistic", "ideal")
IDEAL_ACTUATOR_PARAMS = {
    "brake_slew_per_s": math.inf,  # Params: inf is no slew limit, 0 no lag
    "brake_lag_s": 0.0,
    "thrust_lag_s": 0.0,
    "thrust_slew_N_s": math.inf,
}

#: The paper's reported numbers (SMC, LADRC) where it gives them.
PAPER = {
    "circle": {"lateral_max_after_wind_m": (0.65, 0.97), "altitude_settling_s": (76.32, 89.47)},
    "s-path": {"lateral_settling_max_s": (54.38, 84.56), "altitude_settling_s": (79.45, 91.27)},
    "monte-carlo": {"lateral_max_after_wind_m": (6.0, None), "altitude_settling_s": ((73.52, 82.39), None)},
    "hil": {"altitude_overshoot_m": (5.62, None), "altitude_settling_s": (154.33, None)},
}


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    duration_s: float = 400.0
    wind_ned_m_s: tuple[float, float, float] | None = None
    wind_time_s: float = 200.0
    payload_mass_kg: float = 76.5
    control_rate_hz: float = 50.0
    sensor_rate_hz: float = 50.0
    gps_rate_hz: float | None = None  # None: with the other sensors
    gps_noise_m: float = 0.0
    turbulence: str | None = None  # Dryden intensity (light, moderate, severe), seeded by ``seed``
    seed: int = 0
    flight: FlightConfig = field(default_factory=FlightConfig)
    actuators: str = "realistic"  # one of ACTUATORS

    def setup(self, controller: str) -> FlightSetup:
        flight = replace(self.flight, controller=controller, control_rate_hz=self.control_rate_hz)
        wind: WindField | None = None
        if self.wind_ned_m_s is not None:
            wind = StepWind([(self.wind_time_s, self.wind_ned_m_s)])
        if self.turbulence is not None:
            # Its own stream of the seed (the GPS noise draws from the sensors' stream).
            rng = np.random.default_rng([self.seed, 1])
            gusts = DrydenTurbulence(rng, self.turbulence, altitude_m=REFERENCE_ALT_M)
            wind = gusts if wind is None else wind + gusts
        if self.actuators not in ACTUATORS:
            raise ValueError(f"actuators: must be realistic or ideal, got {self.actuators!r}")
        ideal = self.actuators == "ideal"
        if ideal:  # the channels' du_max = rate × dt is then inf: no command is rate-limited
            flight = replace(flight, brake_rate_per_s=math.inf, thrust_rate_N_s=math.inf)
        params = default_params(
            payload_mass_kg=self.payload_mass_kg, **(IDEAL_ACTUATOR_PARAMS if ideal else {})
        )
        sensors = SensorConfig(
            rate_hz=self.sensor_rate_hz,
            gps_rate_hz=self.gps_rate_hz,
            gps_noise_m=self.gps_noise_m,
            seed=self.seed,
        )
        return FlightSetup(self.path, PAPER_INITIAL_STATE, self.duration_s, flight, params, sensors, wind)

    def run(self, controller: str) -> tuple[dict, dict]:
        """Fly it; returns (metrics, log arrays)."""
        setup = self.setup(controller)
        log = fly(setup).arrays()
        wind_time = self.wind_time_s if self.wind_ned_m_s is not None else None
        return metrics.compute(log, setup.params.thrust_max, wind_time), log


def circle(radius_m: float = 120.0, center_ne: tuple[float, float] = (0.0, 120.0), **kw) -> Scenario:
    arc = circle_entry(center_ne, radius_m, True, REFERENCE_ALT_M, from_ne=(0.0, 0.0))
    kw.setdefault("wind_ned_m_s", (1.0, 2.0, 0.0))
    return Scenario("circle", Path((arc,)), **kw)


S_PATH_WAYPOINTS = ((0.0, 0.0), (300.0, 0.0), (300.0, 300.0), (600.0, 300.0))


def s_path(waypoints=S_PATH_WAYPOINTS, **kw) -> Scenario:
    legs = tuple(Line(a, b, REFERENCE_ALT_M, REFERENCE_ALT_M) for a, b in itertools.pairwise(waypoints))
    return Scenario("s-path", Path(legs), **kw)


def hil(gps_noise_m: float = 0.0, **kw) -> Scenario:
    base = circle(**kw)
    return replace(
        base, name="hil", control_rate_hz=HIL_RATE_HZ, sensor_rate_hz=HIL_RATE_HZ, gps_noise_m=gps_noise_m,
        flight=base.flight.for_rates(HIL_RATE_HZ),
    )  # fmt: skip


ROBUST_SEEDS = 10
ROBUST_GPS_RATE_HZ = 1.0
ROBUST_GPS_NOISE_M = 1.5


def robust(**kw) -> Scenario:
    """Beyond the paper: the circle (with its wind step) in moderate Dryden turbulence, the GPS at
    1 Hz with 1.5 m noise (1 σ) under 50 Hz control, on the gain set made for those rates. Flown
    for :data:`ROBUST_SEEDS` seeds (turbulence and noise), scored by RMS e_p."""
    base = circle(**kw)
    flight = base.flight.for_rates(base.control_rate_hz, ROBUST_GPS_RATE_HZ)
    return replace(
        base, name="robust", turbulence="moderate", gps_rate_hz=ROBUST_GPS_RATE_HZ,
        gps_noise_m=ROBUST_GPS_NOISE_M, flight=flight,
    )  # fmt: skip


BUILDERS = {"circle": circle, "s-path": s_path, "hil": hil, "robust": robust}


def in_process_reference(
    items: list[MissionItem],
    home: Home,
    duration_s: float,
    wind: list[str],
    controller: str = "smc",
    hil: bool = False,
    control_rate_hz: float | None = None,
) -> tuple[dict, Path]:
    """The flight ``ppf fly`` makes, in one process: the same model, sensors and flight computer,
    with the measurements quantised exactly as the full stack carries them (MAVLink, or NMEA
    for ``hil``: its GPS at 1 Hz, the control at ``control_rate_hz``, default 1 Hz); the per-tick
    log arrays and the path."""
    rate = control_rate_hz or (HIL_RATE_HZ if hil else FlightConfig().control_rate_hz)
    gps_rate = HIL_RATE_HZ if hil and rate != HIL_RATE_HZ else None
    sensors = SensorConfig(rate, gps_rate_hz=gps_rate)
    first = Sensors(sensors).sample(0.0, np.array(PAPER_INITIAL_STATE))
    measure = nmea_measurement if hil else mavlink_measurement
    path, _ = mission_path(items, home, start_ne=measure(first, home).position_ned_m[:2])
    flight = FlightConfig(controller=controller).for_rates(rate, gps_rate)  # as `ppf autopilot` chooses
    wind_field = parse_wind(wind) if wind else None
    setup = FlightSetup(
        path, PAPER_INITIAL_STATE, duration_s, flight, default_params(), sensors, wind_field,
        mavlink_home=home, nmea=hil,
    )  # fmt: skip
    return fly(setup).arrays(), path
