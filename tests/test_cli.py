"""The ``ppf`` console script as a user runs it: real processes, JSON contracts, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest


def ppf(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ppf", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=os.environ.copy(),
    )


def test_trim_json_contract():
    out = ppf("trim", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["glide"]["airspeed_m_s"] == pytest.approx(8.13, rel=0.01)
    assert r["glide"]["sink_m_s"] == pytest.approx(1.50, rel=0.01)
    assert r["glide"]["glide_ratio"] == pytest.approx(5.31, rel=0.01)
    assert r["glide"]["alpha_deg"] == pytest.approx(8.20, abs=0.2)
    assert r["level"]["thrust_N"] == pytest.approx(150.5, rel=0.01)
    assert r["climb_full_thrust_m_s"] == pytest.approx(1.176, rel=0.01)
    assert [t["delta_a"] for t in r["turn"]] == [0.1, 0.25, 0.5, 1.0]
    for t in r["turn"]:
        assert t["rate_deg_s"] > 0 and t["radius_m"] > 0


def test_trim_with_parameter_file_changes_the_numbers(tmp_path):
    f = tmp_path / "draggy.toml"
    f.write_text("payload_cd = 1.0\n", encoding="utf-8")
    out = ppf("trim", "--json", "--params", str(f))
    assert out.returncode == 0, out.stderr
    # docs/model.md §7.5: C_Dp = 1.0 gives 1.65 m/s sink and L/D 4.84.
    assert json.loads(out.stdout)["glide"]["sink_m_s"] == pytest.approx(1.65, rel=0.01)


def test_simulate_headless_glide():
    out = ppf("simulate", "--duration", "60", "--json")
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["final"]["alt_m"] == pytest.approx(139.7, abs=0.05)
    assert s["min_line_tension_N"] > 0


def test_simulate_table_and_csv(tmp_path):
    csv = tmp_path / "glide.csv"
    out = ppf("simulate", "--duration", "20", "--wind", "1,2,0@10", "--out", str(csv))
    assert out.returncode == 0, out.stderr
    rows = out.stdout.strip().splitlines()
    assert len(rows) == 1 + 3 and "alt m" in rows[0]
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("t_s,x_N_m") and len(lines) == 1 + 2000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "--delta-a", "3"], "--delta-a"),
        (["simulate", "--wind", "1,2"], "--wind"),
        (["simulate", "--duration", "-5"], "--duration"),
        (["trim", "--params", "/nonexistent/p.toml"], "cannot read"),
        (["fly", "--wind", "1,2"], "--wind '1,2'"),  # before any process starts
    ],
)
def test_user_mistakes_are_one_line_errors(args, message):
    out = ppf(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_bench_json_keys():
    """The figures themselves are benchmarks (docs/performance.md); this checks the contract's keys only."""
    out = ppf("bench", "--json", "--quick", timeout=600)
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)["model"]
    for key in ("rhs_calls_per_s", "rk4_steps_per_s", "realtime_factor", "compile_s", "compile_cached_s"):
        assert m[key] > 0
    assert m["realtime_factor"] == pytest.approx(m["rk4_steps_per_s"] * 0.01)
    e = json.loads(out.stdout)["experiment"]
    assert e["circle_wall_s"] > 0 and e["monte_carlo_4_wall_s"] > 0
    g = json.loads(out.stdout)["gcs"]
    assert g["cpu_percent_50hz"] > 0 and g["telemetry_messages_per_s"] > 400
    f = json.loads(out.stdout)["fullstack"]
    assert f["circle_realtime_factor"] > 0 and f["circle_nolog_realtime_factor"] > 0
    assert {"tick_work_us", "tick_work_nolog_us", "udp_round_trip_us"} <= set(f)


def test_a_second_autopilot_on_a_taken_port_says_so_and_leaves_the_first_alone(tmp_path):
    """pymavlink listens with SO_REUSEADDR, so without a check a second process would share the
    port silently and take half the first one's datagrams."""
    from ppf.transport import Link, free_udp_port

    port = free_udp_port()
    first = Link(f"udpin:127.0.0.1:{port}", 1, 1)
    try:
        out = ppf("autopilot", "--vehicle", f"udpin:0.0.0.0:{port}", "--state-dir", str(tmp_path), "--no-log")
        assert out.returncode == 2 and f"port {port} is in use" in out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    finally:
        first.close()
