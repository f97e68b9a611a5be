"""End-to-end solves of bench-planar-deploy and its variants."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from planner.errors import InfeasibleError
from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reels import PiecewisePolynomialReel
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate
from planner.solving.kkt import kkt_check
from planner.solving.solution import Solution
from planner.solving.solve import prepare, run, solve
from planner.transcription.guess import simulated_guess
from planner.transcription.nlp import Transcription

BEST_KNOWN_40 = 0.0457409524
"""Best objective found for bench-planar-deploy at 40 intervals with the default check points
(tension floor also enforced between the nodes) and the default tension margin (the floor raised
by 0.507 % of itself at the nodes and check points, planner.transcription.margins); with the plain
floor it is 0.0457335310. This is the planner's own output, not an
independent reference: a regression value that says the default path still reaches the best
of the local optima the planner found (its optimality rests on the KKT and replay tests).
Without check points (check_points=0) the optimum is 0.0457315537: the default guess and
about 60 alternative reel guesses (cosine over part of the horizon, time-warped, with
phase-shifted and per-tether asymmetric modulations) all reached either that value or
0.0528779; the check points make the floor bind more and cost 2e-6."""


@pytest.fixture(scope="module")
def bench() -> Problem:
    return load_problem("bench-planar-deploy")


@pytest.fixture(scope="module")
def bench_solution(bench: Problem) -> Solution:
    calls: list[tuple[int, float, float, float]] = []
    sol = solve(bench, callback=lambda *a: calls.append(a))
    object.__setattr__(sol, "_calls", calls)  # kept for the callback test
    return sol


def test_bench_solves_to_the_best_known_optimum(bench_solution: Solution) -> None:
    sol = bench_solution
    assert sol.status == "optimal", sol.message
    sol.raise_for_status()
    # The default path (simulated cosine guess) must find the best known local optimum; IPOPT's
    # tol = 1e-8 on the scaled KKT error leaves the objective within ~1e-7 relative of the limit.
    assert sol.objective == pytest.approx(BEST_KNOWN_40, rel=1e-6)
    assert sol.iterations < 40


def test_bench_kkt_residuals(bench: Problem, bench_solution: Solution) -> None:
    ref = reference_orbit(bench.orbit, bench.units)
    tr = Transcription(bench, initial_state(bench, ref), ref)  # the NLP alone, no solver build
    rep = kkt_check(tr.nlp, bench_solution.x, bench_solution.lam_g, bench_solution.lam_x, tr.lbx, tr.ubx,
                    tr.lbg, tr.ubg)
    assert rep.passes(1e-6), rep
    # The report attached by solve() comes from the solver's derivative functions: same figures.
    assert bench_solution.kkt is not None
    assert bench_solution.kkt["stationarity"] == pytest.approx(rep.stationarity, rel=1e-6, abs=1e-12)
    assert max(bench_solution.kkt[k] for k in ("primal_g", "primal_x", "complementarity")) <= 1e-6


def test_callback_reports_every_iteration(bench_solution: Solution) -> None:
    calls = bench_solution._calls  # type: ignore[attr-defined]
    assert len(calls) == bench_solution.iterations + 1  # iteration 0 is the starting point
    assert [c[0] for c in calls] == list(range(len(calls)))
    assert calls[-1][1] == pytest.approx(bench_solution.objective, rel=1e-10)
    assert calls[-1][2] < 1e-7  # final primal infeasibility (scaled)


def test_grid_values_and_polynomials(bench_solution: Solution) -> None:
    sol = bench_solution
    # Tension floor as simple bounds: IPOPT's bound relaxation (1e-8 relative) is the only slack.
    assert sol.tension_N.min() >= 1.982013806e-9 * (1 - 1e-7)
    np.testing.assert_allclose(sol.length_m[-1, -1], 2000.0, rtol=1e-9)
    t = sol.t_hill
    np.testing.assert_allclose(sol.state_at(t[:, 1:].ravel()), sol.X[:, 1:].reshape(-1, sol.X.shape[2]),
                               rtol=1e-12, atol=1e-9)
    pp = sol.lddot_ppoly()
    for k in range(3):
        np.testing.assert_allclose(pp[k](t[:, 1:].ravel() - 1e-13), sol.U[:, :, k].ravel(), rtol=1e-9,
                                   atol=1e-9 * np.abs(sol.U).max())


def test_replay_of_control_polynomials_matches_states(bench: Problem, bench_solution: Solution) -> None:
    """The independent simulator driven by the collocated reel plan reproduces the states."""
    sol = bench_solution
    ref = reference_orbit(bench.orbit, bench.units)
    reel = PiecewisePolynomialReel(sol.lddot_ppoly(), sol.length_m[0, 0], sol.X[0, 0, 21:24])
    traj = simulate(bench.formation.formation(bench.units), initial_state(bench, ref), reel,
                    float(sol.breaks_hill[-1]), rtol=1e-10, t_eval=sol.t_hill[:, -1])
    err = np.abs(traj.r - sol.r_m[:, -1]).max() / 1000.0
    # Radau-3 on 40 intervals: the interpolation error of the state is ~1e-4 of the tether length.
    assert err < 1e-3


def test_save_load_roundtrip_and_warm_start(bench: Problem, bench_solution: Solution, tmp_path: Path) -> None:
    path = bench_solution.save(tmp_path / "solution.npz")
    back = Solution.load(path)
    for name in ("x", "lam_g", "lam_x", "X", "U", "Z", "t_hill", "breaks_hill", "lbx", "ubg"):
        np.testing.assert_array_equal(getattr(back, name), getattr(bench_solution, name))
    assert (back.status, back.objective, back.iterations) == ("optimal", bench_solution.objective,
                                                              bench_solution.iterations)
    warm = solve(bench, warm_start=back)
    assert warm.status == "optimal" and warm.iterations <= 3
    # The warm start may polish the point further: IPOPT stops within ~1e-7 relative of the limit.
    assert warm.objective == pytest.approx(bench_solution.objective, rel=1e-6)


def test_free_final_time(bench: Problem) -> None:
    n = bench.units.n_radps
    ends = []
    for weight in (0.05, 1.0):
        prob = dataclasses.replace(
            bench, horizon=dataclasses.replace(bench.horizon, free_final_time=True, duration_min_s=1.0 / n,
                                               duration_max_s=3.0 / n),
            objective=dataclasses.replace(bench.objective, final_time=weight))
        sol = solve(prob, intervals=20)
        assert sol.status == "optimal", sol.message
        t_end = float(sol.breaks_hill[-1])
        assert 1.0 - 1e-9 <= t_end <= 3.0 + 1e-9
        np.testing.assert_allclose(sol.t_hill[-1, -1], t_end)
        ends.append(t_end)
    # A heavier time weight must shorten the maneuver (observed: 2.03/n at 0.05).
    assert ends[1] < ends[0] - 0.05


def test_infeasible_variant_names_the_family(bench: Problem) -> None:
    """1 km of extra length in 0.3/n needs ~3.3 l0 n of reel rate; the limit is 2 l0 n.

    The pre-solve check reports it without running IPOPT: at most 2 l0 n x 0.3/n = 600 m.
    """
    n = bench.units.n_radps
    prob = dataclasses.replace(bench, horizon=dataclasses.replace(bench.horizon, duration_s=0.3 / n))
    sol = solve(prob, intervals=20)
    assert sol.status == "infeasible" and sol.iterations == 0
    assert "reel rate limit on tethers 1, 2 and 3 cannot be met" in sol.message
    assert "change by 1000 m" in sol.message and "allows 600 m" in sol.message
    with pytest.raises(InfeasibleError):
        sol.raise_for_status()


def test_deploy_too_fast_is_infeasible_before_the_solve(tmp_path: Path) -> None:
    """tests/data/deploy-too-fast.toml: 1000 m in one day at 4e-4 m/s (at most 34.56 m)."""
    data = Path(__file__).parents[1] / "data" / "deploy-too-fast.toml"
    problem = load_problem(str(data))
    sol = solve(problem)
    assert sol.status == "infeasible" and sol.solver_status == "Not_Solved_Infeasible_Request"
    assert "allows 34.56 m" in sol.message and "1 d" in sol.message
    assert sol.kkt is not None and sol.kkt["primal_g"] > 1e-6
    back = Solution.load(sol.save(tmp_path / "solution.npz"))  # exports can write and reload it
    assert back.status == "infeasible" and back.message == sol.message


def test_time_limit_is_a_clear_failure(bench: Problem) -> None:
    sol = solve(bench, intervals=10, time_limit_s=1e-3)
    assert sol.status == "failed" and sol.solver_status == "Maximum_WallTime_Exceeded"
    assert "--time-limit-s" in sol.message


def test_acceptable_level_needs_the_independent_kkt_check() -> None:
    from planner.solving.kkt import KKTReport
    from planner.solving.solve import classify

    good = KKTReport(1e-9, 1e-9, 0.0, 1e-10, 0.0, 1.0)
    bad = KKTReport(1e-3, 1e-9, 0.0, 1e-10, 0.0, 1.0)
    tr = None  # not consulted for these statuses
    assert classify("Solved_To_Acceptable_Level", tr, np.zeros(1), good) == "optimal"  # type: ignore[arg-type]
    assert classify("Solved_To_Acceptable_Level", tr, np.zeros(1), bad) == "failed"  # type: ignore[arg-type]
    assert classify("Maximum_Iterations_Exceeded", tr, np.zeros(1), good) == "failed"  # type: ignore[arg-type]


@pytest.mark.parametrize("variant", [{"explicit_starts": True}, {"graph": "map"}])
def test_transcription_variants_reach_the_same_optimum(bench: Problem, variant: dict) -> None:
    """The stage form with explicit interval starts, and the mapped MX graph, solve the same NLP."""
    base = solve(bench, intervals=20)
    prep = prepare(bench, intervals=20, **variant)
    sol = run(prep, simulated_guess(prep.transcription, prep.initial))
    assert sol.status == "optimal", sol.message
    # Same optimum to IPOPT's tolerance (the objective is normalised, O(0.05)).
    assert sol.objective == pytest.approx(base.objective, rel=1e-6)
    np.testing.assert_allclose(sol.X[:, -1], base.X[:, -1], rtol=0, atol=1e-3 * np.abs(base.X).max())


@pytest.mark.slow
def test_mesh_refinement_converges(bench: Problem) -> None:
    """Objective at 20, 40, 80, 160 intervals from the default (simulated) guess on each mesh.

    Continuation (warm start interpolated from the previous mesh) reaches the same optima but took
    more iterations than the simulated guess (19 vs 11 at 40, 36 vs 12 at 160), so it is not used.
    Without check points, so that every mesh discretises the same continuous problem (the check
    points add between-node constraints that themselves change with the mesh: with them the last
    difference is 1.2e-5 relative instead of 8e-6).
    """
    # The tension margin off too: it falls with the mesh (tests/transcription/test_margins.py).
    plain = dataclasses.replace(bench, mesh=dataclasses.replace(bench.mesh, tension_margin=False))
    sols = []
    for n in (20, 40, 80, 160):
        sol = solve(plain, intervals=n, check_points=0)
        assert sol.status == "optimal", (n, sol.message)
        sols.append(sol)
    J = np.array([s.objective for s in sols])
    diffs = np.abs(np.diff(J))
    # Observed J = 0.0457433, 0.0457316, 0.0457275, 0.0457278 (differences 1.2e-5, 4.1e-6, 3.5e-7:
    # ratios 2.9 and 11.6 per halving, the last change below 1e-5 relative).
    assert np.all(diffs[1:] < diffs[:-1] / 2.0), J
    assert diffs[-1] < 1e-5 * J[-1]
    # The solutions agree: lengths on the coarse grid's interval ends within 0.5 % of l0.
    coarse, fine = sols[1], sols[-1]
    t = coarse.t_hill[:, -1]
    l_fine = fine.state_at(t)[:, 18:21]
    assert np.abs(l_fine - coarse.length_m[:, -1]).max() < 5.0


def test_check_points_keep_the_replayed_tension_above_the_floor(bench: Problem,
                                                                bench_solution: Solution) -> None:
    """Without check points the replay dips 3.7 % below the floor at 40 intervals.

    With the default check points on the plain floor the replay's fine-grid minimum is 0.9955 of
    the floor (measured): what remains is the collocation's state error at this mesh (the
    polynomials themselves stay above the floor at every check point), short of the 0.1 % the
    verification claims (tests/solving/test_verified_solve.py). With the default tension margin
    as well the replay keeps the floor (measured 1.0007 of it).
    """
    from planner.solving.verify import verify

    check = verify(bench, bench_solution)
    assert check.tension_min.tension_N >= 0.999 * bench.bounds.tension_min_N
    assert check.checks["state_agreement"] and check.checks["tension_floor"]


def test_progress_gradient_from_the_blocks_equals_the_flat_one() -> None:
    """The progress display's dual infeasibility ``grad f + J^T lam`` from the assembled Jacobian
    equals the gradient of the flat Lagrangian (to round-off, at a random point)."""
    from planner.solving.solve import _ProgressCallback
    from planner.transcription.blocks import block_derivatives

    prep = prepare(load_problem("deploy"), intervals=3, derivatives="flat")
    tr = prep.transcription
    rng = np.random.default_rng(4)
    x = np.clip(simulated_guess(tr, prep.initial).x, tr.lbx, tr.ubx) * (1.0 + 1e-3 * rng.normal(size=tr.nw))
    lam = rng.normal(size=tr.ng)
    flat = _ProgressCallback(tr, lambda *a: None)
    blocks = _ProgressCallback(tr, lambda *a: None, block_derivatives(tr))
    a, b = (np.asarray(cb.grad_l(x, lam)).ravel() for cb in (flat, blocks))
    assert np.abs(a).max() > 0.0
    np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-11 * np.abs(a).max())
