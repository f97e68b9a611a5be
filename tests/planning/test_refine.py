"""Adaptive mesh refinement (planner.planning.refine, issue 5 item 1)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.planning.problem_file import load_problem
from planner.planning.refine import (
    DEFAULT_TOL,
    interval_errors,
    mesh_transcription,
    refined_breaks,
    solve_adaptive,
)
from planner.planning.solve import solve
from planner.planning.verify import verify


def test_refined_breaks_split_only_the_intervals_above_tolerance() -> None:
    breaks = np.array([0.0, 0.5, 1.0])
    # Degree 3: (16)^(1/4) = 2 parts for an error 16 tol; the interval below tol is kept.
    new = refined_breaks(breaks, np.array([16e-6, 1e-7]), 1e-6, 3)
    np.testing.assert_allclose(new, [0.0, 0.25, 0.5, 1.0])
    # A huge error is split at most MAX_SPLIT = 4 times per pass.
    new = refined_breaks(breaks, np.array([1.0, 1e-7]), 1e-6, 3)
    np.testing.assert_allclose(new, [0.0, 0.125, 0.25, 0.375, 0.5, 1.0])


def test_error_estimate_falls_with_the_mesh() -> None:
    """Radau-3's local error falls as h^4: halving the intervals cuts the estimate by ~16."""
    p = load_problem("bench-planar-deploy")
    errs = []
    for n in (20, 40):
        sol = solve(p, intervals=n, check_points=0)
        errs.append(interval_errors(mesh_transcription(p, sol), sol).max())
    # Measured ratio ~10-16; at least 6 leaves room for the optimum moving with the mesh.
    assert errs[0] / errs[1] > 6.0, errs


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bench-planar-deploy", "deploy"])
def test_refinement_reaches_the_tolerance_and_the_floor(name: str) -> None:
    p = load_problem(name)
    tol = DEFAULT_TOL
    sol = solve_adaptive(p, tol=tol)
    hist = sol.mesh_history
    assert sol.status == "optimal" and hist is not None
    assert hist[-1]["max_error"] <= tol, hist
    assert [h["intervals"] for h in hist] == sorted(h["intervals"] for h in hist)
    if name == "bench-planar-deploy":
        # The best known optimum (0.0457275 on 160 uniform intervals), not the other one (0.05287).
        assert sol.objective == pytest.approx(0.0457275, rel=1e-3), hist
    check = verify(p, sol)
    # Issue 5: the refined solution replays at or above the floor within 0.1 % (measured on the
    # benchmark: 0.9999986 of the floor at 165 intervals).
    assert check.tension_min.tension_N >= 0.999 * p.bounds.tension_min_N, check.tension_min
    assert check.checks["state_agreement"]
