"""NMEA GPS: GGA + RMC from the SITL over a real serial line (a pty pair), read by the autopilot
as its only position source; corrupted sentences are counted and skipped."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
from fullstack import CIRCLE, ppf, running_stack

from ppf.autopilot.flight import FlightConfig
from ppf.experiments import metrics
from ppf.experiments.scenarios import in_process_reference
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.protocol import topics
from ppf.protocol.nmea import NmeaFix, NmeaReader
from ppf.protocol.nmea import sentences as nmea_sentences
from ppf.sitl.model import PAPER_INITIAL_STATE, default_params
from ppf.sitl.sensors import SensorConfig, Sensors
from ppf.stack.summary import tracking, truth_arrays
from ppf.telemetry import read_log


def _sample(offset_ne=(123.4, -56.7), t_s=7.5):
    x = np.array(PAPER_INITIAL_STATE, dtype=float)
    x[0:2] = offset_ne
    return Sensors(SensorConfig()).sample(t_s, x)


def sentences(sample, home, fix: bool = True) -> list[str]:
    return nmea_sentences(sample.t_s, sample.position_ned_m, sample.velocity_ned_m_s, home, fix)


def test_sentences_round_trip_to_millimetres_in_any_chunking():
    lines = sentences(_sample(), DEFAULT_HOME)
    assert lines[0].startswith("$GPGGA,120007.50,") and lines[1].startswith("$GPRMC,120007.50,A,")
    reader = NmeaReader(DEFAULT_HOME, NmeaFix())
    text = "".join(lines)
    fixes = sum(reader.feed(text[i : i + 7]) for i in range(0, len(text), 7))
    assert fixes == 1 and reader.sentences == 2 and reader.checksum_errors == 0
    n, e, d = reader.fix.position_ned_m
    # 6 decimals of minutes: 1.85e-3 m in latitude, ~1.2e-3 m in longitude at 49°; altitude in mm.
    assert abs(n - 123.4) < 2e-3 and abs(e + 56.7) < 2e-3 and abs(d + 230.0) < 1e-3
    vn, ve = reader.fix.velocity_ne_m_s
    assert math.hypot(vn - 8.0, ve) < 1e-3  # speed in 0.001 kn (0.5 mm/s)


def test_a_repeated_burst_is_not_a_new_epoch():
    """A held lockstep tick repeats its burst byte for byte: the repeat must not count as the next
    tick's fix, or that tick would be stepped on the old position."""
    reader = NmeaReader(DEFAULT_HOME, NmeaFix())
    first = "".join(sentences(_sample(t_s=7.0), DEFAULT_HOME))
    reader.feed(first + first)
    assert reader.epochs == 1 and reader.sentences == 4
    reader.feed("".join(sentences(_sample(t_s=8.0), DEFAULT_HOME)))
    assert reader.epochs == 2


def test_no_position_about_a_guessed_home():
    """A GGA before the vehicle's home gives no position, and a home that arrives between a GGA
    and its RMC does not make the GGA's position (about no home, or the old one) current."""
    from ppf.missions.geo import Home

    gga, rmc = sentences(_sample(), DEFAULT_HOME)
    reader = NmeaReader(None, NmeaFix())
    reader.feed(gga)
    assert reader.fix.position_ned_m is None and reader.fix.quality == 1
    reader.set_home(DEFAULT_HOME)
    reader.feed(rmc)
    assert reader.fix.position_ned_m is None and reader.fix.velocity_ne_m_s is not None
    reader.feed(gga)
    n, e, _ = reader.fix.position_ned_m
    assert abs(n - 123.4) < 2e-3 and abs(e + 56.7) < 2e-3
    reader.set_home(Home(49.2, 8.7, 110.0))  # a new home: the old position is about the old one
    assert reader.fix.position_ned_m is None


def test_bad_checksums_and_garbage_are_counted_and_skipped():
    reader = NmeaReader(DEFAULT_HOME, NmeaFix())
    good = sentences(_sample(), DEFAULT_HOME)
    broken = good[0][:20] + ("1" if good[0][20] != "1" else "2") + good[0][21:]
    assert reader.feed(broken + "$GPGGA,nonsense\r\n" + "x" * 2000 + "\n" + good[0]) == 1
    # The flipped digit and the checksum-less line are both refused (pynmea2 demands a checksum).
    assert reader.checksum_errors + reader.parse_errors == 2 and reader.sentences == 1
    no_fix = NmeaReader(DEFAULT_HOME, NmeaFix())
    assert no_fix.feed("".join(sentences(_sample(), DEFAULT_HOME, fix=False))) == 0
    assert no_fix.fix.quality == 0 and no_fix.fix.position_ned_m is None


