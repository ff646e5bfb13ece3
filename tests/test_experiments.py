"""The paper's scenarios in-process: metric definitions, determinism, the CLI contract, and the
Monte-Carlo executors (local processes and a dask LocalCluster)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from ppf.experiments import metrics, montecarlo
from ppf.experiments.scenarios import circle, s_path


def test_settling_time_definition():
    t = np.arange(0.0, 100.0, 1.0)
    err = np.where(t < 40, 10.0, 0.5)
    err[60] = 2.0  # one late excursion resets it
    assert metrics.settling_time(t, err, 1.4) == 61.0
    assert metrics.settling_time(t, err, 1.4, until=55.0) == 40.0
    assert math.isnan(metrics.settling_time(t, np.full_like(t, 5.0), 1.4))


def test_overshoot_and_corner_settling():
    t = np.arange(0.0, 10.0, 1.0)
    h = np.array([200, 180, 165, 160, 157, 158, 159.5, 160, 160, 160.0])
    assert metrics.altitude_overshoot(t, h, np.full_like(h, 160.0)) == pytest.approx(3.0)
    seg = np.array([0, 0, 1, 1, 1, 1, 2, 2, 2, 2])
    e = np.array([0, 0, 9, 3, 0.5, 0.2, 8, 2, 1.5, 0.1])
    assert metrics.corner_settling(t, e, seg) == [2.0, 3.0]


@pytest.fixture(scope="module")
def short_circle():
    """The circle to 260 s: the wind step at 200 s and a minute after it."""
    return replace(circle(), duration_s=260.0)


def test_same_seed_same_metrics_and_metrics_follow_the_trajectory(short_circle):
    a, log_a = short_circle.run("smc")
    b, _ = short_circle.run("smc")
    assert a == b
    heavier, log_h = replace(short_circle, payload_mass_kg=95.0).run("smc")
    assert not np.array_equal(log_a["states"], log_h["states"])
    assert heavier["lateral_max_after_wind_m"] != a["lateral_max_after_wind_m"]
    assert heavier["altitude_settling_s"] != a["altitude_settling_s"]


def test_circle_metrics_are_computed_from_the_track(short_circle):
    m, log = short_circle.run("smc")
    t, e = log["t_s"], log["cross_track_m"]
    assert m["lateral_max_after_wind_m"] == pytest.approx(np.max(np.abs(e[t >= 200.0])))
    assert 0.0 < m["lateral_max_before_wind_m"] < m["lateral_max_after_wind_m"]
    assert 40.0 < m["altitude_settling_s"] < 120.0
    assert m["saturation_fraction_lateral"] <= 0.05  # no limit cycle


def test_s_path_corners_settle():
    m, _ = s_path().run("smc")
    assert len(m["lateral_settling_s"]) == 2
    # Each corner settles within its own leg: the mission ends (~126 s) and is measured to there.
    assert all(0.0 < s < 100.0 for s in m["lateral_settling_s"])
    assert 100.0 < m["mission_complete_s"] < 150.0
    assert m["final_altitude_error_m"] <= metrics.ALT_BAND_M
    # The hold circle after it is tracked (RMS 0.6 m; its peak is the entry, ~4 m). Convergence
    # is not asserted: the rule needs a steady last 100 s, and this mission's hold the second
    # corner and the descent, so it is judged not converged.
    assert m["loiter_rms_cross_track_m"] < 1.0
    assert m["saturation_fraction_lateral"] <= 0.05


def test_monte_carlo_masses_are_seeded_and_in_range():
    a, b = montecarlo.masses(50, 3), montecarlo.masses(50, 3)
    assert a == b and a != montecarlo.masses(50, 4)
    assert all(76.5 * 0.7 <= m <= 76.5 * 1.3 for m in a)


def test_monte_carlo_local_pool_equals_serial_and_dask(short_circle):
    serial = montecarlo.run("smc", runs=3, seed=1, workers=1, base=short_circle, progress=False)
    pooled = montecarlo.run("smc", runs=3, seed=1, workers=2, base=short_circle, progress=False)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "_series"} for r in rs]  # noqa: E731
    assert strip(serial) == strip(pooled)
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cl:
        on_cluster = montecarlo.run("smc", runs=3, seed=1, scheduler=cl.scheduler_address, base=short_circle)
    assert strip(on_cluster) == strip(serial)
    assert [r["payload_mass_kg"] for r in serial] == montecarlo.masses(3, 1)


def ppf(*args):
    return subprocess.run([sys.executable, "-m", "ppf", *args], capture_output=True, text=True, timeout=600)


def test_experiment_cli_json_and_report(tmp_path):
    """The S-path, for the command line's contract: the circle's extras (its design-choice
    variants and the wind-step bound) are flown by their own tests below."""
    out = ppf(
        "experiment", "s-path", "--controller", "smc", "--duration", "150", "--json", "--out", str(tmp_path)
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) == {"smc"} and data["smc"]["rms_cross_track_m"] > 0
    assert json.loads((tmp_path / "metrics.json").read_text()) == data
    report = (tmp_path / "report.md").read_text()
    assert "paper SMC" in report and "Unit interpretation" in report and "law as printed" in report
    for fig in ("s-path_track.png", "s-path_lateral.png", "s-path_altitude.png"):
        assert (tmp_path / fig).stat().st_size > 10_000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["experiment", "circle", "--wind", "1,2"], "--wind"),
        (["experiment", "circle", "--duration", "-1"], "--duration"),
        (["experiment", "s-path", "--radius", "50"], "--radius"),
        (["experiment", "circle", "--actuators", "fast"], "--actuators"),
        (["experiment", "circle", "--gps-rate", "100"], "--gps-rate"),
        (["experiment", "monte-carlo", "--runs", "0"], "--runs"),
        (["experiment", "monte-carlo", "--runs", "1", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
    ],
)
def test_experiment_cli_errors_are_one_line(args, message):
    out = ppf(*args)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


@pytest.fixture(scope="module")
def bound_both():
    """Both controllers' bounds on a 3 s horizon in 0.5 s pieces (6 pieces, one random start,
    the flight ending with the horizon): the mechanics at a few seconds' cost; the full
    20 s horizon in 0.25 s pieces is minutes (docs/control.md §14)."""
    from ppf.experiments.bound import Search, wind_step_bound

    scenario = replace(circle(), duration_s=203.0)
    kw = {"search": Search(horizon_s=3.0, piece_s=0.5, starts=1), "seed": 3}
    return scenario, kw, wind_step_bound(scenario, ("smc", "ladrc"), **kw)


def test_wind_step_bound_is_per_controller_and_below_what_each_flies(bound_both):
    """Each controller's bound is found from its own state at the step, and cannot exceed what
    it flew from there: its own schedule, replayed open-loop per tick, is a candidate and
    reproduces the flight exactly (the same RK4 steps), so bound ≤ flown by construction over
    the horizon; the optimiser, knowing the wind, must do strictly better."""
    scenario, _, r = bound_both
    assert set(r["controllers"]) == {"smc", "ladrc"} and r["actuators"] == "realistic"
    smc, ladrc = r["controllers"]["smc"], r["controllers"]["ladrc"]
    assert smc["delta_a_at_step"] != ladrc["delta_a_at_step"]  # two states, two problems
    for c, b in r["controllers"].items():
        _, log = scenario.run(c)
        e = np.abs(log["cross_track_m"][log["t_s"] >= scenario.wind_time_s])
        assert b["lateral_max_in_horizon_m"] == e.max()  # the replay is the flight, bit for bit
        assert 0.0 < b["bound_lateral_max_after_wind_m"] < b["lateral_max_after_wind_m"]
        assert b["ratio_to_bound"] == b["lateral_max_after_wind_m"] / b["bound_lateral_max_after_wind_m"]
        assert [s["start"] for s in b["starts"]] == ["flown", "hold", "crab brake 1 s", "crab brake 2 s",
                                                     "random 1"]  # fmt: skip
        assert min(s["found_m"] for s in b["starts"]) == b["bound_lateral_max_after_wind_m"]
        assert all(s["found_m"] <= s["start_m"] for s in b["starts"])
        assert len(b["best_delta_a"]) == 6 and max(map(abs, b["best_delta_a"])) <= 1.0


def test_wind_step_bound_is_deterministic_and_reported(bound_both):
    """The same seed gives the same numbers, whichever controllers are computed with it."""
    from ppf.experiments.bound import wind_step_bound
    from ppf.experiments.report import render

    scenario, kw, r = bound_both
    again = wind_step_bound(scenario, ("ladrc",), **kw)
    assert again["controllers"]["ladrc"] == r["controllers"]["ladrc"]
    report = render({"circle": {"smc": {}}}, bound=r)
    assert "wind-bound" in report
    for c, b in r["controllers"].items():
        assert f"{c.upper()}: " in report and f"{b['ratio_to_bound']:.2f}× its bound" in report


def test_ideal_actuators_act_at_once():
    """``actuators="ideal"``: the model's brake and thrust follow the command within one step,
    and the flight computer no longer rate-limits it (at control start the SMC's brake command
    jumps by far more than the realistic 1/s × 20 ms = 0.02 per tick)."""
    from ppf.experiments.runner import fly
    from ppf.sitl.model import Simulator

    tick_limit = 1.0 * 0.02  # FlightConfig.brake_rate_per_s × the 50 Hz tick
    short = replace(circle(), duration_s=25.0)  # control starts at 20 s
    jumps = {}
    for actuators in ("realistic", "ideal"):
        setup = replace(short, actuators=actuators).setup("smc")
        jumps[actuators] = np.abs(np.diff(fly(setup).arrays()["commands"][:, 0])).max()
        sim = Simulator(setup.params, np.array(setup.x0), actuators0=(0.0, 0.0, 100.0))
        sim.advance((0.7, 0.0, 200.0), 1)
        if actuators == "ideal":
            assert tuple(sim.actuators) == (0.0, 0.7, 200.0)
        else:  # one 10 ms step of the 1/s slew; the thrust lags
            assert sim.actuators[1] == pytest.approx(0.01) and sim.actuators[2] < 200.0
    assert jumps["realistic"] <= tick_limit + 1e-12  # float round-off on the rate limit only
    assert jumps["ideal"] > 10 * tick_limit
    with pytest.raises(ValueError, match="actuators"):
        replace(short, actuators="fast").setup("smc")
    from ppf.experiments import cli, scenarios

    assert cli.ACTUATORS == scenarios.ACTUATORS  # the CLI's copy (it does not import the model)


def test_the_semi_physical_rig_converges_within_the_papers_figures():
    """hil: 1 Hz GPS and 1 Hz control, on the gain set the protocol made for 1 Hz. The paper's
    rig: SMC altitude overshoot 5.62 m and settling 154.33 s; ours must be no worse, and both
    controllers converge by the stated rule (ppf.experiments.metrics.converged)."""
    from ppf.experiments.scenarios import hil

    scenario = hil()
    assert scenario.flight.gain_set == "1hz"
    smc, _ = scenario.run("smc")
    ladrc, _ = scenario.run("ladrc")
    assert smc["altitude_overshoot_m"] <= 5.62 and smc["altitude_settling_s"] <= 154.33
    assert smc["converged"] and ladrc["converged"]


def test_fifty_hertz_control_on_one_hertz_gps_converges():
    """The paper's rig with an IMU: attitude and control at 50 Hz, position and velocity at 1 Hz
    (the multi-rate LESO predicts between GPS samples), on the gain set made for those rates."""
    from ppf.experiments.scenarios import circle

    base = circle()
    scenario = replace(base, gps_rate_hz=1.0, flight=base.flight.for_rates(50.0, 1.0))
    assert scenario.flight.gain_set == "50hz-gps1hz"
    for controller in ("smc", "ladrc"):
        m, _ = scenario.run(controller)
        assert m["converged"], (controller, m)


def test_robust_flights_are_seeded_and_turbulent():
    from ppf.experiments.scenarios import robust

    short = replace(robust(), duration_s=60.0)
    _, a = short.run("smc")
    _, b = short.run("smc")
    _, c = replace(short, seed=1).run("smc")
    assert np.array_equal(a["states"], b["states"])  # the same seed, the same flight, bit for bit
    assert not np.array_equal(a["states"], c["states"])  # another seed: other gusts and noise


def test_robust_cli_reports_every_seed():
    """``ppf experiment robust``: one RMS e_p per seed and their summary, computed from the runs
    (10 s flights here: the command's contract, not the scenario's figures)."""
    out = ppf("experiment", "robust", "--controller", "smc", "--duration", "10", "--workers", "1", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)["smc"]
    assert r["seeds"] == len(r["rms_cross_track_m"]) == 10
    assert r["rms_cross_track_max_m"] == max(r["rms_cross_track_m"])
    assert r["rms_cross_track_mean_m"] == pytest.approx(sum(r["rms_cross_track_m"]) / 10)


def test_a_late_reaction_keeps_the_controllers_own_brake_first(bound_both):
    """wind-bound --reaction: the pieces before the reaction time are the controller's own (its
    flown δa, one mean per piece), so only the rest is chosen."""
    from ppf.experiments.bound import controller_bound

    scenario, kw, r = bound_both
    late = controller_bound(
        scenario, "smc", np.random.default_rng(3), replace(kw["search"], starts=0, reaction_s=1.0)
    )
    flown = next(s for s in r["controllers"]["smc"]["starts"] if s["start"] == "flown")
    assert late["reaction_s"] == 1.0 and late["best_delta_a"] is not None
    # Not better than reacting at once (from the same flown start, with more freedom), to the
    # optimiser's tolerance (ftol 1e-4 m).
    assert (
        late["bound_lateral_max_after_wind_m"]
        >= r["controllers"]["smc"]["bound_lateral_max_after_wind_m"] - 1e-4
    )
    assert late["bound_lateral_max_after_wind_m"] <= flown["start_m"] + 1e-9
