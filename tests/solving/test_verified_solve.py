"""Solve, verify and refine while the simulator replay disagrees (planner.solving.verified_solve)."""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import types
from pathlib import Path

import numpy as np
import pytest

from planner.problem.files import load_problem
from planner.problem.spec import Problem
from planner.solving.solve import solve
from planner.solving.verified_solve import (
    FALLBACK_IPOPT_OPTIONS,
    MIN_PASS_S,
    PASS_STAGES,
    Checked,
    _fallback,
    _split_extra,
    check,
    exchanged_checks,
    margin_solve,
    reel_overshoot,
    solve_verified,
)
from planner.surfaces.export import write_results


def _robustness() -> types.ModuleType:
    """benchmarks/robustness.py as a module (its cases, perturbations and independent re-simulation)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import robustness

    return robustness


def _without_margin(problem: Problem) -> Problem:
    """``problem`` with the plain tension limits (``mesh.tension_margin = false``): the repairs
    below are tested on the plans that need them."""
    return dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, tension_margin=False))


def _robustness_case(index: int) -> Problem:
    """The perturbed deploy-min-time problem of robustness case ``index`` (suite seed 20261213)."""
    robustness = _robustness()
    case = robustness.make_cases(8, 20261213)[index]
    assert case.problem == "deploy-min-time"
    return robustness.perturb(load_problem(case.problem), case)


@pytest.mark.slow
def test_the_benchmark_is_verified_by_its_first_solve() -> None:
    """bench-planar-deploy on its own 40 intervals. With the plain floor the optimum's replay dips
    to 0.9955 of it in the last interval (measured), below the 0.999 a verified plan needs, and the
    repairs took 40 -> 80 -> 80 with a check point. With the tension margin (0.51 % of the floor on
    this mesh, planner.transcription.margins) the first solve is the verified plan: no repair pass,
    its objective within 1e-4 of the repaired optimum 0.0457284106 (results/bench-planar-deploy)."""
    problem = load_problem("bench-planar-deploy")
    floor = problem.bounds.tension_min_N
    plain = solve_verified(_without_margin(problem), max_refinements=0)
    assert plain.solution.status == "optimal" and not plain.verified
    assert plain.verification.checks == {"state_agreement": True, "tension_floor": False, "no_slack": True}
    c = solve_verified(problem)
    assert c.verified, c.solution.mesh_history
    assert c.solution.mesh_history is None and c.timings["repair_passes"] == 0
    assert c.solution.intervals == 40
    assert c.verification.tension_min.tension_N >= 0.999 * floor
    assert abs(c.solution.objective - 0.0457284106) < 1e-4
    _assert_floor_held_independently(problem, c)


def test_the_continuation_on_one_build_is_that_of_two_builds() -> None:
    """margin_solve calls one build's solver on the plain limits and then with the margin; the
    result is that of two separate solves (the plain problem, then the margin warm-started):
    the same bounds, iterations and optimum."""
    problem = load_problem("bench-planar-deploy")
    plain = solve(_without_margin(problem), intervals=12)
    separate = solve(problem, intervals=12, warm_start=plain)
    assert plain.status == separate.status == "optimal"
    sol, start = margin_solve(problem, 12, {})
    assert start.endswith("the tension margin warm-started")
    assert sol.iterations == separate.iterations
    assert sol.objective == pytest.approx(separate.objective, rel=1e-9)
    np.testing.assert_allclose(sol.x, separate.x, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(sol.lbx, separate.lbx)
    np.testing.assert_array_equal(sol.ubg, separate.ubg)
    # The one build is counted once: the pass's build and reference-orbit seconds are those of the
    # build the margin solve used (its own nlpsol included).
    assert sol.timings["build_s"] > 0.0
    spent = sol.timings["build_s"] + sol.timings["reference_orbit_s"]
    assert spent == pytest.approx(sol.build_time_s, rel=1e-9)


@pytest.mark.slow
def test_the_margin_continues_from_the_plain_optimum(monkeypatch: pytest.MonkeyPatch) -> None:
    """Perturbed bench-planar-deploy (robustness case 28): from the simulated guess the plain floor
    and the margin lead IPOPT to different local optima (measured 0.082967 and 0.085972); the
    first solve continues from the plain optimum, so it keeps that basin (measured 0.082983) and
    pays only the margin, and its replay holds the floor (measured 1.0003 of it) on the first pass.
    Both solves run on one build of the mesh, and both are timed."""
    import planner.solving.solve as solve_module

    robustness = _robustness()
    case = robustness.make_cases(8, 20261213)[28]
    problem = robustness.perturb(load_problem(case.problem), case)
    assert problem.mesh.tension_margin
    plain = solve(_without_margin(problem))
    assert plain.status == "optimal"
    builds: list[int] = []
    prepare = solve_module.prepare

    def counted(*args: object, **kwargs: object) -> solve_module.Prepared:
        builds.append(1)
        return prepare(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(solve_module, "prepare", counted)
    c = solve_verified(problem)
    assert c.verified and c.solution.mesh_history is None, c.solution.mesh_history
    # Tighter limits cost something, and no more than the margin's share of the objective.
    assert plain.objective <= c.solution.objective <= plain.objective * (1.0 + 1e-3)
    assert len(builds) == 1
    # Both solves are timed: the pass's solver time is more than the margin solve's own.
    assert c.solution.timings["solve_s"] > c.solution.solve_time_s
    assert c.solution.iterations < plain.iterations


@pytest.mark.slow
def test_a_coarse_benchmark_is_refined_until_the_replay_agrees() -> None:
    """bench-planar-deploy at 20 intervals with the plain floor converges, but its replay dips to
    about 0.86 of the floor near the end; at 40 to 0.9955 (the replay departs from the
    polynomials: doubling), at 80 to just below the floor where the polynomials dip too (an
    exchange pass), then verified.
    Measured: 20 -> 40 -> 80 -> 80 with one extra check point, replay minimum 0.99953 floor."""
    problem = _without_margin(load_problem("bench-planar-deploy"))
    notes: list[str] = []
    c = solve_verified(problem, intervals=20, on_refine=notes.append)
    assert c.verified, c.solution.message
    hist = c.solution.mesh_history
    assert [h["intervals"] for h in hist][:3] == [20, 40, 80]
    assert all(h["status"] == "optimal" and not h["verified"] for h in hist[:-1])
    # At 20 intervals the states also miss the 0.1 % claim (scaled error about 2.6); after that only
    # the tension floor fails.
    assert "tension_floor" in hist[0]["failed_checks"]
    assert set(hist[0]["failed_checks"]) <= {"tension_floor", "state_agreement"}
    assert all(h["failed_checks"] == ["tension_floor"] for h in hist[1:-1])
    assert hist[-1]["verified"] and hist[-1]["failed_checks"] == []
    assert "at 20 intervals: solving again at 40" in notes[0]
    assert c.verification.tension_min.tension_N >= 0.999 * problem.bounds.tension_min_N
    # The refined optimum is the benchmark's best one (0.0457275 on 160 uniform intervals,
    # tests/solving/test_refine.py), not the other local optimum 0.05288.
    assert c.solution.objective == pytest.approx(0.0457275, rel=1e-3)
    # One timing entry per pass, on the same meshes; the stages sum to the sequence's figures.
    t = c.timings
    assert [p["intervals"] for p in t["passes"]] == [h["intervals"] for h in hist]
    assert t["repair_passes"] == len(hist) - 1 and t["repairs_s"] > 0.0
    assert t["solve_s"] == pytest.approx(sum(h["solve_time_s"] for h in hist), rel=1e-12)
    for p in t["passes"]:
        assert p["build_s"] > 0.0 and p["solve_s"] > 0.0 and p["verification_s"] > 0.0
        assert sum(p[k] for k in PASS_STAGES[:7] + PASS_STAGES[10:]) <= p["total_s"]
    assert t["passes"][0]["repair_analysis_s"] == 0.0 and t["passes"][-1]["repair_analysis_s"] > 0.0


@pytest.mark.slow
def test_no_refinement_when_disabled_or_stopped_by_the_clock() -> None:
    problem = load_problem("bench-planar-deploy")
    c = solve_verified(problem, intervals=20, max_refinements=0)
    assert not c.verified and c.solution.mesh_history is None
    # A wall-clock limit is the user's budget, not a mesh or strategy problem: no second pass.
    c = solve_verified(problem, intervals=20, options={"ipopt.max_wall_time": 1e-3})
    assert c.solution.solver_status == "Maximum_WallTime_Exceeded" and c.solution.mesh_history is None
    # The time limit covers every pass: with only MIN_PASS_S in all, the first pass (build and
    # solve) leaves less than that, so a run that does not converge is not retried.
    c = solve_verified(problem, intervals=20, options={"ipopt.max_iter": 2}, time_limit_s=MIN_PASS_S)
    assert c.solution.solver_status == "Maximum_Iterations_Exceeded" and c.solution.mesh_history is None


@pytest.mark.slow
def test_a_run_that_does_not_converge_is_retried_with_probing_then_on_a_finer_mesh() -> None:
    """Two iterations converge nowhere: the ladder is the same mesh with the probing oracle, then
    the doubled mesh from the simulated guess, each pass recorded."""
    problem = load_problem("bench-planar-deploy")
    notes: list[str] = []
    c = solve_verified(problem, intervals=20, max_refinements=1, options={"ipopt.max_iter": 2},
                       on_refine=notes.append)
    hist = c.solution.mesh_history
    assert [h["intervals"] for h in hist] == [20, 20, 40]
    assert [h["status"] for h in hist] == ["failed"] * 3 and not c.verified
    assert hist[1]["start"] == "simulated guess, mu_oracle = probing"
    assert hist[2]["start"] == "simulated guess (no convergence before)"
    assert len(notes) == 2 and "Maximum_Iterations_Exceeded" in notes[0] and "probing" in notes[0]
    assert "at 20 intervals: solving again at 40" in notes[1]


@pytest.mark.slow
def test_the_probing_retry_rescues_a_stalled_halo_hold() -> None:
    """halo-hold without the probing oracle its file sets: IPOPT's default adaptive barrier
    leaves the nearly feasible guess (infeasibility 1e-3 -> ~1) and takes 26 iterations to
    recover (over 1.04 periods it may not recover in 150; where it stalls depends on round-off),
    so with a 15-iteration limit the first pass fails and the automatic retry with the probing
    oracle converges (9 iterations measured) to a verified optimum."""
    p = load_problem("halo-hold")
    own = tuple((k, v) for k, v in p.solver.options if k != "mu_oracle")
    assert len(own) == len(p.solver.options) - 1
    problem = dataclasses.replace(p, solver=dataclasses.replace(p.solver, options=own))
    c = solve_verified(problem, options={"ipopt.max_iter": 15})
    hist = c.solution.mesh_history
    assert hist[0]["status"] == "failed" and hist[0]["iterations"] == 15
    assert hist[1]["intervals"] == hist[0]["intervals"] and hist[1]["start"].endswith("probing")
    assert c.verified and hist[1]["iterations"] <= 15, c.solution.message


def test_the_fallback_applies_to_ipopt_with_its_default_barrier_only() -> None:
    problem = load_problem("reshape")
    alt = _fallback(problem, {"options": {"ipopt.tol": 1e-9}})
    assert alt is not None and alt["options"] == {"ipopt.tol": 1e-9, **FALLBACK_IPOPT_OPTIONS}
    assert _fallback(problem, {"backend": "fatrop"}) is None
    assert _fallback(problem, {"options": {"mu_oracle": "loqo"}}) is None
    assert _fallback(problem, {"options": {"ipopt.mu_strategy": "monotone"}}) is None


@pytest.mark.slow
def test_adaptive_first_pass_records_its_error_history() -> None:
    """With refine_tol the first pass is planner.solving.refine.solve_adaptive; its passes (with
    their error estimates) open the mesh history, the last one carries the verification."""
    problem = load_problem("reshape")
    c = solve_verified(problem, intervals=10, refine_tol=1e-4)
    hist = c.solution.mesh_history
    assert hist[0]["intervals"] == 10 and "max_error" in hist[0]
    assert hist[-1]["max_error"] <= 1e-4 and hist[-1]["verified"] and c.verified
    assert [h["intervals"] for h in hist] == sorted(h["intervals"] for h in hist)


def test_split_extra_carries_the_points_to_the_halves() -> None:
    out = _split_extra([np.array([0.25, 0.75]), np.zeros(0), np.array([0.1])])
    np.testing.assert_allclose(np.concatenate(out), [0.5, 0.5, 0.2])
    assert [o.size for o in out] == [1, 1, 0, 0, 1, 0]


@pytest.mark.slow
def test_a_tension_dip_between_check_points_is_repaired_by_the_exchange() -> None:
    """Perturbed deploy-min-time (robustness case 30, benchmarks/robustness.py): converged at 30
    intervals, states agree, but the replay dips to 0.91 of the floor inside intervals (and stayed
    below it after doubling to 60 and 120 intervals). One exchange pass adds a check point at each
    dip the polynomials account for and lifts the replay's minimum to within 1 % of the floor on
    the same mesh (measured: 3 points, 13 iterations, 0.993 of the floor)."""
    problem = _without_margin(_robustness_case(30))
    # Without the control-hull bounds the problem file now sets (the exchange alone is tested).
    problem = dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, hull_checks=False))
    first = check(problem, solve(problem))
    floor = problem.bounds.tension_min_N
    assert first.verification.checks["state_agreement"] and not first.verification.checks["tension_floor"]
    assert first.verification.tension_min.tension_N < 0.95 * floor
    extra = exchanged_checks(problem, first)
    assert extra is not None and 0 < sum(e.size for e in extra) <= 6
    second = check(problem, solve(problem, breaks=first.solution.breaks_hill / first.solution.breaks_hill[-1],
                                  warm_start=first.solution, extra_checks=extra))
    assert second.solution.status == "optimal"
    assert second.verification.tension_min.tension_N >= 0.99 * floor


def _assert_floor_held_independently(problem: Problem, checked: Checked) -> None:
    """The replay keeps 99.9 % of the floor and the independent re-simulation of the exported
    plan (benchmarks/robustness.py) passes."""
    floor = problem.bounds.tension_min_N
    assert checked.verification.tension_min.tension_N >= 0.999 * floor
    with tempfile.TemporaryDirectory() as tmp:
        write_results(tmp, problem, checked.solution, checked.verification, checked.kkt, wall_time_s=0.0,
                      figures=False)
        independent = _robustness().resimulate(Path(tmp))
    assert independent["passed"], independent


@pytest.mark.slow
def test_a_floor_riding_plan_is_verified_only_when_the_replay_holds() -> None:
    """Perturbed deploy-min-time (robustness case 44): a plan riding the floor that once passed the
    package's replay while an independent re-simulation found it 1.2 % below the floor (a dip
    between the fine-grid points, now sampled around every local minimum). With the problem's
    control-hull bounds it verifies after one exchange round (measured: 30 intervals, 5 check
    points, replay 0.99901 of the floor), and the independent re-simulation agrees."""
    problem = _robustness_case(44)
    assert problem.mesh.hull_checks
    checked = solve_verified(problem)
    assert checked.verified, checked.solution.mesh_history
    _assert_floor_held_independently(problem, checked)


@pytest.mark.slow
def test_a_reel_overshooting_its_limit_between_nodes_gets_the_hull_bounds() -> None:
    """Robustness case 44 without the problem file's hull bounds: the bang-coast-bang reel
    overshoots its acceleration limit between the nodes and the replay dips below the floor
    there; the repair switches the hull bounds on (recorded in the solution and its mesh
    history) and the plan verifies, the independent re-simulation agreeing."""
    problem = _without_margin(_robustness_case(44))
    problem = dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, hull_checks=False))
    reasons: list[str] = []
    checked = solve_verified(problem, on_refine=reasons.append)
    history = checked.solution.mesh_history
    assert history[0]["hull_checks"] is False and history[-1]["hull_checks"] is True, history
    assert any("bounded by their hull" in r for r in reasons), reasons
    assert checked.verified and checked.solution.hull_checks, history
    assert reel_overshoot(problem, checked.solution) <= 1.0 + 1e-6
    _assert_floor_held_independently(problem, checked)


def test_reel_overshoot_reads_the_control_polynomials() -> None:
    """A constant reel acceleration at the limit is at 1; no limit gives 0."""
    problem = load_problem("deploy-min-time")
    sol = solve(problem, intervals=2, options={"max_iter": 0})
    amax = problem.units.accel_mps2_to_rel(problem.bounds.accel_max_mps2)
    at_limit = dataclasses.replace(sol, U=np.full_like(sol.U, amax))
    assert reel_overshoot(problem, at_limit) == pytest.approx(1.0, rel=1e-12)
    free = dataclasses.replace(problem, bounds=dataclasses.replace(problem.bounds, accel_max_mps2=None))
    assert reel_overshoot(free, at_limit) == 0.0


@pytest.mark.slow
def test_a_raising_checkpoint_ends_the_whole_sequence() -> None:
    # 4 intervals cannot resolve the benchmark's spin (the replay disagrees), so without the
    # checkpoint two doubled meshes would follow; the checkpoint after the first solve stops them.
    calls: list[int] = []

    class Stop(Exception):
        pass

    def checkpoint() -> None:
        calls.append(1)
        raise Stop

    with pytest.raises(Stop):
        solve_verified(load_problem("bench-planar-deploy"), intervals=4, max_refinements=2,
                       checkpoint=checkpoint)
    assert calls == [1]
