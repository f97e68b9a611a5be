"""Adaptive mesh refinement (planner.solving.refine, docs/model.md section 14)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from planner.problem.files import load_problem
from planner.solving.refine import (
    DEFAULT_TOL,
    degree_increments,
    interval_errors,
    mesh_cost,
    mesh_transcription,
    next_mesh,
    refined_breaks,
    solve_adaptive,
)
from planner.solving.solve import solve
from planner.solving.verify import verify
from planner.surfaces.cli.main import main


def test_refined_breaks_split_only_the_intervals_above_tolerance() -> None:
    breaks = np.array([0.0, 0.5, 1.0])
    # Degree 3: (16)^(1/4) = 2 parts for an error 16 tol; the interval below tol is kept.
    new = refined_breaks(breaks, np.array([16e-6, 1e-7]), 1e-6, 3)
    np.testing.assert_allclose(new, [0.0, 0.25, 0.5, 1.0])
    # A huge error is split at most MAX_SPLIT = 4 times per pass.
    new = refined_breaks(breaks, np.array([1.0, 1e-7]), 1e-6, 3)
    np.testing.assert_allclose(new, [0.0, 0.125, 0.25, 0.375, 0.5, 1.0])


def test_degree_increments_follow_the_log_rule() -> None:
    # P = ceil(log(e / tol) / log(d)): 9 tol at degree 3 needs 2 more points, 10 tol 3; at or
    # below tol none.
    P = degree_increments(np.array([9.0, 10.0, 1.0, 0.5]) * 1e-6, 1e-6, 3)
    np.testing.assert_array_equal(P, [2, 3, 0, 0])
    # Degree 1 uses log(2) (log(1) = 0 would divide by zero).
    np.testing.assert_array_equal(degree_increments(np.array([4e-6]), 1e-6, 1), [2])


def test_next_mesh_raises_the_degree_for_spread_errors_and_splits_local_ones() -> None:
    tol = 1e-6
    eight = np.linspace(0.0, 1.0, 9)
    # Errors a little above tol everywhere: the h candidate doubles the mesh (16 x 3^2 = 144),
    # the degree rise keeps it (8 x 4^2 = 128): degree 3 -> 4 on the same breaks.
    new, d = next_mesh(eight, np.array([2e-6] * 7 + [1e-7]), tol, 3, 8)
    assert d == 4
    np.testing.assert_allclose(new, eight)
    # One interval far above tol (P = 7 > 8 - 3), the others below: split it, keep the degree.
    errors = np.array([1e-2] + [1e-7] * 7)
    new, d = next_mesh(eight, errors, tol, 3, 8)
    assert d == 3
    np.testing.assert_allclose(new, refined_breaks(eight, errors, tol, 3))
    # Spread errors and one local one: the degree rises and only the local one is split, into
    # ceil(1e3^(1/5)) = 4 parts at the new degree (19 x 16 = 304 against 34 x 9 = 306).
    sixteen = np.linspace(0.0, 1.0, 17)
    errors = np.array([1e-3] + [2e-6] * 15)
    new, d = next_mesh(sixteen, errors, tol, 3, 8)
    assert d == 4
    np.testing.assert_allclose(new, np.concatenate([np.linspace(0.0, 1 / 16, 5), sixteen[2:]]))
    assert mesh_cost(new, 4) <= mesh_cost(refined_breaks(sixteen, errors, tol, 3), 3)
    # At the degree cap: splits only, as in pure h-refinement.
    new, d = next_mesh(eight, np.array([2e-6] * 7 + [1e-7]), tol, 3, 3)
    assert d == 3 and new.size - 1 == 15


def test_error_estimate_falls_with_the_degree() -> None:
    """The estimate falls fast with the degree (median interval error on 20 intervals without
    check points, measured: 4.1e-4 at degree 3, 2.8e-5 at 4; on 40 with the default check
    points 1.7e-5, 6.9e-7 and 2.2e-8 at degree 5)."""
    p = load_problem("bench-planar-deploy")
    med = []
    for d in (3, 4):
        sol = solve(p, intervals=20, degree=d, check_points=0)
        med.append(np.median(interval_errors(mesh_transcription(p, sol), sol)))
    assert med[0] / med[1] > 6.0, med


def test_error_estimate_falls_with_the_mesh() -> None:
    """Radau-3's local error falls as h^4: halving the intervals cuts the estimate by ~16."""
    p = load_problem("bench-planar-deploy")
    errs = []
    for n in (20, 40):
        sol = solve(p, intervals=n, check_points=0)
        errs.append(interval_errors(mesh_transcription(p, sol), sol).max())
    # Measured ratio ~10-16; at least 6 leaves room for the optimum moving with the mesh.
    assert errs[0] / errs[1] > 6.0, errs


