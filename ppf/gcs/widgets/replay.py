"""The replay's status bar: playing or paused, where in the log, and the speed (its keys are in
the key bar)."""

from __future__ import annotations

from textual.widgets import Static

from ppf.telemetry.replay import Replay


class ReplayBar(Static):
    def show(self, r: Replay) -> None:
        state = "■ at the end" if r.done else ("⏸ paused" if r.paused else "▶ playing")
        self.update(
            f"replay {state} · {r.t_s:.1f} of {r.end_s:.1f} s ({r.percent:.0f} %) · speed ×{r.speed:g}"
        )
