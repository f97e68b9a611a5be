"""Robust plans by floor backoff: raise the NLP's tension floor until the Monte Carlo says the plan holds.

A plan solved at the problem's floor ``T_0`` may still go slack (or below ``T_0``) once the
uncertainty file's perturbations act on it. :func:`backoff` solves the problem verified at a floor
``T``, has a judge fly the plan's Monte Carlo (``planner.surfaces.robust`` runs it on the sweep
executors) and counts the samples that fail the criterion: ``slack`` (any tension <= 0, or a failed
simulation) or ``floor`` (least tension below ``T_0``). A plan passes when the upper end of the 95 %
Wilson interval of that count (:func:`~planner.studies.montecarlo.wilson_interval`) is at most
``max_slack_probability``. The search (:func:`backoff_search`, a pure function of the steps'
outcomes):

1. step 0 solves at ``T_0``; a pass ends the search (price 0);
2. bracketing: ``T <- min(floor_factor T, floor_max_N)`` until a plan passes;
3. bisection in ``log T`` between the last failing and the first passing floor,
   ``T = sqrt(T_lo T_hi)``, until ``T_hi / T_lo <= 1 +`` :data:`BISECT_RTOL`.

At most ``max_steps`` raised floors are tried after step 0. The search stops without a robust
plan when a step's NLP is infeasible (or its plan fails verification), when ``floor_max_N`` failed, or
after ``max_steps``; the highest feasible plan is then reported. The plan returned is the cheapest
(least objective) passing one. At zero failing samples the Wilson upper end is
``z^2 / (n + z^2)``: :func:`least_samples` is the smallest ``n`` that can pass at all.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from planner.problem.spec import Problem, RobustSpec
from planner.solving.verified_solve import Checked
from planner.studies.montecarlo import Z95, wilson_interval

BISECT_RTOL = 0.05
"""Bisection stops when the passing floor is within 5 % of the failing one."""

PHASES = ("nominal", "bracket", "bisect")


@dataclass(frozen=True)
class Judgement:
    """The Monte Carlo verdict on one plan: failing samples by criterion and the least tension."""

    samples: int
    slack: int
    """Samples with a tension <= 0 somewhere (a failed simulation counts)."""
    below_floor: int
    """Samples whose least tension is below the problem's own floor (a failed simulation counts)."""
    least_tension_N: float | None
    """The least tension of every sample that ran, N."""
    criterion: str = "slack"

    @property
    def count(self) -> int:
        """The samples that fail the criterion."""
        return self.slack if self.criterion == "slack" else self.below_floor

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson interval of the criterion's probability."""
        return wilson_interval(self.count, self.samples)

    def passes(self, max_probability: float) -> bool:
        """Whether the upper end of the interval is at most ``max_probability``."""
        return self.interval[1] <= max_probability

    def as_dict(self) -> dict[str, Any]:
        """The record of ``summary.json``'s ``robust.steps[].montecarlo``."""
        lo, hi = self.interval
        return {"samples": self.samples, "slack_samples": self.slack, "below_floor_samples": self.below_floor,
                "criterion_samples": self.count,
                "probability": self.count / self.samples if self.samples else None,
                "wilson95": [lo, hi], "slack_wilson95": list(wilson_interval(self.slack, self.samples)),
                "below_floor_wilson95": list(wilson_interval(self.below_floor, self.samples)),
                "least_tension_N": self.least_tension_N}


@dataclass(frozen=True)
class Step:
    """One floor tried: the verified solve and, for a verified plan, its Monte Carlo verdict."""

    index: int
    phase: str
    floor_N: float
    status: str
    verified: bool
    objective: float | None
    least_tension_N: float | None
    """The least tension of the plan's own replay (the planning model), N."""
    judgement: Judgement | None
    passed: bool
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """The record of ``summary.json``'s ``robust.steps[]``."""
        return {"step": self.index, "phase": self.phase, "floor_N": self.floor_N, "status": self.status,
                "verified": self.verified, "objective": self.objective,
                "least_tension_N": self.least_tension_N,
                "passed": self.passed, "wall_time_s": self.wall_time_s,
                "montecarlo": None if self.judgement is None else self.judgement.as_dict()}


@dataclass(frozen=True)
class Backoff:
    """The steps of a search, the chosen step and why the search stopped."""

    steps: tuple[Step, ...]
    chosen: int | None
    """The cheapest passing step, ``None`` when none passed."""
    stop: str
    """``passed``, ``infeasible`` (a step's plan was not verified), ``floor_max`` or ``max_steps``."""

    @property
    def robust(self) -> bool:
        """Whether a plan passed."""
        return self.chosen is not None

    @property
    def highest_feasible(self) -> int | None:
        """The verified step with the highest floor, ``None`` when no step was verified."""
        ok = [s for s in self.steps if s.verified]
        return max(ok, key=lambda s: s.floor_N).index if ok else None

    @property
    def plan(self) -> int | None:
        """The step whose plan is written: the chosen one, else the highest feasible one."""
        return self.chosen if self.chosen is not None else self.highest_feasible

    @property
    def price(self) -> float | None:
        """``J_plan / J_nominal - 1`` (``None`` without both objectives or with a zero nominal)."""
        nominal = self.steps[0].objective if self.steps and self.steps[0].verified else None
        if self.plan is None or nominal is None or nominal == 0.0:
            return None
        objective = self.steps[self.plan].objective
        return None if objective is None else objective / nominal - 1.0


