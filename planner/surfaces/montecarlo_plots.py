"""Figures of a Monte Carlo, drawn from the stored sample records (never by re-running).

``tensions.png``: per tether, the 1-99 % and 5-95 % percentile bands and the median of the tension
over time with the floor; ``outcomes.png``: histograms of the scalar outcomes; ``first_slack.png``:
the first-slack times of the samples that went slack. Written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.studies.montecarlo import OUTCOMES  # noqa: E402
from planner.surfaces.sweep_plots import _save  # noqa: E402


def plot_montecarlo(records: Sequence[dict[str, Any]], floor_N: float, duration_days: float,
                    out: Path) -> list[Path]:
    """Draw the three figures of the module docstring into ``out``; returns their paths."""
    ok = [r for r in records if r.get("status") == "ok"]
    if not ok:
        return []
    return [_bands(ok, floor_N, duration_days, out / "tensions.png"), _histograms(ok, out / "outcomes.png"),
            _first_slack(ok, duration_days, out / "first_slack.png")]


def _bands(ok: Sequence[dict[str, Any]], floor_N: float, duration_days: float, path: Path) -> Path:
    T = np.array([r["_tension_band_N"] for r in ok], float)  # (samples, K, points)
    K = T.shape[1]
    t = np.linspace(0.0, duration_days, T.shape[2])
    fig, axes = plt.subplots(K, 1, figsize=(8, 2.2 * K), sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        q = np.quantile(T[:, k, :] * 1e9, [0.01, 0.05, 0.5, 0.95, 0.99], axis=0)
        ax.fill_between(t, q[0], q[4], color="C0", alpha=0.2, label="1-99 %")
        ax.fill_between(t, q[1], q[3], color="C0", alpha=0.4, label="5-95 %")
        ax.plot(t, q[2], color="C0", label="median")
        ax.axhline(floor_N * 1e9, color="C3", ls="--", label="floor")
        ax.set_ylabel(f"T{k + 1} (nN)")
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time (days)")
    fig.suptitle(f"Tension percentiles over {len(ok)} samples")
    fig.tight_layout()
    return _save(fig, path)


def _histograms(ok: Sequence[dict[str, Any]], path: Path) -> Path:
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.5))
    for ax, name in zip(axes.ravel(), OUTCOMES, strict=True):
        values = np.array([r["outcomes"][name] for r in ok], float)
        ax.hist(values[np.isfinite(values)], bins=min(30, max(5, len(values) // 5)), color="C0")
        ax.set_title(name, fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _first_slack(ok: Sequence[dict[str, Any]], duration_days: float, path: Path) -> Path:
    firsts = [r["outcomes"]["first_slack_days"] for r in ok if r["outcomes"]["first_slack_days"] is not None]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.hist(firsts, bins=30, range=(0.0, duration_days), color="C3")
    ax.set_xlabel("first slack (days)")
    ax.set_ylabel("samples")
    ax.set_title(f"{len(firsts)} of {len(ok)} samples went slack")
    fig.tight_layout()
    return _save(fig, path)
