"""The full stack as a user runs it: ``ppf fly`` (two processes, MAVLink over UDP) against the
in-process flight on the same measurement path; logs that survive a kill; bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from fullstack import is_, running_stack
from mcap.reader import make_reader

from ppf.autopilot.flight import FlightConfig
from ppf.experiments import metrics
from ppf.experiments.scenarios import in_process_reference
from ppf.missions.examples import example_path
from ppf.missions.formats import load_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.protocol import topics
from ppf.protocol.ids import COMPANION
from ppf.sitl.model import default_params
from ppf.stack.client import GcsClient
from ppf.stack.summary import tracking, truth_arrays
from ppf.telemetry import read_log


def test_ppf_fly_reproduces_the_in_process_circle(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "ppf", "fly", "--duration", "250", "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    sitl_log = next(p for p in summary["logs"] if p.endswith("sitl.mcap"))
    full = truth_arrays(sitl_log)
    items, home = load_mission(example_path("circle"))
    ref, path = in_process_reference(items, home or DEFAULT_HOME, 250.0, ["1,2,0@200"])
    assert len(full["t_s"]) == len(ref["t_s"]) == 12500  # the wind step at 200 s, and 50 s after it
    # Same code on the same integers in the same order: the trajectories are bit-identical,
    # so the 1e-6 m bound is only a ceiling.
    diff = np.max(np.linalg.norm(full["states"][:, :3] - ref["states"][:, :3], axis=1))
    assert diff <= 1e-6
    # The summary's metrics are those of the truth trajectory, under the experiments' names.
    cfg = FlightConfig()
    measured = tracking(full, path, cfg.k_e_m, cfg.startup_delay_s)
    expected = metrics.compute(measured, default_params().thrust_max, 200.0)
    for key in (
        "lateral_max_after_wind_m", "altitude_settling_s", "altitude_settling_ref_s", "final_cross_track_m",
        "converged",
    ):  # fmt: skip
        assert summary["smc"][key] == expected[key]
    # The truth log has no altitude reference; the summary rebuilds the prefiltered one, which
    # is the flight computer's to within the 1 mm step MAVLink carries the altitude in.
    assert np.nanmax(np.abs(measured["alt_ref_m"] - ref["alt_ref_m"])) <= 1e-3
    assert all(os.path.exists(p) for p in summary["logs"] + summary["plots"])


def test_logs_open_with_the_standard_reader_and_survive_sigkill(tmp_path):
    with running_stack(tmp_path, ("--speedup", "1")) as stack, stack.client() as gcs:
        gcs.wait_sim_time(3.0)  # a few seconds of flight logged
        stack.kill("autopilot")
        # Where the autopilot listened, the SITL now re-sends its held tick once a second: the
        # same SYSTEM_TIME twice, so lockstep has stopped with the autopilot.
        with GcsClient(stack.autopilot_end, COMPANION) as listener:
            listener.speaking = False
            held = listener.wait_for(is_("SYSTEM_TIME"), timeout_s=10).time_boot_ms
            again = listener.wait_for(is_("SYSTEM_TIME"), timeout_s=10).time_boot_ms
        assert again == held
    killed = read_log(stack.autopilot_log)
    assert not killed.complete and killed.records
    stamps = [r.log_time_ns for r in killed.records]
    assert stamps == sorted(stamps)  # sim-time stamps are monotonic
    # The SITL (stopped cleanly with SIGTERM) has a complete log the standard reader opens; its
    # log times are Unix times, the flight's start (in the metadata) and the sim time.
    with open(stack.sitl_log, "rb") as f:
        reader = make_reader(f)
        epoch = int({m.name: m.metadata for m in reader.iter_metadata()}["ppf"]["start_epoch_ns"])
        truth = [m for _, c, m in reader.iter_messages() if c.topic == topics.SITL_TRUTH]
    last_tick_ns = truth[-1].log_time - epoch
    # The autopilot asked the vehicle for attitude and position at its control rate (20 ms).
    command_topic = topics.mavlink_topic(topics.VEHICLE_LINK, "in", "COMMAND_LONG")
    asked = [r.decoded for r in read_log(stack.sitl_log).records if r.topic == command_topic]
    assert {"command": 511, "param1": 30.0, "param2": 20000.0} in [
        {k: a[k] for k in ("command", "param1", "param2")} for a in asked
    ]
    assert last_tick_ns == held * 1_000_000  # the SITL's last tick is the one it held
    # At speedup 1 sim time runs no faster than wall time: what the kill lost is at most the
    # log's 0.5 s flush interval, and a tick.
    assert last_tick_ns - stamps[-1] <= 1_000_000_000


def test_ppf_fly_with_a_corrupted_mission_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text('{"fileType": "Plan", "mission": {"items": [ {"command": 16,', encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "ppf", "fly", str(bad), "--out", str(tmp_path)], capture_output=True, text=True
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.plan" in lines[0] and "Traceback" not in out.stderr


def test_bad_urls_are_one_line_errors():
    for cmd in (["autopilot", "--vehicle", "udp:nowhere"], ["sitl", "--link", "carrier-pigeon"]):
        out = subprocess.run([sys.executable, "-m", "ppf", *cmd], capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_the_summary_measures_the_wind_step_where_the_flight_has_it():
    from ppf.stack.fly import wind_step_time

    assert wind_step_time(["1,2,0@200"]) == 200.0 and wind_step_time(["0,0,0", "0,3,0@60"]) == 60.0
    assert wind_step_time([]) is None and wind_step_time(["1,2,0"]) is None  # a steady wind: no step