Evaluate = Callable[[int, str, float], Step]
"""``evaluate(index, phase, floor_N)``: solve and judge one floor."""


def backoff_search(floor_N: float, factor: float, max_steps: int, floor_max_N: float | None,
                   evaluate: Evaluate, rtol: float = BISECT_RTOL) -> Backoff:
    """Bracket, then bisect in log floor (see the module docstring); every step is ``evaluate``'s."""
    steps: list[Step] = []

    def run(phase: str, floor: float) -> Step:
        step = evaluate(len(steps), phase, floor)
        steps.append(step)
        return step

    first = run("nominal", floor_N)
    stop = "passed" if first.passed else "infeasible" if not first.verified else ""
    lo, hi = floor_N, None
    while not stop and len(steps) <= max_steps:
        if hi is None:
            if floor_max_N is not None and lo >= floor_max_N:
                stop = "floor_max"
                break
            floor = lo * factor if floor_max_N is None else min(lo * factor, floor_max_N)
            step = run("bracket", floor)
            if not step.verified:
                stop = "infeasible"
            elif step.passed:
                hi = floor
            else:
                lo = floor
        elif hi / lo <= 1.0 + rtol:
            stop = "passed"
        else:
            floor = math.sqrt(lo * hi)
            if run("bisect", floor).passed:
                hi = floor
            else:
                lo = floor
    passing = [s for s in steps if s.passed]
    if not passing:
        return Backoff(tuple(steps), None, stop or "max_steps")
    chosen = min(passing, key=lambda s: (math.inf if s.objective is None else s.objective, s.floor_N))
    return Backoff(tuple(steps), chosen.index, "passed")


def least_samples(max_probability: float, z: float = Z95) -> int:
    """The fewest samples whose Wilson upper end at zero failures, ``z^2 / (n + z^2)``, is <= the bound."""
    return max(1, math.ceil(z * z * (1.0 - max_probability) / max_probability - 1e-9))


def judge_records(records: Sequence[dict[str, Any]], plan_floor_N: float, problem_floor_N: float,
                  criterion: str) -> Judgement:
    """Count the Monte Carlo records (:func:`~planner.studies.montecarlo.run_sample`) of a plan solved at
    ``plan_floor_N`` that go slack and that fall below ``problem_floor_N``; a failed sample is both."""
    slack = below = 0
    least: float | None = None
    for r in records:
        if r.get("status") != "ok":
            slack, below = slack + 1, below + 1
            continue
        out = r["outcomes"]
        tension = float(out["min_tension_over_floor"]) * plan_floor_N
        least = tension if least is None else min(least, tension)
        slack += bool(out["slack"])
        below += tension < problem_floor_N
    return Judgement(len(records), slack, below, least, criterion)


Judge = Callable[[int, Problem, Checked], Judgement]
"""``judge(step, problem_at_floor, checked)``: the Monte Carlo verdict on a verified plan."""


def with_floor(problem: Problem, floor_N: float) -> Problem:
    """``problem`` with its tension floor ``bounds.tension_min_N`` set to ``floor_N``."""
    return dataclasses.replace(problem, bounds=dataclasses.replace(problem.bounds, tension_min_N=floor_N))


def backoff(problem: Problem, spec: RobustSpec, judge: Judge, solve: Callable[..., Checked],
            on_step: Callable[[Step], None] | None = None, **solve_kwargs: Any
            ) -> tuple[Backoff, dict[int, tuple[Problem, Checked]]]:
    """Search the floor of ``problem`` by ``spec`` (see the module docstring).

    ``solve(problem, **solve_kwargs)`` is :func:`~planner.solving.verified_solve.solve_verified` (or a
    stand-in); ``judge`` flies a verified plan's Monte Carlo. Returns the search and every step's
    problem and solve (by step index). A floor at or above ``bounds.tension_max_N`` is an infeasible
    step without a solve.
    """
    plans: dict[int, tuple[Problem, Checked]] = {}
    ceiling = problem.bounds.tension_max_N

    def evaluate(index: int, phase: str, floor: float) -> Step:
        began = time.perf_counter()
        if ceiling is not None and floor >= ceiling:
            step = Step(index, phase, floor, "infeasible", False, None, None, None, False, 0.0)
        else:
            raised = with_floor(problem, floor)
            checked = solve(raised, **solve_kwargs)
            plans[index] = (raised, checked)
            verdict = judge(index, raised, checked) if checked.verified else None
            ver = checked.verification
            passed = verdict is not None and verdict.passes(spec.max_slack_probability)
            status = checked.solution.status if checked.verified or checked.solution.status != "optimal" \
                else "failed"
            step = Step(index, phase, floor, status, checked.verified, float(checked.solution.objective),
                        None if ver is None else float(ver.tension_min.tension_N), verdict, passed,
                        time.perf_counter() - began)
        if on_step is not None:
            on_step(step)
        return step

    result = backoff_search(problem.bounds.tension_min_N, spec.floor_factor, spec.max_steps, spec.floor_max_N,
                            evaluate)
    return result, plans
