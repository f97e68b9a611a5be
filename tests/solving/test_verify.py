"""Verification by simulator replay: agreement, detection of a wrong plan, fine grid, tensions, delta-v."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.interpolate import PPoly

from planner.physics.constants import DEFAULT_UNITS
from planner.problem.files import load_problem
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate, tension_on_grid
from planner.solving import verify as vf
from planner.solving.solution import Solution
from planner.solving.solve import solve

INTERVALS = 40
"""The benchmark's own mesh: its node error is 2.6 times the 0.1 % claim at 20 intervals and falls
as h^5, to about 0.08 of it here."""


@pytest.fixture(scope="module")
def bench() -> Problem:
    return load_problem("bench-planar-deploy")


@pytest.fixture(scope="module")
def bench_solution(bench: Problem) -> Solution:
    sol = solve(bench, intervals=INTERVALS)
    assert sol.status == "optimal", sol.message
    return sol


@pytest.fixture(scope="module")
def bench_check(bench: Problem, bench_solution: Solution) -> vf.Verification:
    return vf.verify(bench, bench_solution)


def test_replay_agrees_with_the_collocation(bench_check: vf.Verification) -> None:
    a = bench_check.agreement
    assert bench_check.checks["state_agreement"]
    assert a.scaled_error <= 1.0
    # The replay starts from the solution's initial node: the error there is round-off only.
    assert a.scaled_error_nodes[0] < 1e-10
    assert a.scaled_error_nodes.size == INTERVALS * 3 + 1
    # The reel is the exact antiderivative of the collocated lddot, so rates agree to round-off
    # (the rate state is the integral of the control polynomial, exact for Radau).
    assert a.rate_error_mps < 1e-15
    assert bench_check.max_drift < 1e-7
    assert bench_check.first_slack_time_s is None


def test_a_wrong_plan_is_detected(bench: Problem, bench_solution: Solution) -> None:
    # Reel accelerations 5 % too large move the lengths by ~50 m over the maneuver, fifty times the
    # claimed 0.1 % of the 1 km reference: the replay must disagree.
    U = bench_solution.U.copy()
    U[..., :3] *= 1.05
    wrong = dataclasses.replace(bench_solution, U=U)
    check = vf.verify(bench, wrong)
    assert check.agreement.scaled_error > 1.0
    assert not check.checks["state_agreement"]
    assert not check.passed


def test_fine_grid_has_both_limits_and_ten_times_the_mesh() -> None:
    breaks = np.linspace(0.0, 2.0, 5)
    t, label = vf.fine_grid(breaks, 30)
    assert t.size >= 10 * 3 * (breaks.size - 1)
    for b in breaks[1:-1]:
        assert np.any(t == b)  # right limit: the next interval's start
        assert np.any(t == np.nextafter(b, -np.inf))  # left limit: the interval's end
    assert np.all(np.abs(label - t) <= 1e-15)


def test_tension_minimum_is_the_replay_minimum(bench: Problem, bench_solution: Solution,
                                               bench_check: vf.Verification) -> None:
    traj = bench_check.trajectory
    nodes = vf.node_times(bench_solution)
    at_nodes = tension_on_grid(traj, nodes)
    assert bench_check.tension_min.tension_N <= at_nodes.min()
    # A grid twice as fine finds the same minimum to 1e-3 of the floor: the tension is smooth
    # within an interval and both one-sided limits at the breaks are on the grid already.
    t2, _ = vf.fine_grid(bench_solution.breaks_hill, 2 * vf.FINE_PER_INTERVAL)
    denser = tension_on_grid(traj, t2).min()
    assert abs(denser - bench_check.tension_min.tension_N) <= 1e-3 * bench.bounds.tension_min_N
    assert 1 <= bench_check.tension_min.tether <= 3


def test_the_reported_minimum_is_at_or_below_any_finer_grid(bench: Problem, bench_solution: Solution,
                                                             bench_check: vf.Verification) -> None:
    """near_extremes samples around the grid's lowest points, so a grid 8 times finer (and offset)
    finds no lower tension than the verification reports, beyond round-off of the dense output."""
    traj, b = bench_check.trajectory, bench_solution.breaks_hill
    s = (np.arange(8 * vf.FINE_PER_INTERVAL) + 0.37) / (8 * vf.FINE_PER_INTERVAL)
    t = (b[:-1, None] + np.diff(b)[:, None] * s[None, :]).ravel()
    floor = bench.bounds.tension_min_N
    assert tension_on_grid(traj, t).min() >= bench_check.tension_min.tension_N - 1e-9 * floor


def test_floor_check_fails_when_the_plan_is_below(bench: Problem, bench_solution: Solution,
                                                  bench_check: vf.Verification) -> None:
    achieved = bench_check.tension_min.tension_N
    raised = dataclasses.replace(bench, bounds=dataclasses.replace(bench.bounds,
                                                                   tension_min_N=1.05 * achieved))
    check = vf.verify(raised, bench_solution)
    assert not check.checks["tension_floor"]
    assert not check.passed
    bounds = dataclasses.replace(bench.bounds, tension_min_N=0.995 * achieved, tension_max_N=0.5 * achieved)
    lowered = dataclasses.replace(bench, bounds=bounds)
    check = vf.verify(lowered, bench_solution)
    assert check.checks["tension_floor"]
    assert not check.checks["tension_ceiling"]


def test_control_polynomials_interpolate_the_collocated_values(bench_solution: Solution) -> None:
    sol = bench_solution
    poly = vf.control_ppoly(sol, slice(0, 3))
    t = sol.t_hill[:, 1:]
    # Left limits at the interval ends (the last Radau point is the interval's right end).
    t_eval = t.copy()
    t_eval[:, -1] = np.nextafter(t[:, -1], -np.inf)
    values = poly(t_eval.ravel()).reshape(*t.shape, 3)
    # 1e-12 relative: round-off of the monomial form on intervals of 0.1 Hill time.
    assert values == pytest.approx(sol.U[..., :3], rel=1e-12, abs=1e-12 * np.abs(sol.U).max())
    mine = np.stack([p.c for p in sol.lddot_ppoly()], axis=-1)
    # Same coefficients as the Solution's own reel polynomials up to summation order.
    assert np.allclose(poly.c, mine, rtol=1e-12, atol=1e-12 * np.abs(mine).max())


def test_station_keeping_input_is_replayed(bench: Problem) -> None:
    # reshape has station keeping; replace its (tiny) collocated u_sk by a constant and compare the
    # replay with a direct simulation under the same constant input: identical up to integration.
    prob = load_problem("reshape")
    sol = solve(prob, intervals=10)
    assert sol.status == "optimal", sol.message
    u0 = np.array([2e-9, -1e-9, 5e-10])  # Hill acceleration units (~1e-13 m/s^2)
    U = sol.U.copy()
    U[..., 3:6] = u0
    forced = dataclasses.replace(sol, U=U)
    traj = vf.replay(prob, forced)
    reel, usk = vf.replay_inputs(forced)
    assert usk is not None
    direct = simulate(prob.formation.formation(prob.units), vf.initial_node_state(forced), reel,
                      float(sol.breaks_hill[-1]), usk=lambda t: u0, rtol=1e-10)
    t = np.linspace(0.0, float(sol.breaks_hill[-1]), 50)
    moved = np.max(np.abs(traj.sample(t).R - vf.replay(prob, sol).sample(t).R))
    assert moved > 1e-10  # the input does move the CM (about 2e-9 t^2 / 2 in Hill units)
    # 1e-12 Hill units (2 mm): both runs integrate the same equations at rtol 1e-10.
    assert np.max(np.abs(traj.sample(t).R - direct.sample(t).R)) < 1e-12


def test_delta_v_of_a_constant_input() -> None:
    # |u| = 5e-9 Hill accelerations for 2 Hill times: dv = 1e-8 L_H n (m/s).
    breaks = np.linspace(0.0, 2.0, 5)
    c = np.zeros((1, 4, 3))
    c[0, :, :] = [3e-9, 4e-9, 0.0]
    poly = PPoly(c, breaks)
    dv = vf.station_keeping_delta_v_mps(SimpleNamespace(breaks_hill=breaks), poly, DEFAULT_UNITS)
    assert dv == pytest.approx(1e-8 * DEFAULT_UNITS.velocity_mps, rel=1e-12)


def test_summary_figures_are_plain_json(bench_check: vf.Verification) -> None:
    data = json.loads(json.dumps(bench_check.as_dict()))
    for key in ("scaled_state_error", "state_rtol", "tension_min_N", "tension_min_time_s",
                "tension_min_tether", "collocation_tension_min_N", "max_constraint_drift",
                "station_keeping_delta_v_mps", "checks"):
        assert key in data
    assert data["checks"] == bench_check.checks


def test_kkt_report_of_the_solution(bench: Problem, bench_solution: Solution) -> None:
    rep = vf.kkt_report(bench, bench_solution)
    assert rep.passes(1e-6), rep
    with pytest.raises(ValueError, match="does not belong"):
        vf.kkt_report(load_problem("deploy"), bench_solution)


def test_reel_limit_ratios(bench: Problem, bench_solution: Solution, bench_check: vf.Verification) -> None:
    ratios = bench_check.reel_limits
    assert ratios["accel_max_ratio"] is None  # the benchmark sets no acceleration limit
    # The benchmark's rate peaks near 1.5e-4 m/s against its 3.98e-4 m/s limit.
    assert 0.2 < ratios["rate_max_ratio"] < 1.0
    peak = float(np.max(np.abs(bench_solution.accel_mps2)))
    limited = dataclasses.replace(bench, bounds=dataclasses.replace(bench.bounds, accel_max_mps2=0.5 * peak))
    # The replayed polynomials reach at least the collocated peak: twice a limit set at half of it.
    assert vf.verify(limited, bench_solution).reel_limits["accel_max_ratio"] >= 2.0 * (1.0 - 1e-9)


def test_extreme_picks_find_every_local_extreme_not_only_the_lowest() -> None:
    """A dip whose grid values are not among a few lowest ones is still refined around (robustness
    case 44: a plan riding the floor in several intervals hid a dip to 0.986 of it)."""
    t = np.arange(12.0)
    # Six shallow minima at 1.000x and, at t = 9-10, a dip whose grid values are higher (1.0015).
    low = np.array([1.2, 1.0008, 1.2, 1.0008, 1.2, 1.0009, 1.2, 1.0009, 1.2, 1.0015, 1.0016, 1.3])
    T = np.column_stack([low, np.linspace(5.0, 6.0, 12)])
    rng = np.random.default_rng(3)
    perm = rng.permutation(t.size)  # any order (the verification appends the nodes to its grid)
    picks = vf.extreme_picks(t[perm], T[perm])
    # Tether 1's minima (1, 3, 5, 7, 9) and maxima (0, 2, 4, 6, 8, 11); tether 2's ends; not 10,
    # which lies on the dip's rising side.
    np.testing.assert_array_equal(picks, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11])


def test_flat_ends_only_skips_the_inside_of_a_run_of_equal_values() -> None:
    """Of a run of equal values (a slack unilateral tether's zero tension) only its ends are picked,
    which border the slack event and the re-tautening; the other extremes are those of the plain
    picks."""
    t = np.arange(12.0)
    low = np.array([1.2, 1.0008, 1.2, 1.0008, 1.2, 1.0009, 1.2, 1.0009, 1.2, 1.0015, 1.0016, 1.3])
    slack = np.array([3.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.5, 2.5, 2.0, 2.2])
    perm = np.random.default_rng(3).permutation(t.size)
    plain = vf.extreme_picks(t[perm], low[perm, None])
    np.testing.assert_array_equal(vf.extreme_picks(t[perm], low[perm, None], flat_ends_only=True), plain)
    np.testing.assert_array_equal(vf.extreme_picks(t[perm], slack[perm, None], flat_ends_only=True),
                                  [0, 3, 7, 9, 10, 11])
    # Without it every point of the flat run is both a minimum and a maximum.
    assert set(range(3, 8)) <= set(vf.extreme_picks(t, slack[:, None]).tolist())
