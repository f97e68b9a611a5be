"""Floor backoff: the bracketing and bisection on judges with a known threshold, and the sample counts."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from planner.problem.files import load_problem
from planner.problem.spec import RobustSpec
from planner.studies.montecarlo import wilson_interval
from planner.studies.robust import (
    BISECT_RTOL,
    Backoff,
    Judgement,
    Step,
    backoff,
    backoff_search,
    judge_records,
    least_samples,
)

ROOT = Path(__file__).resolve().parents[2]


def threshold_judge(threshold: float, feasible_max: float = math.inf) -> tuple[Any, list[float]]:
    """A pure function of the floor: passes at and above ``threshold``, infeasible above
    ``feasible_max``, objective = the floor (raising the floor costs)."""
    asked: list[float] = []

    def evaluate(index: int, phase: str, floor: float) -> Step:
        asked.append(floor)
        feasible = floor <= feasible_max
        return Step(index, phase, floor, "optimal" if feasible else "infeasible", feasible,
                    floor if feasible else None, floor if feasible else None, None,
                    feasible and floor >= threshold, 0.0)

    return evaluate, asked


def _recorded(result: Backoff, asked: list[float]) -> None:
    assert [s.floor_N for s in result.steps] == asked
    assert [s.index for s in result.steps] == list(range(len(asked)))


@pytest.mark.parametrize("threshold", [1.7, 5.3, 8.0, 37.0])
def test_the_threshold_is_found_within_the_bisection_tolerance(threshold: float) -> None:
    evaluate, asked = threshold_judge(threshold)
    result = backoff_search(1.0, 2.0, 20, None, evaluate)
    _recorded(result, asked)
    assert result.robust and result.stop == "passed"
    chosen = result.steps[result.chosen].floor_N  # type: ignore[index]
    # The bisection keeps lo < threshold <= hi and stops at hi / lo <= 1 + rtol; the chosen (cheapest
    # passing) plan is hi.
    assert threshold <= chosen <= threshold * (1.0 + BISECT_RTOL)
    failing = [s.floor_N for s in result.steps if not s.passed]
    assert chosen / max(failing) <= 1.0 + BISECT_RTOL
    phases = [s.phase for s in result.steps]
    assert phases[0] == "nominal"
    n_bracket = math.ceil(math.log2(threshold))  # floors 2, 4, ... up to the first >= threshold
    assert phases[1:1 + n_bracket] == ["bracket"] * n_bracket
    assert set(phases[1 + n_bracket:]) <= {"bisect"}
    # Bisection in log floor: each bisect floor is the geometric mean of two earlier floors.
    for k, s in enumerate(result.steps):
        if s.phase == "bisect":
            earlier = [t.floor_N for t in result.steps[:k]]
            assert any(math.isclose(s.floor_N, math.sqrt(a * b), rel_tol=1e-12)
                       for a in earlier for b in earlier)
    assert result.price == pytest.approx(chosen / 1.0 - 1.0)


def test_a_plan_that_passes_at_step_0_costs_nothing() -> None:
    evaluate, asked = threshold_judge(0.5)
    result = backoff_search(1.0, 2.0, 8, None, evaluate)
    assert asked == [1.0]
    assert result.chosen == 0 and result.stop == "passed" and result.price == 0.0


def test_infeasible_at_the_top_reports_the_highest_feasible_floor() -> None:
    evaluate, asked = threshold_judge(100.0, feasible_max=10.0)
    result = backoff_search(1.0, 2.0, 8, None, evaluate)
    _recorded(result, asked)
    assert asked == [1.0, 2.0, 4.0, 8.0, 16.0]
    assert not result.robust and result.stop == "infeasible"
    assert result.highest_feasible == 3 and result.plan == 3
    assert result.price == pytest.approx(7.0)


def test_infeasible_nominal_stops_at_once() -> None:
    evaluate, asked = threshold_judge(1.0, feasible_max=0.5)
    result = backoff_search(1.0, 2.0, 8, None, evaluate)
    assert asked == [1.0] and result.stop == "infeasible" and result.plan is None and result.price is None


def test_max_steps_and_floor_max_end_the_search() -> None:
    evaluate, asked = threshold_judge(1000.0)
    result = backoff_search(1.0, 3.0, 3, None, evaluate)
    assert asked == [1.0, 3.0, 9.0, 27.0] and result.stop == "max_steps" and not result.robust
    evaluate, asked = threshold_judge(1000.0)
    result = backoff_search(1.0, 2.0, 8, 5.0, evaluate)
    assert asked == [1.0, 2.0, 4.0, 5.0] and result.stop == "floor_max"
    evaluate, asked = threshold_judge(4.5)
    result = backoff_search(1.0, 2.0, 8, 5.0, evaluate)  # the cap itself passes
    assert asked[:4] == [1.0, 2.0, 4.0, 5.0] and result.robust


def test_max_steps_counts_the_raised_floors_and_keeps_the_best_pass() -> None:
    evaluate, asked = threshold_judge(5.3)
    result = backoff_search(1.0, 2.0, 4, None, evaluate)  # 2, 4, 8 bracket; one bisection
    assert len(asked) == 5 and asked[4] == pytest.approx(math.sqrt(32.0))
    assert result.robust and result.steps[result.chosen].floor_N == pytest.approx(math.sqrt(32.0))  # type: ignore[index]


def test_least_samples_is_the_zero_failure_wilson_bound() -> None:
    # At zero failures the Wilson upper end is z^2 / (n + z^2) (Wilson 1927 with p = 0): <= 1 % needs
    # n >= z^2 (1 - 0.01) / 0.01 = 380.3, i.e. 381 samples; <= 5 % needs 73 (72.99).
    assert least_samples(0.01) == 381
    assert least_samples(0.05) == 73
    for p in (0.01, 0.05, 0.35):
        n = least_samples(p)
        assert wilson_interval(0, n)[1] <= p < wilson_interval(0, n - 1)[1]


def _record(over_floor: float, slack: bool) -> dict[str, Any]:
    return {"status": "ok", "outcomes": {"min_tension_over_floor": over_floor, "slack": slack}}


def test_records_are_judged_against_the_problem_floor() -> None:
    # Plan solved at 4 N (the problem's floor 1 N): over-floor ratios are relative to 4 N.
    records = [_record(0.5, False), _record(0.2, False), _record(-0.1, True), {"status": "failed"}]
    j = judge_records(records, 4.0, 1.0, "floor")
    assert (j.samples, j.slack, j.below_floor) == (4, 2, 3)  # 2 N passes; 0.8 N and -0.4 N do not
    assert j.count == 3 and j.least_tension_N == pytest.approx(-0.4)
    assert judge_records(records, 4.0, 1.0, "slack").count == 2
    assert j.interval == wilson_interval(3, 4)


def _fake_solve(threshold: float) -> tuple[Any, list[float]]:
    floors: list[float] = []

    def solve(problem: Any, **kwargs: Any) -> Any:
        floor = problem.bounds.tension_min_N
        floors.append(floor)
        sol = SimpleNamespace(status="optimal", objective=floor * 1e9)
        ver = SimpleNamespace(tension_min=SimpleNamespace(tension_N=1.5 * floor))
        return SimpleNamespace(solution=sol, verification=ver, kkt=None, verified=True, timings={})

    return solve, floors


def test_backoff_solves_each_floor_and_judges_each_plan() -> None:
    problem = load_problem("deploy")  # floor 2e-9 N
    floor0 = problem.bounds.tension_min_N
    solve, floors = _fake_solve(0.0)

    def judge(index: int, raised: Any, checked: Any) -> Judgement:
        # Failing samples fall from 8 of 8 at the floor to 0 at 6 times it.
        bad = 0 if raised.bounds.tension_min_N >= 6 * floor0 else 8
        return Judgement(8, bad, bad, checked.verification.tension_min.tension_N, "slack")

    spec = RobustSpec(method="backoff", max_slack_probability=0.35)
    seen: list[Step] = []
    result, plans = backoff(problem, spec, judge, solve, on_step=seen.append, intervals=7)
    assert floors[:4] == pytest.approx([floor0, 2 * floor0, 4 * floor0, 8 * floor0])
    assert seen == list(result.steps) and set(plans) == {s.index for s in result.steps}
    assert all(plans[s.index][0].bounds.tension_min_N == s.floor_N for s in result.steps)
    chosen = result.steps[result.chosen]  # type: ignore[index]
    assert 6 * floor0 <= chosen.floor_N <= 6 * floor0 * (1 + BISECT_RTOL)
    assert chosen.judgement is not None and chosen.judgement.interval[1] <= 0.35


def test_a_floor_at_the_ceiling_is_infeasible_without_a_solve() -> None:
    import dataclasses

    problem = load_problem("deploy")
    floor0 = problem.bounds.tension_min_N
    bounds = dataclasses.replace(problem.bounds, tension_max_N=3 * floor0)
    problem = dataclasses.replace(problem, bounds=bounds)
    solve, floors = _fake_solve(0.0)

    def judge(index: int, raised: Any, checked: Any) -> Judgement:
        return Judgement(8, 8, 8, 0.0, "slack")

    result, _ = backoff(problem, RobustSpec(method="backoff"), judge, solve)
    assert floors == pytest.approx([floor0, 2 * floor0])
    assert result.steps[-1].floor_N == pytest.approx(4 * floor0) and result.steps[-1].status == "infeasible"
    assert result.stop == "infeasible" and result.highest_feasible == 1
