"""The first solve of a minimum-time problem from the reel-limited plan (planner/solving/free_time.py)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import planner.solving.solve as solve_module
from planner.problem.files import load_problem
from planner.problem.spec import Problem
from planner.solving.free_time import LIMITED_START_OPTIONS, first_solve, limited_duration_s, limited_guess
from planner.solving.solve import Prepared, build, solve
from planner.solving.verified_solve import plain_floor
from planner.transcription.guess_law import limited_reel, shortest_reel_duration_s


def _with(problem: Problem, **sections: dict[str, Any]) -> Problem:
    """``problem`` with fields of its sections replaced: ``bounds={"rate_max_mps": None}``."""
    return dataclasses.replace(problem, **{name: dataclasses.replace(getattr(problem, name), **fields)
                                           for name, fields in sections.items()})


def test_the_shortest_reel_duration_is_accelerate_cruise_brake() -> None:
    """deploy-min-time: 1000 m at 4e-4 m/s after 4e5 s of acceleration at 1e-9 m/s^2 each way:
    2.5e6 + 4e5 s; without the rate limit the triangle 2 sqrt(dl / a)."""
    p = load_problem("deploy-min-time")
    assert shortest_reel_duration_s(p) == pytest.approx(1000.0 / 4e-4 + 4e-4 / 1e-9, rel=1e-12)
    assert shortest_reel_duration_s(_with(p, bounds={"rate_max_mps": None})) == pytest.approx(
        2.0 * np.sqrt(1000.0 / 1e-9), rel=1e-12)
    assert shortest_reel_duration_s(_with(p, bounds={"accel_max_mps2": None})) is None
    assert shortest_reel_duration_s(_with(p, formation={"initial_rates_mps": (1e-5, 0.0, 0.0)})) is None


@pytest.mark.parametrize("stretch", [1.0, 1.07, 1.6])
def test_the_limited_reel_goes_rest_to_rest_within_the_limits(stretch: float) -> None:
    """Each tether (one of them not moving, one reeled in) reaches its final length at rest at the
    end, with the acceleration at +-a or 0 and the rate within the limit (at it for the shortest
    duration)."""
    p = load_problem("deploy-min-time")
    p = _with(p, final={"lengths_m": (2000.0, 1000.0, 1400.0)},
              bounds={"length_min_m": (900.0,) * 3})
    units = p.units
    T_s = shortest_reel_duration_s(p) * stretch
    reel = limited_reel(p, units.time_to_hill(T_s))
    t = np.linspace(0.0, units.time_to_hill(T_s), 4001)
    length, rate, accel = reel.profile(t)
    to_mps, to_mps2 = units.time_to_hill(1.0), units.time_to_hill(1.0) ** 2
    np.testing.assert_allclose(reel.profile(units.time_to_hill(T_s))[0], [2000.0, 1000.0, 1400.0], rtol=1e-12)
    assert np.abs(reel.profile(units.time_to_hill(T_s))[1]).max() == 0.0
    assert np.abs(accel * to_mps2).max() <= 1e-9 * (1 + 1e-12)
    assert np.abs(rate * to_mps).max() <= 4e-4 * (1 + 1e-9)
    assert np.all(length[:, 1] == 1000.0)
    if stretch == 1.0:
        assert np.abs(rate[:, 0] * to_mps).max() == pytest.approx(4e-4, rel=1e-9)


def test_the_start_applies_to_a_minimum_time_problem_only() -> None:
    p = load_problem("deploy-min-time")
    assert limited_duration_s(p) == shortest_reel_duration_s(p)
    assert limited_duration_s(load_problem("deploy")) is None  # a fixed final time
    assert limited_duration_s(_with(p, objective={"final_time": 0.0})) is None
    late = _with(p, horizon={"duration_min_s": 40 * 86400.0})
    assert limited_duration_s(late) == 40 * 86400.0
    short = _with(p, horizon={"duration_max_s": 30 * 86400.0, "duration_s": 29 * 86400.0})
    assert limited_duration_s(short) is None


@dataclasses.dataclass
class _Sol:
    status: str
    timings: dict[str, float]


@dataclasses.dataclass
class _Prep:
    """What :func:`first_solve` uses of a build: its solver with more options, and counted."""
    options: dict[str, object] | None = None
    counted_: bool = False

    def with_options(self, options: dict[str, object]) -> _Prep:
        return dataclasses.replace(self, options=options)

    def counted(self) -> _Prep:
        return dataclasses.replace(self, counted_=True)


def test_first_solve_falls_back_to_the_problem_guess(monkeypatch: pytest.MonkeyPatch) -> None:
    """The solve from the reel-limited plan gets the guess function and the mu-based option; when it
    is not optimal the build is solved from the problem's own guess, counted once, the timings of
    both kept; an option the request sets itself is not overridden."""
    p = load_problem("deploy-min-time")
    calls: list[tuple[_Prep, Any]] = []

    def fake(prep: _Prep, *, warm_start: Any = None, guess: Any = None) -> _Sol:
        calls.append((prep, guess))
        return _Sol("failed" if guess is not None else "optimal", {"solve_s": 1.0})

    monkeypatch.setattr(solve_module, "solve_prepared", fake)
    out = first_solve(p, {"options": {"tol": 1e-9}}, _Prep())  # type: ignore[arg-type]
    assert callable(calls[0][1]) and calls[0][0].options == dict(LIMITED_START_OPTIONS)
    assert calls[1] == (_Prep(counted_=True), None)
    assert out.status == "optimal" and out.timings["solve_s"] == 2.0
    calls.clear()
    first_solve(load_problem("deploy"), {}, _Prep())  # type: ignore[arg-type]
    assert calls == [(_Prep(), None)]
    calls.clear()
    first_solve(p, {"options": {"bound_mult_init_method": "constant"}}, _Prep())  # type: ignore[arg-type]
    assert calls[0][0].options == {}


def test_the_guess_spans_the_limited_duration() -> None:
    """The final-time variable of the reel-limited guess is its duration over the problem's."""
    p = plain_floor(load_problem("deploy-min-time"))
    sol = solve(p, intervals=4, options={"max_iter": 0},
                guess=limited_guess(p, shortest_reel_duration_s(p)))
    assert sol.breaks_hill[-1] == pytest.approx(p.units.time_to_hill(shortest_reel_duration_s(p)), rel=1e-12)


@pytest.mark.slow
def test_the_minimum_time_optimum_is_reached_in_few_iterations() -> None:
    """deploy-min-time on the plain floor at 20 intervals: the same optimum as from the problem's
    own guess (to 1e-7 relative) in at most a third of its iterations (measured: 94 -> 22 at the
    problem's 30 intervals)."""
    p = plain_floor(load_problem("deploy-min-time"))
    own = solve(p, intervals=20)
    built = build(p, intervals=20)
    assert isinstance(built, Prepared)
    fast = first_solve(p, {}, built)
    assert own.status == fast.status == "optimal"
    assert fast.objective == pytest.approx(own.objective, rel=1e-7)
    assert fast.iterations <= own.iterations / 3, (fast.iterations, own.iterations)
