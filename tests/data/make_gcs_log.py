"""Make ``gcs-s-path.mcap``: the ground-station side of a real ``ppf fly`` of the S-path, for the
GCS snapshot tests (a recorded flight, so the screens are the same on every run).

    python tests/data/make_gcs_log.py

Flies ``missions/s-path.plan`` for 150 s on the full stack at 5× real time and keeps, from the autopilot's
log, only the GCS link's frames (both directions, with their sim-time stamps): a ppf log that
``ppf replay`` and ``ppf replay --gcs`` read like any other, at a few hundred kilobytes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from ppf.telemetry import TelemetryLog, read_log

OUT = Path(__file__).with_name("gcs-s-path.mcap")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        fly = subprocess.run(
            [sys.executable, "-m", "ppf", "fly", "missions/s-path.plan", "--duration", "150",
             "--speedup", "5", "--out", tmp, "--json"],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        log = next(p for p in json.loads(fly.stdout)["logs"] if p.endswith("autopilot.mcap"))
        records = read_log(log).records
        with TelemetryLog(OUT, source="ppf fly (GCS link only)") as out:
            for r in records:
                if r.topic in ("/mavlink/gcs/in", "/mavlink/gcs/out"):
                    out.frame("gcs", r.topic.rsplit("/", 1)[1], r.log_time_ns, r.data)
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
