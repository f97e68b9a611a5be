"""``tetherplan solve --timings``: the ``timings`` of ``summary.json`` and their table, in a fresh process."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from planner.solving.verified_solve import PASS_STAGES

ROOT = Path(__file__).resolve().parents[3]
DOC = ROOT / "docs" / "outputs.md"

TOP_STAGES = ("startup_s", "problem_load_s", "first_solve_s", "repairs_s", "export_s", "figures_s")
"""Stages that follow one another and together make up the process total."""


def _documented_timing_keys() -> set[str]:
    """Every ``timings...`` name in backticks in the first column of docs/outputs.md's tables."""
    names: set[str] = set()
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("| `timings"):
            names.update(re.findall(r"`(timings[^`]*)`", re.split(r"(?<!\\)\|", line)[1]))
    return names


def _paths(value: object, prefix: str) -> set[str]:
    if isinstance(value, dict):
        return {p for k, v in value.items() for p in {f"{prefix}.{k}"} | _paths(v, f"{prefix}.{k}")}
    if isinstance(value, list):
        return {p for item in value for p in _paths(item, f"{prefix}[]")}
    return set()


@pytest.mark.slow
def test_a_fresh_solve_reports_where_its_time_went(fresh_reshape: tuple[Path, str]) -> None:
    # tetherplan solve reshape --intervals 20 --quiet --timings, a fresh process (tests/conftest.py).
    out, stdout = fresh_reshape
    data = json.loads((out / "summary.json").read_text())
    t = data["timings"]
    missing = _paths(t, "timings") - _documented_timing_keys()
    assert missing == set(), "timings keys missing from docs/outputs.md"
    passes = t["passes"]
    assert [p["intervals"] for p in passes] == [h["intervals"] for h in data["mesh_history"] or
                                                 [{"intervals": data["mesh"]["intervals"]}]]
    assert t["repair_passes"] == len(passes) - 1
    # A fresh process started as the command knows its age; the stages follow one another, so
    # they add up to no more than the total, and the bookkeeping between them is small.
    assert t["startup_s"] is not None and t["startup_s"] > 0.0
    parts = sum(t[k] for k in TOP_STAGES)
    assert 0.8 * t["total_s"] <= parts <= t["total_s"] + 1e-6
    assert t["first_solve_s"] + t["repairs_s"] == pytest.approx(sum(p["total_s"] for p in passes), rel=1e-12)
    for p in passes:
        assert sum(p[k] for k in PASS_STAGES if k not in ("integration_s", "tension_grid_s",
                                                          "extreme_search_s")) <= p["total_s"] + 1e-6
        assert p["integration_s"] + p["tension_grid_s"] + p["extreme_search_s"] <= p["verification_s"] + 1e-6
    for k in PASS_STAGES:
        assert t[k] == pytest.approx(sum(p[k] for p in passes), rel=1e-12, abs=1e-15)
    assert t["solve_s"] > 0.0 and t["build_s"] > 0.0 and t["integration_s"] > 0.0 and t["figures_s"] > 0.0
    # The table printed after the summary's.
    table = stdout[stdout.index("timings (s):"):]
    assert re.search(rf"\n  total\s+{t['total_s']:.3f}\n", table)
    assert re.search(rf"\n\s+1\s+{passes[0]['intervals']}\s", table)
