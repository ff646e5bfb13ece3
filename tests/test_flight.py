"""The flight computer in closed loop with the model (in-process), and its mode logic."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppf.autopilot.compiled import CompiledFlightComputer
from ppf.autopilot.flight import NEUTRAL, FlightComputer, FlightConfig, Measurement, Mode
from ppf.experiments.runner import FlightSetup, fly
from ppf.missions.geometry import Line, Path
from ppf.protocol.dialect import mavlink
from ppf.protocol.results import Refused
from ppf.sitl.model import PAPER_INITIAL_STATE

X0 = PAPER_INITIAL_STATE
# A line 30 m to the east of the start, flown north, at 160 m.
OFFSET_LINE = Path((Line((0.0, 30.0), (5000.0, 30.0), 160.0, 160.0),))


# The flight computer's own rules hold for the reference and for the compiled one alike.
both_computers = pytest.mark.parametrize("computer", [FlightComputer, CompiledFlightComputer])


@pytest.fixture(scope="module")
def smc_flight():
    return fly(FlightSetup(OFFSET_LINE, X0, 160.0)).arrays()


def test_zero_inputs_for_the_first_20_s(smc_flight):
    t, u = smc_flight["t_s"], smc_flight["commands"]
    assert np.all(u[t < 20.0 - 1e-9] == 0.0)
    assert np.any(u[(t >= 20.0) & (t < 21.0), 2] > 0.0)  # then the thrust channel acts


@pytest.mark.parametrize("controller", ["smc", "ladrc"])
def test_converges_onto_an_offset_line_and_altitude(controller, smc_flight):
    a = (
        smc_flight
        if controller == "smc"
        else fly(
            FlightSetup(OFFSET_LINE, X0, 160.0, flight=replace(FlightConfig(), controller=controller))
        ).arrays()
    )
    t, e, h = a["t_s"], a["cross_track_m"], -a["states"][:, 2]
    assert abs(e[0]) == pytest.approx(30.0)
    late = t > 120.0
    assert np.max(np.abs(e[late])) < 1.0  # the paper's 1 m lateral band (metrics.LATERAL_BAND_M)
    assert np.max(np.abs(h[late] - 160.0)) < 1.4


def test_same_inputs_same_trajectory_bit_for_bit(smc_flight):
    again = fly(FlightSetup(OFFSET_LINE, X0, 160.0)).arrays()
    assert np.array_equal(again["states"], smc_flight["states"])


def _m(t=30.0, pos=(0.0, 0.0, -200.0), vel=(8.0, 0.0, 1.5)):
    return Measurement(t, pos, vel, (0.0, 0.0, 0.0))


@both_computers
def test_bad_measurement_gives_neutral_command_and_an_event(computer):
    fc = computer(FlightConfig(startup_delay_s=0.0), OFFSET_LINE)
    assert fc.step(_m(pos=(math.nan, 0.0, -200.0))) == NEUTRAL
    assert "not finite" in fc.events[-1][2]
    cmd = fc.step(_m())
    assert 0.0 <= cmd.delta_left <= 1.0 and 0.0 <= cmd.delta_right <= 1.0 and cmd.thrust_N >= 0.0


@both_computers
def test_modes(computer):
    fc = computer(FlightConfig(startup_delay_s=0.0))
    assert fc.mode is Mode.IDLE and fc.step(_m()) == NEUTRAL
    with pytest.raises(Refused, match="no mission") as refused:
        fc.set_mode(Mode.AUTO)
    assert refused.value.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    fc.set_mode(Mode.HOLD, _m())
    fc.step(_m(t=30.02))
    g = fc.last_guidance
    assert g is not None and abs(g.cross_track_m) < 1e-6  # the hold circle starts under the vehicle


@both_computers
def test_clearing_the_mission_in_flight_goes_idle_without_an_error(computer):
    fc = computer(FlightConfig(startup_delay_s=0.0), OFFSET_LINE)
    fc.step(_m())
    fc.set_mission(None)
    assert fc.step(_m(t=30.02)) == NEUTRAL and fc.mode is Mode.IDLE
    assert "no mission" in fc.events[-1][2]


def test_config_validation():
    with pytest.raises(ValueError, match="controller"):
        FlightConfig(controller="pid")
    with pytest.raises(ValueError, match="k_e_m"):
        FlightConfig(k_e_m=0.0)
    assert FlightConfig.as_printed().lateral.smc.law == "paper"


def test_wind_estimate_and_wind_triangle_crab():
    """On a circle in a steady (1, 2) m/s wind the low-passed wind estimate converges to it.
    Tolerance 0.4 m/s: the estimate assumes the nominal airspeed (7.9 m/s); the true one differs
    by a few percent with thrust and bank, an error of that size along the heading that the
    circle averages only partly."""
    from ppf.experiments.scenarios import circle

    sc = circle(wind_time_s=0.0, duration_s=300.0)
    flight = replace(sc.flight, crab_source="wind", crab_rate_compensation=True)
    log = fly(replace(sc.setup("smc"), flight=flight))
    wn, we = log.final_internals["wind_n_m_s"], log.final_internals["wind_e_m_s"]
    assert math.hypot(wn - 1.0, we - 2.0) < 0.4
    e_p = np.asarray(log.cross_track_m)
    assert np.max(np.abs(e_p[np.asarray(log.t_s) > 200.0])) < 1.0  # and the track is held


def test_crab_source_is_validated():
    with pytest.raises(ValueError, match="crab_source"):
        FlightConfig(crab_source="guess")
    with pytest.raises(ValueError, match="wind_filter_s"):
        FlightConfig(wind_filter_s=0.0)


def test_an_in_process_flight_flies_the_gps_failsafe(smc_flight):
    """The failsafes are the flight computer's, so an in-process run flies them: a 10 s outage
    at 60 s holds the position (no fix, growing age); 2 s after the last fix the command is
    neutral brakes and FS_THR_LEVEL, and with the first fix back the controllers fly on."""
    log = fly(FlightSetup(OFFSET_LINE, X0, 160.0, gps_outages=((60.0, 70.0),)))
    a = log.arrays()
    t, u = a["t_s"], a["commands"]
    # Lost when the last fix (the tick before 60 s) is more than FS_GPS_TIMEOUT (2 s) old.
    failsafe = (t > 62.0 + 1e-9) & (t < 70.0 - 1e-9)
    assert np.all(u[failsafe, 0] == 0.0) and np.all(u[failsafe, 2] == 150.0)
    assert not np.all(u[(t > 59.0) & (t < 60.0), 2] == 150.0)  # the controllers until the outage
    after = (t > 70.0) & (t < 80.0)
    assert len(np.unique(u[after, 0])) > 10  # they steer again from the first fix back
    # Up to the outage the flight is the one without it, to the bit.
    before = t < 60.0 - 1e-9
    assert np.array_equal(a["states"][before], smc_flight["states"][before])
    # Drifted off on neutral brakes (3.6 m after the outage), it is back on the line within the
    # paper's 1 m lateral band (metrics.LATERAL_BAND_M) 60 s later, as the flight without it is.
    late = t > 130.0
    assert np.max(np.abs(a["cross_track_m"][late])) < 1.0


@both_computers
def test_whatever_the_measurement_the_computer_answers_and_a_reboot_keeps_a_gps_loss(computer):
    fc = computer(FlightConfig(startup_delay_s=0.0), OFFSET_LINE)
    for k in range(5):
        fc.step(_m(t=30.0 + 0.02 * k))
    assert fc.step(_m(t=math.nan)) == NEUTRAL  # no time: neutral, and said
    assert "not finite" in fc.events[-1][2]
    stale = Measurement(30.2, (0.0, 0.0, -200.0), (8.0, 0.0, 1.5), (0.0, 0.0, 0.0), 3, math.inf)
    fc.step(stale)  # a position of unknown age is a stale one: never fresh, never a crash
    lost = None
    for k in range(200):  # 4 s without a fix: lost after FS_GPS_TIMEOUT
        lost = fc.step(_m(t=30.3 + 0.02 * k)._replace(gps_fix=1, position_age_s=0.02 * k))
    assert fc.failsafes.gps_lost and lost == (0.0, 0.0, 150.0)
    fc.reboot()  # the vehicle rebooted meanwhile: its clock starts again
    fc.pop_events()
    for k in range(5):
        fc.step(_m(t=0.02 * k))
    assert not fc.failsafes.gps_lost
    assert any("GPS back" in text for _, _, text in fc.pop_events())  # said after the reboot too


def test_an_outage_from_the_start_gives_no_measurement_in_process():
    """As over MAVLink, where the vehicle has no position yet: neutral, the computer not stepped."""
    a = fly(FlightSetup(OFFSET_LINE, X0, 40.0, flight=FlightConfig(startup_delay_s=0.0),
                        gps_outages=((0.0, 10.0),))).arrays()  # fmt: skip
    t, u = a["t_s"], a["commands"]
    assert np.all(u[t < 10.0 - 1e-9] == 0.0) and np.any(u[t > 10.0] != 0.0)


def test_gain_sets_load_whole_and_are_chosen_by_rate(tmp_path):
    """GAIN_SET loads a set's gains into both channels; a parameters file restores the set and
    then the edits made to it (GAIN_SET comes before the LAT_/ALT_ values); the autopilot's
    rates choose the set unless the parameters already hold it."""
    from ppf.autopilot.config import GAIN_SETS, gain_set_for
    from ppf.autopilot.params import Parameters

    assert (gain_set_for(50.0), gain_set_for(1.0), gain_set_for(50.0, 1.0)) == ("50hz", "1hz", "50hz-gps1hz")
    assert FlightConfig().lateral == GAIN_SETS["50hz"].lateral  # the defaults are the 50 Hz set
    params = Parameters(path=tmp_path / "params.json")
    params.set("GAIN_SET", 1.0)
    assert params.config.longitudinal == GAIN_SETS["1hz"].longitudinal
    params.set("ALT_C0", 0.7)  # an edit to the loaded set
    params.save()
    again = Parameters(path=tmp_path / "params.json")
    assert again.config.gain_set == "1hz" and again.value("ALT_C0") == pytest.approx(0.7)
    assert again.for_rates(1.0) is None  # already the 1 Hz set: its edit stays
    assert again.value("ALT_C0") == pytest.approx(0.7)
    assert "50hz" in (again.for_rates(50.0) or "")  # another rate: that rate's set, for this run
    assert again.config.longitudinal == GAIN_SETS["50hz"].longitudinal
