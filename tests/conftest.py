"""Fixtures shared across the test packages."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def sweep_base_toml(*, duration_days: float = 20.0, final_length_m: float = 1200.0,
                    tilt_deg: float = 5.0) -> str:
    """The base problem of the sweep tests: a 1 km equilateral triangle of 100 kg satellites at L2,
    inertial spin 16 n about an axis tilted ``tilt_deg`` from +z, reeled to ``final_length_m``."""
    side = f"{final_length_m:.1f}"
    return f"""
name = "base"
description = "1 km triangle at L2, axis tilted {tilt_deg:g} deg, reeled to {final_length_m:g} m"
[formation]
masses_kg = [100.0, 100.0, 100.0]
initial_lengths_m = [1000.0, 1000.0, 1000.0]
spin_rate_n = 16.0
normal_tilt_deg = {tilt_deg!r}
[horizon]
duration_days = {duration_days!r}
[bounds]
tension_min_N = 2.0e-9
length_min_m = 900.0
length_max_m = 2200.0
[final]
lengths_m = [{side}, {side}, {side}]
"""


@pytest.fixture(scope="session")
def write_sweep_base() -> Callable[..., Path]:
    """``write_sweep_base(folder, **options)`` writes ``folder/base.toml`` (see :func:`sweep_base_toml`)."""

    def write(folder: Path, **options: float) -> Path:
        path = Path(folder) / "base.toml"
        path.write_text(sweep_base_toml(**options))
        return path

    return write


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run the slow tests first (in their collection order), then the others.

    Under ``pytest -n 2`` the workers take the tests in this order, so the long end-to-end solves
    start at once and the many short tests fill the gaps at the end, instead of one long solve
    collected late (tests/transcription) running alone on one core while the other is idle.
    """
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session")
def fresh_reshape(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A results folder written now by a fresh ``tetherplan solve reshape --intervals 20 --timings``
    process, and what it printed; shared by the tests of what a fresh solve writes."""
    out = tmp_path_factory.mktemp("fresh") / "reshape"
    cmd = [sys.executable, "-m", "planner", "solve", "reshape", "--intervals", "20", "--quiet", "--timings",
           "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    return out, done.stdout
