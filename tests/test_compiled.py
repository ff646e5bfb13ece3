"""The compiled flight computer and the compiled in-process loop against the readable reference.

The issue's bound is 1e-9 in every output over whole flights; measured, the two agree to the bit
(the compiled step follows the reference's floating-point operations one for one, and both take
√(x²+y²) where CPython's ``math.hypot`` and the C library's would differ in the last bit). The
tests hold the bound, not the bit, so a compiler or libm that rounds one operation differently
still passes while a real difference (a wrong term, a missed branch) fails by far more.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppf.autopilot.compiled import FLIGHT_COMPUTER_ENV, CompiledFlightComputer, make_flight_computer
from ppf.autopilot.flight import FlightComputer, FlightConfig, Measurement, Mode
from ppf.experiments import scenarios
from ppf.experiments.loop import can_fly
from ppf.experiments.runner import FlightSetup, fly
from ppf.missions.examples import s_path_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.missions.geometry import Line, Path
from ppf.sitl.model import PAPER_INITIAL_STATE, Simulator, default_params
from ppf.sitl.model.dynamics import velocity_ned_of
from ppf.sitl.wind import ConstantWind, DrydenTurbulence, Gust1Cos, ShearWind, StepWind

TOLERANCE = 1e-9  # the bound on every output (measured: 0, see the module docstring)


def _assert_same_flight(setup: FlightSetup) -> None:
    reference = fly(replace(setup, reference_fc=True))
    compiled = fly(replace(setup, reference_fc=False))
    a, b = reference.arrays(), compiled.arrays()
    for key in a:
        assert a[key].shape == b[key].shape, key
        np.testing.assert_allclose(
            b[key].astype(float), a[key].astype(float), rtol=0, atol=TOLERANCE, err_msg=key
        )
    for key, value in reference.final_internals.items():
        assert compiled.final_internals[key] == pytest.approx(value, rel=0, abs=TOLERANCE, nan_ok=True), key


def _short(scenario: scenarios.Scenario, controller: str, duration_s: float) -> FlightSetup:
    return replace(scenario.setup(controller), duration_s=duration_s)


def test_the_circle_with_its_wind_step_is_the_references():
    _assert_same_flight(scenarios.circle().setup("smc"))  # 400 s, the step at 200 s, compiled loop


def test_the_s_path_is_the_references():
    # Past both corners (at ~110 s and ~220 s), LADRC: the other law, the segment switches.
    _assert_same_flight(_short(scenarios.s_path(), "ladrc", 250.0))


def test_the_1hz_rig_in_process_and_over_nmea_is_the_references():
    setup = scenarios.hil().setup("smc")  # 1 Hz control and sensors: the compiled loop
    _assert_same_flight(setup)
    # As ``ppf fly --hil`` carries it (NMEA and MAVLink quantisation): the Python loop.
    over_nmea = replace(setup, duration_s=150.0, mavlink_home=DEFAULT_HOME, nmea=True)
    assert can_fly(setup) and not can_fly(over_nmea)
    _assert_same_flight(over_nmea)


def test_noise_turbulence_and_a_slow_gps_are_the_references():
    # robust: seeded GPS noise, Dryden turbulence, 1 Hz GPS under 50 Hz control.
    _assert_same_flight(_short(scenarios.robust(), "smc", 120.0))


def test_the_failsafes_are_the_references():
    """GPS outages (one from the start, one in flight: the GPS failsafe and its recovery) and
    an altitude floor above the flight (the floor failsafe's full thrust and hysteresis)."""
    setup = _short(scenarios.circle(), "smc", 120.0)
    flight = replace(setup.flight, fs_alt_floor_m=158.0, fs_alt_hysteresis_m=1.0)
    _assert_same_flight(replace(setup, flight=flight, gps_outages=((0.0, 3.0), (40.0, 47.0))))


def test_a_wind_that_depends_on_position_flies_the_python_loop_the_same():
    setup = replace(_short(scenarios.circle(), "smc", 60.0), wind=ShearWind((1.0, 2.0, 0.0)))
    assert not can_fly(setup)
    _assert_same_flight(setup)


def test_every_wind_samples_as_it_is_called():
    times = (np.arange(3000)[:, None] * 2 + np.arange(2)[None, :]).ravel() * 0.01
    fields = [
        ConstantWind((1.0, 2.0, 0.0)),
        StepWind([(20.0, (1.0, 2.0, 0.0)), (10.0, (0.0, 1.0, 0.0))]),
        StepWind([(20.0, (1.0, 2.0, 0.0))], ramp_tau_s=3.0),
        Gust1Cos(10.0, 5.0, (1.0, 0.0, 0.5)) + StepWind([(5.0, (1.0, 1.0, 1.0))]),
    ]
    for field in fields:
        called = np.array([field(t, np.zeros(3)) for t in times])
        assert np.array_equal(field.sample(times, np.zeros(3)), called), field
    # Dryden: a fresh field sampled at once equals one called step by step, from the same seed.
    called = np.array([DrydenTurbulence(np.random.default_rng(1), "moderate")(t, None) for t in [0.0]])
    one = DrydenTurbulence(np.random.default_rng(1), "moderate")
    by_calls = np.array([one(t, None) for t in times])
    at_once = DrydenTurbulence(np.random.default_rng(1), "moderate").sample(times, None)
    assert np.array_equal(at_once, by_calls) and np.array_equal(at_once[:1], called)


def _measure(t_s: float, x: np.ndarray, **changes) -> Measurement:
    v = x.tolist()
    m = Measurement(t_s, (v[0], v[1], v[2]), velocity_ned_of(v), (v[3], v[4], v[5]))
    return m._replace(**changes)


def test_every_operation_a_ground_station_can_ask_gives_the_same_computer():
    """Both computers flown side by side on the same measurements, through what the autopilot
    does to a flight computer between ticks: a mission that ends in a hold made inside the
    compiled step, a parameter change, RTL, HOLD, a mission started at item 1, a non-finite
    measurement, a GPS loss and its return, a mission cleared in flight, a reboot. Every tick,
    every output is compared: the command, the mode, the mission item, the events and the items
    reached, the guidance and the internals."""
    line = Path((Line((0.0, 0.0), (120.0, 0.0), 160.0, 160.0),))
    cfg = FlightConfig(startup_delay_s=2.0)
    ref, fast = FlightComputer(cfg, line), CompiledFlightComputer(cfg, line)
    sim = Simulator(default_params(), np.array(PAPER_INITIAL_STATE))
    t_offset = 0.0
    said: list[str] = []
    for k in range(60 * 50):
        t = round(sim.t_s - t_offset, 10)
        m = _measure(t, sim.x)
        if k == 1500:
            m = m._replace(position_ned_m=(math.nan, 0.0, -150.0))
        if 1800 <= k < 2000:  # no fix for 4 s: the GPS failsafe, then its end
            m = m._replace(gps_fix=1, position_age_s=0.02 * (k - 1799))
        operations = {
            600: ("reconfigure", replace(cfg, k_e_m=25.0, controller="ladrc")),
            800: ("set_mode", Mode.RTL, m),
            1000: ("set_mode", Mode.HOLD, m),
            1200: ("start_mission", s_path_mission(), DEFAULT_HOME, 1, m),
            2200: ("set_mission", None),
            2300: ("set_mode", Mode.HOLD, m),
            2500: ("reboot",),
        }
        if k in operations:
            name, *args = operations[k]
            getattr(ref, name)(*args)
            getattr(fast, name)(*args)
            if name == "reboot":
                t_offset = sim.t_s  # the vehicle's clock starts again at 0
                continue
        a, b = ref.step(m), fast.step(m)
        assert b == pytest.approx(a, rel=0, abs=TOLERANCE), (k, a, b)
        assert (fast.mode, fast.mission_item, fast.mission_done) == (
            ref.mode,
            ref.mission_item,
            ref.mission_done,
        )
        assert fast.failsafes.gps_lost == ref.failsafes.gps_lost
        events_ref, events_fast = ref.pop_events(), fast.pop_events()
        assert [e[1:] for e in events_fast] == [e[1:] for e in events_ref], k
        said += [text for _, _, text in events_ref]
        assert fast.pop_reached() == ref.pop_reached()
        assert (fast.last_guidance is None) == (ref.last_guidance is None)
        for key, value in ref.internals().items():
            assert fast.internals()[key] == pytest.approx(value, rel=0, abs=TOLERANCE, nan_ok=True), (k, key)
        sim.hold((a.delta_a, 0.0, min(a.thrust_N, default_params().thrust_max)), 2)
    # The flight went through what it was meant to.
    for text in ("mission complete: holding", "mission started at item 1", "not finite", "GPS lost",
                 "GPS back", "no mission loaded"):  # fmt: skip
        assert any(text in line for line in said), (text, said)
    assert ref.mode is Mode.HOLD


def test_the_choice_of_flight_computer(monkeypatch):
    monkeypatch.delenv(FLIGHT_COMPUTER_ENV, raising=False)
    assert isinstance(make_flight_computer(), CompiledFlightComputer)
    assert type(make_flight_computer(reference=True)) is FlightComputer
    monkeypatch.setenv(FLIGHT_COMPUTER_ENV, "reference")
    assert type(make_flight_computer()) is FlightComputer
    monkeypatch.setenv(FLIGHT_COMPUTER_ENV, "fast")
    with pytest.raises(ValueError, match="compiled or reference"):
        make_flight_computer()
