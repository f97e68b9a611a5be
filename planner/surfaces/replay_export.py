"""Writing a replay in another model: ``DIR/replay-NAME/replay.json`` and its figures.

The figures overlay the planned trajectory (the plan replayed in the planning model) and the
replay: each tether's tension against the floor, the libration angle, and the CM's distance from
the planned CM path. Every file is written atomically (:mod:`planner.surfaces.atomic`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.simulation.trajectory import Trajectory  # noqa: E402
from planner.solving.fidelity import ReplayReport  # noqa: E402
from planner.surfaces.atomic import atomic_path, write_text_atomic  # noqa: E402


def _save(fig: Any, path: Path) -> Path:
    with atomic_path(path, keep_suffix=True) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _days(traj: Trajectory) -> np.ndarray:
    return np.asarray(traj.formation.units.hill_to_days(traj.t))


def write_replay(out: str | Path, report: ReplayReport, traj: Trajectory, planned: Trajectory,
                 problem: str) -> list[Path]:
    """Write ``replay.json`` and the three figures into ``out``; returns the paths written."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    data = {"problem": problem, **report.as_dict()}
    paths = [folder / "replay.json"]
    write_text_atomic(paths[0], json.dumps(data, indent=2, allow_nan=False, default=_plain) + "\n")
    title = f"{problem} replayed in the {report.model.name} model: {report.verdict}"
    floor = report.floor_N
    K = traj.T_N.shape[1]
    fig, axes = plt.subplots(K, 1, figsize=(8, 2.2 * K + 0.6), sharex=True, squeeze=False)
    for k in range(K):
        ax = axes[k, 0]
        ax.plot(_days(planned), planned.T_N[:, k], lw=1.0, label="planned (planning model)")
        ax.plot(_days(traj), traj.T_N[:, k], lw=1.0, label=f"replayed ({report.model.name})")
        ax.axhline(floor, color="k", ls="--", lw=0.8, label="floor")
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.set_ylabel(f"T{k + 1} (N)")
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time (days)")
    fig.suptitle(f"{title}\nleast tension {report.min_over_floor:.3g} x floor ({floor:.3g} N)", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, folder / "tensions.png"))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(_days(planned), np.degrees(planned.derived.libration_rad), lw=1.0, label="planned")
    ax.plot(_days(traj), np.degrees(traj.derived.libration_rad), lw=1.0, label="replayed")
    ax.set_xlabel("time (days)")
    ax.set_ylabel("libration (deg)")
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, folder / "libration.png"))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    s = planned.sample(traj.t)
    dev = np.linalg.norm(traj.R - s.R, axis=1) * traj.formation.units.length_m / 1e3
    ax.plot(_days(traj), dev, lw=1.0)
    ax.set_xlabel("time (days)")
    ax.set_ylabel("CM off the planned path (km)")
    held = "CM held on the planned path" if report.hold_cm else "open loop"
    ax.set_title(f"{title}; {held}", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, folder / "cm_deviation.png"))
    return paths


def _plain(value: Any) -> Any:
    """JSON for NumPy scalars and infinities (as null)."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not serialisable: {type(value).__name__}")
