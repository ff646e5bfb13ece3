"""Snapshots of the ground station's screens at 80 × 24 and 120 × 40, from a recorded flight
(``tests/data/gcs-s-path.mcap``, made by ``tests/data/make_gcs_log.py``) replayed to 100 s and
paused: the same log, the same moment, so the same screens on every run. After a deliberate
change to the screens, review the new ones and accept them with
``python -m pytest tests/test_gcs_snapshots.py --snapshot-update``."""

from __future__ import annotations

from pathlib import Path

import pytest

from ppf.gcs.app import GcsApp
from ppf.gcs.sources import ReplaySource, uploaded_missions
from ppf.telemetry import read_log
from ppf.telemetry.replay import Replay

LOG = Path(__file__).parent / "data" / "gcs-s-path.mcap"


def _replay_app(t_s: float) -> GcsApp:
    contents = read_log(LOG)
    replay = Replay.from_contents(contents, LOG)
    replay.pause()
    source = ReplaySource(replay, uploaded_missions(contents))
    source.seek(t_s)
    return GcsApp(source, f"replay {LOG.name}")


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
@pytest.mark.parametrize("tab", ["flight", "mission", "params", "messages"])
def test_screen(snap_compare, tab: str, size: tuple[int, int]):
    app = _replay_app(100.0)

    async def show(pilot) -> None:
        app.action_tab(tab)
        await pilot.pause()

    assert snap_compare(app, terminal_size=size, run_before=show)


def test_the_replayed_picture_is_the_flights():
    app = _replay_app(100.0)
    model = app.source.session.model
    assert model.mode == "auto" and model.mission_current >= 1
    assert len(app.source.session.items) == 4 and len(model.trail) > 50
    assert any("mission started" in m.text for m in model.messages)
