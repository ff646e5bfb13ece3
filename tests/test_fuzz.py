"""The fuzz harness (``ppf.benchmarks.fuzz``) as CI runs it: a short campaign (10⁴ frames) into
each link of ``ppf autopilot``, ``ppf sitl`` and ``ppf gcs`` while a real ground station flies the
circle mission. The long campaign (10⁶ / 10⁵ frames) is ``python -m ppf.benchmarks.fuzz``.

Asserted: no process exits, no traceback anywhere in its output, every actuator command the SITL
received from the autopilot finite and in 0..1, the mission still flying at the end, the fuzzed
process's memory growth under issue 12's 20 MB. The heartbeat gap is wall time: the benchmark
reports it, a test does not decide on it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ppf.benchmarks.fuzz import (
    ISSUE_TARGETS,
    KINDS,
    LAYOUTS_V2,
    TARGETS,
    datagrams,
    frame_msgid,
    run_campaign,
)
from ppf.protocol.dialect import mavlink

FRAMES = 10_000  # per link: issue 12's CI campaign


def test_the_same_seed_draws_the_same_datagrams_and_every_kind_and_message():
    first = [d.data for d in datagrams(np.random.default_rng(5), 3000)]
    again = [d.data for d in datagrams(np.random.default_rng(5), 3000)]
    other = [d.data for d in datagrams(np.random.default_rng(6), 3000)]
    assert first == again and first != other
    kinds = {d.kind for d in datagrams(np.random.default_rng(5), 3000)}
    assert kinds == set(KINDS)
    # The "valid" kind goes through every message id of the dialect in rounds: 3000 of them
    # cover every id several times (the dialect has ~230).
    sent = {frame_msgid(d.data) for d in datagrams(np.random.default_rng(5), 3000, kinds=("valid",))}
    assert sent == set(LAYOUTS_V2)
    assert sent >= set(mavlink.mavlink_map) - {mavlink.MAVLINK_MSG_ID_BAD_DATA}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("target", TARGETS)
def test_a_short_fuzz_campaign_ends_nothing_and_the_mission_flies(target, tmp_path):
    fig = run_campaign(target, FRAMES, seed=2026, out=tmp_path)
    crashes = "\n".join(f"{c['process']}: {c['traceback']}" for c in fig.get("crashes", []))
    assert fig["frames_sent"] == FRAMES
    assert fig["exit_count"] == 0, crashes
    assert fig["traceback_count"] == 0, fig["tracebacks"]
    assert fig["actuators_ok"], fig["actuator_bad_examples"]
    assert fig["actuator_commands"] > 0  # the autopilot kept commanding the SITL
    assert fig["mission_flying"], fig
    assert fig["rss_growth_mb"] <= ISSUE_TARGETS["rss_growth_max_mb"]
