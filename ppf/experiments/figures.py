"""Paper-style figures (matplotlib, no display): horizontal track with the reference, lateral
error and brake, altitude and thrust, and the Monte-Carlo envelope."""

from __future__ import annotations

from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ppf.missions.geometry import Path, segment_points

STYLES = {"smc": dict(ls="--", color="tab:red"), "ladrc": dict(ls=":", color="tab:blue")}


def path_points(path: Path) -> np.ndarray:
    """(N, E) points along the path; loiters drawn as one full circle."""
    return np.array([pt for seg in path.segments for pt in segment_points(seg)])


def scenario_figures(name: str, path: Path, logs: dict[str, dict], out: FsPath) -> list[FsPath]:
    out.mkdir(parents=True, exist_ok=True)
    files = []
    ref = path_points(path)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(ref[:, 1], ref[:, 0], "k-", lw=1.2, label="reference")
    for ctrl, log in logs.items():
        s = log["states"]
        ax.plot(s[:, 1], s[:, 0], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    ax.set_xlabel("East / m")
    ax.set_ylabel("North / m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"{name}: horizontal trajectory")
    files.append(_save(fig, out / f"{name}_track.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ctrl, log in logs.items():
        a1.plot(log["t_s"], log["cross_track_m"], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
        a2.plot(log["t_s"], log["commands"][:, 0], lw=0.8, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    a1.set_ylabel("lateral error e_p / m")
    a1.set_ylim(-25, 25)
    a2.set_ylabel("brake δa")
    a2.set_xlabel("time / s")
    a1.legend()
    files.append(_save(fig, out / f"{name}_lateral.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, (ctrl, log) in enumerate(logs.items()):
        if i == 0:
            a1.plot(log["t_s"], log["alt_target_m"], "k-", lw=1, label="reference")
        a1.plot(log["t_s"], -log["states"][:, 2], lw=1, label=ctrl.upper(), **STYLES.get(ctrl, {}))
        a2.plot(log["t_s"], log["commands"][:, 2], lw=0.8, label=ctrl.upper(), **STYLES.get(ctrl, {}))
    a1.set_ylabel("altitude / m")
    a2.set_ylabel("thrust / N")
    a2.set_xlabel("time / s")
    a1.legend()
    files.append(_save(fig, out / f"{name}_altitude.png"))
    return files


def monte_carlo_figure(series: dict[str, list[dict]], out: FsPath) -> FsPath:
    out.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ctrl, runs in series.items():
        t = runs[0]["t_s"]
        e = np.array([r["cross_track_m"] for r in runs])
        h = np.array([r["alt_error_m"] for r in runs])
        style = STYLES.get(ctrl, {})
        a1.fill_between(
            t, e.min(axis=0), e.max(axis=0), alpha=0.3, color=style.get("color"), label=ctrl.upper()
        )
        a2.fill_between(
            t, h.min(axis=0), h.max(axis=0), alpha=0.3, color=style.get("color"), label=ctrl.upper()
        )
    a1.set_ylabel("lateral error / m")
    a1.set_ylim(-25, 25)
    a2.set_ylabel("altitude error / m")
    a2.set_xlabel("time / s")
    a1.legend()
    a1.set_title("Monte-Carlo envelope over payload mass")
    return _save(fig, out / "monte-carlo_envelope.png")


def _save(fig, file: FsPath) -> FsPath:
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)
    return file
