"""Solve, verify and refine while the simulator replay disagrees (planner.planning.verified_solve)."""

from __future__ import annotations

import pytest

from planner.planning.problem_file import load_problem
from planner.planning.verified_solve import solve_verified


@pytest.mark.slow
def test_a_coarse_benchmark_is_refined_until_the_replay_agrees() -> None:
    """bench-planar-deploy at 20 intervals converges, but its replay dips to about 0.86 of the
    floor between the nodes (tests/test_named_solves.py); one doubling to 40 intervals verifies."""
    problem = load_problem("bench-planar-deploy")
    notes: list[str] = []
    c = solve_verified(problem, intervals=20, on_refine=notes.append)
    assert c.verified, c.solution.message
    hist = c.solution.mesh_history
    assert [h["intervals"] for h in hist] == [20, 40]
    assert hist[0]["status"] == "optimal" and not hist[0]["verified"]
    assert "tension_floor" in hist[0]["failed_checks"]
    assert hist[1]["verified"] and hist[1]["failed_checks"] == []
    assert len(notes) == 1 and "at 20 intervals" in notes[0] and "tension floor" in notes[0]
    # The refined optimum is the benchmark's best one (tests/test_named_solves.py, results/).
    assert c.solution.objective == pytest.approx(0.0457335, rel=1e-5)


@pytest.mark.slow
def test_no_refinement_when_disabled_or_not_converged() -> None:
    problem = load_problem("bench-planar-deploy")
    c = solve_verified(problem, intervals=20, max_refinements=0)
    assert not c.verified and c.solution.mesh_history is None
    # An iteration limit is not a mesh problem: no second pass.
    c = solve_verified(problem, intervals=20, options={"ipopt.max_iter": 2})
    assert c.solution.status == "failed" and c.solution.mesh_history is None


@pytest.mark.slow
def test_adaptive_first_pass_records_its_error_history() -> None:
    """With refine_tol the first pass is planner.planning.refine.solve_adaptive; its passes (with
    their error estimates) open the mesh history, the last one carries the verification."""
    problem = load_problem("reshape")
    c = solve_verified(problem, intervals=10, refine_tol=1e-4)
    hist = c.solution.mesh_history
    assert hist[0]["intervals"] == 10 and "max_error" in hist[0]
    assert hist[-1]["max_error"] <= 1e-4 and hist[-1]["verified"] and c.verified
    assert [h["intervals"] for h in hist] == sorted(h["intervals"] for h in hist)
