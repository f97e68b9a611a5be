"""Scenario plans solved and verified (:func:`planner.solving.scenarios.solve_scenarios`)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from planner.errors import InputError, SolveError
from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.problem.scenarios import scenario_problems
from planner.problem.spec import Problem
from planner.problem.uncertainty import parse_uncertainty
from planner.solving.scenarios import solve_scenarios
from planner.solving.solve import solve
from planner.transcription.nlp import Transcription

INTERVALS = 12
"""Few intervals: the properties below hold on any mesh (the replay may then fail, which they do not need)."""

SPREAD = parse_uncertainty("[initial]\nspin_rate_fraction = 0.01\n[satellites]\nmass_fraction = 0.05\n",
                           "<test>", 3)


@pytest.fixture(scope="module")
def bench() -> Problem:
    return load_problem("bench-planar-deploy")


@pytest.fixture(scope="module")
def single(bench: Problem):
    return solve(bench, intervals=INTERVALS)


@pytest.mark.slow
def test_one_scenario_is_the_single_solve(bench: Problem, single) -> None:
    """K = 1 is the single-scenario NLP from the same guess: the same optimum (IPOPT's tol 1e-8)."""
    res = solve_scenarios(bench, [bench], intervals=INTERVALS)
    assert single.status == "optimal" and res.status == "optimal"
    assert res.objective == pytest.approx(single.objective, rel=1e-8, abs=1e-10)
    np.testing.assert_allclose(res.solution.U, single.U, rtol=0, atol=1e-8 * np.abs(single.U).max())
    assert len(res.scenarios) == 1 and res.objectives == [res.objective]
    assert res.verified == res.scenarios[0].verified
    assert set(res.timings) >= {"build_s", "solve_s", "verification_s"} and res.iterations > 0


@pytest.mark.slow
def test_copies_give_the_single_plan(bench: Problem, single) -> None:
    """Three copies of one problem: the mean of three equal objectives, the same plan. IPOPT stops at
    its tol 1e-8 from another iterate path: the objective agrees to 1e-6 (relative), the controls,
    to which it is flat at the optimum (a control error e changes it by O(e^2)), to 1e-4 of their
    largest value (2.3e-5 measured)."""
    res = solve_scenarios(bench, [bench, bench, bench], intervals=INTERVALS)
    assert res.status == "optimal"
    assert res.objective == pytest.approx(single.objective, rel=1e-6)
    for c in res.scenarios:
        np.testing.assert_allclose(c.solution.U, single.U, rtol=0, atol=1e-4 * np.abs(single.U).max())
        np.testing.assert_allclose(c.solution.X, single.X, rtol=0, atol=1e-4 * np.abs(single.X).max())


@pytest.mark.slow
def test_two_scenarios_share_the_plan_and_keep_their_floors(bench: Problem) -> None:
    """The nominal and its lightest, slowest corner (5 % masses, 1 % spin at 2 sigma): one reel plan,
    two trajectories, every node of each above its own floor, and the objective the mean of each
    scenario's objective evaluated by its own single-scenario transcription at its slice."""
    problems = scenario_problems(bench, SPREAD, 2, selection="worst")
    res = solve_scenarios(bench, problems, intervals=INTERVALS)
    assert res.status == "optimal"
    a, b = (c.solution for c in res.scenarios)
    np.testing.assert_array_equal(a.U, b.U)
    assert not np.allclose(a.Z, b.Z, rtol=1e-3)  # other masses and spin: other tensions
    floor = bench.units.force_n_to_rel(bench.bounds.tension_min_N)
    for sol in (a, b):
        assert sol.Z.min() >= floor * (1.0 - 1e-9)  # honor_original_bounds: the floor is exact
    own = []
    for p, sol in zip(problems, (a, b), strict=True):
        ref = reference_orbit(p.orbit, p.units)
        tr = Transcription(p, initial_state(p, ref), ref, intervals=INTERVALS)
        own.append(float(ca.Function("f", [tr.nlp["x"]], [tr.nlp["f"]])(sol.x)))
    np.testing.assert_allclose(res.objectives, own, rtol=1e-12)
    assert res.objective == pytest.approx(np.mean(own), rel=1e-12)
    assert res.verified == all(c.verified for c in res.scenarios)
    assert all(c.verification is not None for c in res.scenarios)  # each replayed in its own model
    if not res.verified:
        assert "scenario" in res.message


def test_bad_arguments(bench: Problem) -> None:
    with pytest.raises(InputError, match="at least one scenario"):
        solve_scenarios(bench, [], intervals=4)
    with pytest.raises(InputError, match="deadline must be a positive"):
        solve_scenarios(bench, [bench], intervals=4, deadline_s=-1.0)
    with pytest.raises(SolveError, match="deadline of 1e-06 s passed"):
        solve_scenarios(bench, [bench], intervals=4, deadline_s=1e-6)


@pytest.mark.slow
def test_a_free_final_time_is_shared(bench: Problem) -> None:
    """With a free final time (weighted in the objective) every scenario ends at the one final time."""
    duration = bench.horizon.duration_s
    horizon = dataclasses.replace(bench.horizon, free_final_time=True, duration_min_s=0.5 * duration,
                                  duration_max_s=2.0 * duration)
    free = dataclasses.replace(bench, horizon=horizon,
                               objective=dataclasses.replace(bench.objective, final_time=0.01))
    res = solve_scenarios(free, scenario_problems(free, SPREAD, 2, selection="worst"), intervals=INTERVALS)
    assert res.status == "optimal"
    a, b = (c.solution for c in res.scenarios)
    assert a.breaks_hill[-1] == b.breaks_hill[-1]
    assert a.breaks_hill[-1] != pytest.approx(bench.units.time_to_hill(duration), rel=1e-6)
    np.testing.assert_array_equal(a.U, b.U)
