"""Fixtures shared across the test packages."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from planner.problem.spec import Problem
    from planner.solving.verified_solve import Checked

ROOT = Path(__file__).resolve().parents[1]

TEST_MAX_ITER = 200
"""IPOPT iteration cap of the shared verified solves: the named problems converge on their test meshes in
at most 140 iterations (deploy-min-time, the most); a run that stalls fails after this many instead of
the problem's own 1000. The cap does not change a run that converges below it."""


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


def _module_scoped(item: pytest.Item) -> bool:
    """Whether ``item`` uses a fixture computed once per module (a solve, a continuation, ...)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(defs and defs[-1].scope == "module" for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run the slow tests first (in their collection order), then the others; keep what shares a
    module-scoped fixture on one worker.

    The README's ``pytest -n 2`` (with ``--dist loadgroup`` from pyproject.toml) hands the tests to
    the workers one unit at a time in this order, so the long end-to-end solves are spread over both
    workers from the start and the many short tests fill the gaps at the end. (The default ``load``
    scheduler sends each worker a first chunk of a quarter of its share, consecutive tests: all the
    slow ones went to one worker.) A unit is one test, or every test of one ``xdist_group``: the
    tests of a module with a module-scoped fixture form one group (named after the module) unless
    they already name a group (the shared solves of :func:`verified_solve`), and the users of
    :func:`fresh_reshape` form one, so that such a fixture is computed once, not once per worker.
    """
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        if "fresh_reshape" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("fresh-reshape"))
        elif _module_scoped(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))


@pytest.fixture(scope="session")
def verified_solve() -> Callable[[str, int], tuple[Problem, Checked]]:
    """``verified_solve(name, intervals)``: the named problem and its verified solve from ``intervals``
    (:func:`planner.solving.verified_solve.solve_verified`, repairs included, IPOPT capped at
    :data:`TEST_MAX_ITER` iterations), solved once per test session and shared by every test that
    asks for the same pair. Tests that share one should carry ``pytest.mark.xdist_group(f"solve-{name}")``
    so that they run on the same worker (each worker has its own session)."""
    cache: dict[tuple[str, int], tuple[Problem, Checked]] = {}

    def get(name: str, intervals: int) -> tuple[Problem, Checked]:
        from planner.problem.files import load_problem
        from planner.solving.verified_solve import solve_verified

        if (name, intervals) not in cache:
            problem = load_problem(name)
            cache[name, intervals] = problem, solve_verified(problem, intervals=intervals,
                                                             options={"ipopt.max_iter": TEST_MAX_ITER})
        return cache[name, intervals]

    return get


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
