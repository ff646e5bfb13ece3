"""The replay's status bar: playing or paused, where in the log, the speed, and its keys."""

from __future__ import annotations

from textual.widgets import Static

from ppf.telemetry.replay import Replay


class ReplayBar(Static):
    def show(self, r: Replay) -> None:
        state = "■ end" if r.done else ("⏸" if r.paused else "▶")
        self.update(
            f"replay {state} {r.t_s:.1f}/{r.end_s:.1f} s {r.percent:3.0f}% ×{r.speed:g}"
            " · space ▶/⏸ · +/- speed · [ ] ±10 s · g go to"
        )
