"""Solve, verify, and refine the mesh while the simulator replay disagrees (issues 3, 5 and 6).

A converged collocation is only a plan once the independent checks accept it: the KKT
residuals (:mod:`planner.planning.kkt`) and the simulator replay (:mod:`planner.planning.verify`:
state agreement at every node, fine-grid tension floor and ceiling, no slack). When the KKT
check passes but a replay check fails, the mesh is too coarse for the dynamics or for the
tension between the nodes; :func:`solve_verified` then solves again on the mesh with every
interval split in two, warm-started from the last solution through its polynomials (or from the simulated
guess when the warm start lands in a worse local optimum), up to ``max_refinements`` times.
Every pass is recorded in ``Solution.mesh_history`` (and so in ``summary.json``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics.formation import DegenerateFormationError
from planner.planning.kkt import KKTReport
from planner.planning.refine import solve_adaptive, solve_from_previous
from planner.planning.solution import Solution
from planner.planning.spec import Problem
from planner.planning.verify import Verification, solution_kkt, verify

KKT_TOL = 1e-6
"""Largest scaled KKT residual of a verified optimum (issue 3)."""

MAX_REFINEMENTS = 2
"""Default number of re-solves on doubled meshes after a failed replay."""

MESH_CHECKS = ("state_agreement", "tension_floor", "no_slack", "tension_ceiling")
"""Replay checks that a finer mesh can repair."""


@dataclass
class Checked:
    """A solution with its independent checks: ``verification`` is ``None`` unless it was optimal."""

    solution: Solution
    verification: Verification | None
    kkt: KKTReport | None
    note: str = ""

    @property
    def verified(self) -> bool:
        """Optimal, KKT residuals within :data:`KKT_TOL` and every replay check passed."""
        return is_verified(self.solution, self.verification, self.kkt)


def is_verified(solution: Solution, verification: Verification | None, kkt: KKTReport | None) -> bool:
    """Optimal for the solver, independent KKT check within 1e-6 and every replay check passed."""
    return bool(solution.status == "optimal" and verification is not None and verification.passed
                and kkt is not None and kkt.passes(KKT_TOL))


def check(problem: Problem, solution: Solution) -> Checked:
    """The KKT figures and, for an optimal solution, the simulator replay of ``solution``."""
    kkt = solution_kkt(problem, solution)
    if solution.status != "optimal":
        return Checked(solution, None, kkt)
    try:
        verification = verify(problem, solution)
    except (SolveError, DegenerateFormationError) as exc:
        return Checked(solution, None, kkt, f"the simulator replay failed: {exc}")
    return Checked(solution, verification, kkt)


def _refinable(c: Checked) -> bool:
    """Converged with a passing KKT check, but a replay check a finer mesh can repair failed."""
    if c.verified or c.verification is None or c.kkt is None or not c.kkt.passes(KKT_TOL):
        return False
    return any(not c.verification.checks.get(name, True) for name in MESH_CHECKS)


def _failed(c: Checked) -> list[str]:
    return [] if c.verification is None else [k for k, ok in c.verification.checks.items() if not ok]


def _entry(c: Checked, start: str) -> dict[str, object]:
    sol = c.solution
    return {"intervals": sol.intervals, "degree": sol.degree, "objective": sol.objective,
            "iterations": sol.iterations, "solve_time_s": sol.solve_time_s, "status": sol.status,
            "verified": c.verified, "failed_checks": _failed(c), "start": start}


def doubled(breaks: np.ndarray) -> np.ndarray:
    """The mesh with every interval split at its midpoint."""
    breaks = np.asarray(breaks, float)
    return np.sort(np.concatenate([breaks, 0.5 * (breaks[:-1] + breaks[1:])]))


def _first_pass(problem: Problem, n: int, refine_tol: float | None, warm: object,
                max_intervals: int, kwargs: dict) -> tuple[Checked, list[dict[str, object]]]:
    """The first solve: on ``n`` uniform intervals, or adaptive to ``refine_tol`` (refine.py)."""
    from planner.planning.solve import solve

    if refine_tol is None:
        current = check(problem, solve(problem, intervals=n, warm_start=warm, **kwargs))
        return current, [_entry(current, "warm start" if warm is not None else "simulated guess")]
    if warm is not None:
        raise InputError("adaptive refinement starts from the simulated guess: drop the warm start or the "
                         "refinement tolerance")
    first = solve_adaptive(problem, tol=refine_tol, intervals=n, max_intervals=max_intervals, **kwargs)
    current = check(problem, first)
    history = [dict(h) for h in (first.mesh_history or [])]
    history[-1].update(verified=current.verified, failed_checks=_failed(current))
    return current, history


def solve_verified(problem: Problem, *, intervals: int | None = None, refine_tol: float | None = None,
                   max_refinements: int = MAX_REFINEMENTS, max_intervals: int = 2000,
                   on_refine: Callable[[str], None] | None = None, **kwargs: object) -> Checked:
    """Solve ``problem`` and refine while the replay disagrees; see the module docstring.

    With ``refine_tol`` the first solve is the residual-driven adaptive refinement of
    :func:`planner.planning.refine.solve_adaptive` to that tolerance, started on ``intervals``.
    ``on_refine`` receives a one-line reason before each re-solve; other keyword arguments go
    to :func:`planner.planning.solve.solve` (``warm_start`` only to the first pass).
    """
    n = int(intervals or problem.mesh.intervals)
    warm = kwargs.pop("warm_start", None)
    current, history = _first_pass(problem, n, refine_tol, warm, max_intervals, kwargs)
    breaks = current.solution.breaks_hill / current.solution.breaks_hill[-1]
    for _ in range(max_refinements):
        new = doubled(breaks)
        if not _refinable(current) or new.size - 1 > max_intervals:
            break
        failed = ", ".join(k.replace("_", " ") for k in _failed(current))
        if on_refine is not None:
            on_refine(f"{problem.name}: the simulator replay disagrees at {breaks.size - 1} intervals "
                      f"({failed}): solving again at {new.size - 1}")
        breaks = new
        sol, start = solve_from_previous(problem, current.solution, breaks, **kwargs)
        current = check(problem, sol)
        history.append(_entry(current, start))
    if len(history) > 1 or refine_tol is not None:
        current = dataclasses.replace(current, solution=dataclasses.replace(current.solution,
                                                                              mesh_history=history))
    return current
