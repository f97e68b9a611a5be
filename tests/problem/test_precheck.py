"""Pre-solve necessary conditions (planner.problem.precheck)."""

from __future__ import annotations

import dataclasses

import pytest

from planner.problem.files import list_problems, load_problem
from planner.problem.precheck import largest_change_m, necessary_conditions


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
