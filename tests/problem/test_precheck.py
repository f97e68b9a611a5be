"""Pre-solve necessary conditions (planner.problem.precheck)."""

from __future__ import annotations

import dataclasses

import pytest

from planner.problem.files import list_problems, load_problem
from planner.problem.precheck import largest_change_m, necessary_conditions, shortest_duration_s


def test_largest_change_without_acceleration_limit() -> None:
    assert largest_change_m(100.0, 0.0, 0.0, 2.0, None) == pytest.approx(200.0, rel=1e-15)


@pytest.mark.parametrize(("T", "expected"), [
    # Trapezoid from rest to rest (v = 2, a = 0.5): v T - v^2 / a = 200 - 8 (exact kinematics).
    (100.0, 192.0),
    # Too short to reach v_max: triangle a T^2 / 4 = 0.5 x 4^2 / 4.
    (4.0, 2.0),
])
def test_largest_change_with_acceleration_limit(T: float, expected: float) -> None:
    assert largest_change_m(T, 0.0, 0.0, 2.0, 0.5) == pytest.approx(expected, rel=1e-12)


def test_free_final_rate_and_moving_start() -> None:
    # Start at 1 m/s, accelerate at 0.5 to v_max = 2 (2 s, 3 m), then cruise 8 s (16 m); final rate free.
    assert largest_change_m(10.0, 1.0, None, 2.0, 0.5) == pytest.approx(19.0, rel=1e-12)


def test_named_problems_pass_the_precheck() -> None:
    for name, _ in list_problems():
        assert necessary_conditions(load_problem(name)) == [], name


def test_rate_violation_names_tether_and_numbers() -> None:
    p = load_problem("deploy")
    fast = dataclasses.replace(p, horizon=dataclasses.replace(p.horizon, duration_s=86400.0))
    found = necessary_conditions(fast)
    assert [v.tether for v in found] == [1, 2, 3]
    # 4.0e-4 m/s x 86400 s = 34.56 m (deploy's rate limit, one day).
    assert "change by 1000 m in 1 d" in found[0].message and "allows 34.56 m" in found[0].message


def test_the_shortest_duration_of_a_bang_coast_bang_reel() -> None:
    # deploy-min-time: 1000 m from rest to rest at |ldot| <= 4e-4 m/s, |lddot| <= 1e-9 m/s^2.
    # Accelerating to the rate limit takes 4e-4 / 1e-9 = 4e5 s over 80 m, braking the same; the
    # other 840 m coast at 4e-4 m/s for 2.1e6 s: 2.9e6 s (33.56 days) in all.
    p = load_problem("deploy-min-time")
    shortest = shortest_duration_s(p)
    assert shortest == pytest.approx(2.9e6, rel=1e-8)
    horizon = dataclasses.replace(p.horizon, duration_max_s=0.999 * 2.9e6)
    assert necessary_conditions(dataclasses.replace(p, horizon=horizon))  # any shorter is infeasible
    assert not necessary_conditions(dataclasses.replace(p, horizon=dataclasses.replace(horizon,
                                                                                       duration_max_s=2.9e6)))


def test_no_shortest_duration_without_reel_limits() -> None:
    p = load_problem("deploy-min-time")
    bounds = dataclasses.replace(p.bounds, rate_max_mps=None, accel_max_mps2=None)
    free = dataclasses.replace(p, bounds=bounds)
    assert shortest_duration_s(free) is None