def test_the_autopilot_flies_on_nmea_over_a_serial_line(tmp_path):
    sitl_args = ("--speedup", "0", "--duration", "30", "--nmea-corrupt", "0.3")
    with running_stack(tmp_path, sitl_args, nmea_baud=115200) as s, s.client() as gcs:
        gcs.connect()
        gcs.upload(CIRCLE)
        gcs.start_mission()  # accepted once the first NMEA fix gives a position
        gcs.until(lambda: s.procs["sitl"].poll() is not None, 120.0, "the end of the flight")
        assert s.procs["sitl"].returncode == 0
        skipped = gcs.wait_text("bad sentences skipped")
    assert skipped.startswith("NMEA:")
    internals = [
        r.decoded for r in read_log(s.autopilot_log).records if r.topic == topics.AUTOPILOT_INTERNALS
    ]
    last = internals[-1]
    assert last["nmea_sentences"] >= 20  # ~2 per second of sim time, 30 % of them corrupted
    assert last["nmea_checksum_errors"] >= 1
    assert all(math.isfinite(r["cross_track_m"]) for r in internals[-100:])


@pytest.mark.timeout(300)
def test_ppf_fly_hil_is_the_in_process_semi_physical_run(tmp_path):
    """The paper's semi-physical configuration on the full stack: 1 Hz GPS as NMEA over a
    115200-baud pty, 1 Hz control. Each lockstep tick waits for its NMEA fix, so the flight is
    the in-process one on the same NMEA quantisation, bit for bit, and so are its metrics."""
    out = subprocess.run(
        ppf("fly", "--hil", "--out", str(tmp_path), "--json"), capture_output=True, text=True, timeout=240
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    full = truth_arrays(next(p for p in summary["logs"] if p.endswith("sitl.mcap")))
    items, home = load_mission(example_path("circle"))
    ref, path = in_process_reference(items, home or DEFAULT_HOME, 400.0, ["1,2,0@200"], hil=True)
    assert len(full["t_s"]) == len(ref["t_s"]) == 400  # one tick a second
    assert np.array_equal(full["states"], ref["states"])
    cfg = FlightConfig()
    expected = metrics.compute(
        tracking(full, path, cfg.k_e_m, cfg.startup_delay_s), default_params().thrust_max, 200.0
    )
    assert summary["smc"]["lateral_max_after_wind_m"] == expected["lateral_max_after_wind_m"]
    internals = [
        r.decoded
        for r in read_log(next(p for p in summary["logs"] if p.endswith("autopilot.mcap"))).records
        if r.topic == topics.AUTOPILOT_INTERNALS
    ]
    assert internals[-1]["nmea_sentences"] >= 2 * 399  # GGA + RMC each second


@pytest.mark.timeout(300)
def test_ppf_fly_hil_with_an_imu_is_the_in_process_multi_rate_run(tmp_path):
    """The rig with an IMU: attitude and control at 50 Hz, the GPS still 1 Hz NMEA. Between fixes
    the autopilot sees a held position with its age, and its observer predicts (the 50hz-gps1hz
    gain set); the flight is the in-process one with the GPS at 1 Hz, bit for bit (30 s: the
    multi-rate observers run from the first fix, and control from 20 s)."""
    out = subprocess.run(
        ppf("fly", "--hil", "--control-rate", "50", "--duration", "30", "--out", str(tmp_path), "--json"),
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    full = truth_arrays(next(p for p in summary["logs"] if p.endswith("sitl.mcap")))
    items, home = load_mission(example_path("circle"))
    ref, _ = in_process_reference(items, home or DEFAULT_HOME, 30.0, [], hil=True, control_rate_hz=50.0)
    assert len(full["t_s"]) == len(ref["t_s"]) == 1500  # 50 ticks a second
    assert np.array_equal(full["states"], ref["states"])
