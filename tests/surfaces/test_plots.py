"""Figures of a results folder: every title names the problem, the orbit phase and the tension margin."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pytest

from planner.surfaces import plots
from planner.surfaces.results_folder import load_results

ROOT = Path(__file__).resolve().parents[2]


def test_every_figure_states_problem_orbit_phase_and_margin(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    titles: dict[str, str] = {}
    spin_axes: dict[str, list[Any]] = {}
    save = plots._save

    def record(fig: plt.Figure, path: Path) -> Path:
        titles[path.name] = fig._suptitle.get_text()
        spin_axes[path.name] = [child for ax in fig.axes for child in ax.child_axes]
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", record)
    solution, data = load_results(ROOT / "results" / "deploy")
    paths = plots.draw_all(tmp_path, solution, data)
    assert sorted(p.name for p in paths) == sorted(titles) == ["attitude.png", "cm_path.png", "reels.png",
                                                              "tensions.png"]
    ratio = data["simulation"]["tension_min_N"] / data["tension_min_N"]
    for title in titles.values():
        assert title.startswith("deploy: ")
        assert "northern halo Az = 120,000 km, start phase 0.00 of its period" in title
        assert f"min tension {ratio:.4g} x floor" in title
    # The spin panel has a secondary axis in multiples of n; no other figure has one.
    (secondary,) = spin_axes["attitude.png"]
    assert secondary.get_ylabel() == "spin (multiples of n)"
    assert not any(spin_axes[name] for name in titles if name != "attitude.png")


def test_figures_use_the_non_interactive_backend_whatever_the_environment_asks() -> None:
    # MPLBACKEND names an interactive backend; drawing a solve's figures must not open (or need) a display.
    code = "import matplotlib\nimport planner.surfaces.plots\nprint(matplotlib.get_backend())"
    env = {**os.environ, "MPLBACKEND": "TkAgg"}
    env.pop("DISPLAY", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120,
                         check=True)
    assert out.stdout.strip().lower() == "agg"
