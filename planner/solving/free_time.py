"""The first solve of a minimum-time problem: from the reel-limited plan, not the problem's guess.

A free final time with the final time in the objective (``objective.final_time > 0``) and reel
acceleration limits has a bang-coast-bang optimum near the shortest duration the reel limits
allow (deploy-min-time: 34.43 d against 33.56 d). From the problem's own guess (a cosine reel
over ``horizon.duration_days``, 60 d there) IPOPT shortens the horizon by small steps while
the reel histories, the spin and the CM track of the whole horizon move with the final time,
and how many iterations that takes is not a smooth function of the start (results/benchmarks.md,
"Free final time"). :func:`first_solve` starts instead from

- the simulated guess of :func:`~planner.transcription.guess_law.limited_reel` over
  :func:`~planner.transcription.guess_law.shortest_reel_duration_s` (at least the duration's
  lower bound): every reel from rest to rest at its acceleration limit, the final time that
  plan's; the final-time variable keeps the problem's duration as its scale, so the NLP (and
  the derivatives a later pass shares with it) is the one of the problem's own guess;
- with IPOPT's bound multipliers initialised from the barrier parameter
  (``bound_mult_init_method = "mu-based"``, :data:`LIMITED_START_OPTIONS`) instead of 1: the
  guess rides the acceleration and rate bounds for most of the horizon, and a unit multiplier
  on each of those bounds is far from the optimum's.

Measured on the plain floor at the problem's 30 x 3 mesh (IPOPT iterations; the problem's own
guess -> this start, the same objective to 1e-8 relative): deploy-min-time 94 -> 22,
benchmarks/robustness.py case 2 (seed 20261213) 69 -> 18. Either change alone is not enough:
the reel-limited guess with the default multipliers takes 17-706 iterations on perturbed
copies as its duration moves by 1-5 % (the count as erratic as from the problem's guess), the
problem's guess with mu-based multipliers 74 on deploy-min-time.

Where the start does not apply (a fixed final time, no acceleration limit, no final lengths, a
tether moving at the start or the end, another backend) or the solve from it does not reach an
optimum, the problem's own guess is solved as before.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

from planner.errors import SolveError
from planner.problem.initial import InitialState
from planner.problem.spec import Problem
from planner.solving.solution import Solution
from planner.timing import merged
from planner.transcription.guess import Guess, simulated_guess, starting_guess
from planner.transcription.guess_law import limited_reel, shortest_reel_duration_s
from planner.transcription.nlp import Transcription

if TYPE_CHECKING:
    from planner.solving.solve import Prepared

LIMITED_START_OPTIONS: dict[str, object] = {"ipopt.bound_mult_init_method": "mu-based"}
"""IPOPT options of the solve from the reel-limited plan (unless the problem's options set them)."""


def limited_duration_s(problem: Problem) -> float | None:
    """The final time of the reel-limited start: the shortest reel duration, at least the duration's
    lower bound; ``None`` where :func:`first_solve` solves from the problem's own guess."""
    h = problem.horizon
    if not h.free_final_time or problem.objective.final_time <= 0.0:
        return None
    shortest = shortest_reel_duration_s(problem)
    if shortest is None:
        return None
    duration = max(shortest, h.duration_min_s or 0.0)
    return None if h.duration_max_s is not None and duration > h.duration_max_s else duration


def limited_guess(problem: Problem, duration_s: float) -> Callable[[Transcription, InitialState], Guess]:
    """The starting point of :func:`first_solve`: the simulated :func:`limited_reel` over ``duration_s``
    (the problem's own guess where that plan cannot be simulated)."""
    duration_hill = problem.units.time_to_hill(duration_s)

    def make(tr: Transcription, initial: InitialState) -> Guess:
        try:
            return simulated_guess(tr, initial, reel=limited_reel(problem, duration_hill),
                                   duration_hill=duration_hill)
        except (SolveError, ValueError):
            return starting_guess(tr, initial)

    return make


def first_solve(problem: Problem, kwargs: dict, prep: Prepared) -> Solution:
    """A solve of the build ``prep`` (of ``problem`` with the request ``kwargs``) from the
    reel-limited plan with mu-based bound multipliers where it applies (see the module docstring),
    else (or where that is not optimal) from the problem's own guess; the timings of every solve
    made, the build counted once."""
    from planner.solving.solve import solve_prepared, solver_options

    duration = limited_duration_s(problem)
    backend = kwargs.get("backend") or problem.solver.backend
    if duration is None or backend != "ipopt":
        return solve_prepared(prep)
    own = kwargs.get("options") or {}
    chosen = solver_options(problem, own, backend)
    extra = {k: v for k, v in LIMITED_START_OPTIONS.items() if k not in chosen}
    sol = solve_prepared(prep.with_options(extra), guess=limited_guess(problem, duration))
    if sol.status == "optimal":
        return sol
    again = solve_prepared(prep.counted())
    return dataclasses.replace(again, timings=merged(sol.timings, again.timings))
