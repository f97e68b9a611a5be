"""The same input gives the same ``profile.csv`` bit for bit across runs on one machine
(docs/reproducibility.md).

Two real ``tetherplan solve bench-planar-deploy`` processes run side by side (so they also
compete for the cores, as runs in CI do) into folders A and B. ``profile.csv`` must be
byte-identical; so must every array of ``solution.npz`` and every figure of ``summary.json``
except the timings. What may differ across machines is documented in docs/reproducibility.md.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

TIMING_KEYS = {"solve_time_s", "build_time_s", "wall_time_s", "timings"}
"""summary.json keys that measure the run rather than describe the result."""


def _without_timings(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("reproducibility")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-m", "planner", "solve", "bench-planar-deploy",
                               "--out", str(base / name), "--quiet"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=base, env=env) for name in "AB"]
    for proc in procs:
        out, err = proc.communicate(timeout=900)
        # 0 for a verified optimum, 1 for an optimum whose verification fails; both export a plan.
        assert proc.returncode in (0, 1), err[-500:]
        assert "optimal (" in out, out
    return base / "A", base / "B"


@pytest.mark.slow
def test_profile_csv_is_byte_identical(two_runs: tuple[Path, Path]) -> None:
    a, b = two_runs
    data_a, data_b = (a / "profile.csv").read_bytes(), (b / "profile.csv").read_bytes()
    assert len(data_a) > 10_000  # a real table, not an empty file
    assert data_a == data_b


@pytest.mark.slow
def test_solution_and_summary_are_identical_but_for_timings(two_runs: tuple[Path, Path]) -> None:
    a, b = two_runs
    with np.load(a / "solution.npz", allow_pickle=False) as za, np.load(b / "solution.npz",
                                                                       allow_pickle=False) as zb:
        assert sorted(za.files) == sorted(zb.files)
        for key in za.files:
            x, y = za[key], zb[key]
            if key == "meta":  # a JSON string that records the timings too
                assert _without_timings(json.loads(str(x))) == _without_timings(json.loads(str(y)))
                continue
            assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), key
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert _without_timings(sa) == _without_timings(sb)