REFINE_TOL = {"bench-planar-deploy": DEFAULT_TOL, "deploy": 1e-5}
"""Tolerance of each refinement case. The benchmark at the default, where its refined optimum is the
best known one. deploy (five revolutions: the spin sets the error) at 1e-5: measured 30 -> 90 -> 123 ->
124 intervals at degree 3, 49.9 s of CPU with the replay, against 30x3 -> 108x3 -> 108x4 -> 109x4 ->
110x4 and 78.9 s at 1e-6; the claims (each pass on a mesh at least as fine, the last one within the
tolerance, the replay agreeing and above the floor) are the same. The degree rise is
test_ph_refinement_raises_the_degree_where_that_is_cheaper's and
test_next_mesh_raises_the_degree_for_spread_errors_and_splits_local_ones's."""


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFINE_TOL))
def test_refinement_reaches_the_tolerance_and_the_floor(name: str) -> None:
    p = load_problem(name)
    tol = REFINE_TOL[name]
    sol = solve_adaptive(p, tol=tol)
    hist = sol.mesh_history
    assert sol.status == "optimal" and hist is not None
    assert hist[-1]["max_error"] <= tol, hist
    assert [h["intervals"] for h in hist] == sorted(h["intervals"] for h in hist)
    if name == "bench-planar-deploy":
        # The best known optimum (0.0457275 on 160 uniform intervals), not the other one (0.05287).
        assert sol.objective == pytest.approx(0.0457275, rel=1e-3), hist
    check = verify(p, sol)
    # The refined solution replays at or above the floor within 0.1 % (measured on the
    # benchmark: 0.9999986 of the floor at 165 intervals).
    assert check.tension_min.tension_N >= 0.999 * p.bounds.tension_min_N, check.tension_min
    assert check.checks["state_agreement"]


@pytest.mark.slow
def test_ph_refinement_raises_the_degree_where_that_is_cheaper(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture) -> None:
    """reshape through the CLI: errors spread over the mesh with one local peak (measured 20x3 ->
    35x4 -> 51x4 -> 52x4, 9.1e-7); the refined solution is verified (replay, KKT)."""
    out = tmp_path / "reshape"
    assert main(["solve", "reshape", "--refine-tol", "1e-6", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    hist = summary["mesh_history"]
    assert summary["status"] == "optimal" and summary["verified"], summary["message"]
    assert hist[0]["degree"] == 3 and summary["mesh"]["degree"] == hist[-1]["degree"] > 3, hist
    assert [h["degree"] for h in hist] == sorted(h["degree"] for h in hist)
    assert hist[-1]["max_error"] <= DEFAULT_TOL, hist
    assert f"meshes solved: 20x3 (optimal), {hist[1]['intervals']}x4" in capsys.readouterr().out
    # Pure h-refinement (max_degree at the problem's degree) reaches the same optimum.
    p = load_problem("reshape")
    h = solve_adaptive(p, tol=DEFAULT_TOL, max_degree=p.mesh.degree)
    assert h.degree == 3 and h.mesh_history[-1]["max_error"] <= DEFAULT_TOL
    assert summary["objective"] == pytest.approx(h.objective, rel=1e-4)
