"""Solve, verify, and refine the mesh while the simulator replay disagrees (issues 3, 5 and 6).

A converged collocation is only a plan once the independent checks accept it: the KKT
residuals (:mod:`planner.planning.kkt`) and the simulator replay (:mod:`planner.planning.verify`:
state agreement at every node, fine-grid tension floor and ceiling, no slack). When the KKT
check passes but a replay check fails, the mesh is too coarse for the dynamics or for the
tension between the nodes; :func:`solve_verified` then solves again on the mesh with every
interval split in two, warm-started from the last solution through its polynomials (or from the simulated
guess when the warm start lands in a worse local optimum), up to ``max_refinements`` times.
A ``time_limit_s`` bounds the whole sequence: each solve gets what is left of it, and no
further pass starts once less than :data:`MIN_PASS_S` remains.
Every pass is recorded in ``Solution.mesh_history`` (and so in ``summary.json``).
"""

from __future__ import annotations

import dataclasses
import time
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

NOT_CONVERGED = ("Maximum_Iterations_Exceeded", "Restoration_Failed", "Error_In_Step_Computation",
                 "Search_Direction_Becomes_Too_Small")
"""Solver statuses of a run that stopped without converging (and was not classified infeasible):
re-solved on the doubled mesh from the simulated guess. Wall-clock and CPU limits are not retried."""

FALLBACK_IPOPT_OPTIONS: dict[str, object] = {"ipopt.mu_oracle": "probing"}
"""IPOPT options of the one retry on the same mesh after a run that did not converge."""

MIN_PASS_S = 1.0
"""A pass is not started with less than this much of the time limit left, s."""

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


def _not_converged(c: Checked) -> bool:
    """The solver stopped without converging (:data:`NOT_CONVERGED`); the problem is not shown infeasible."""
    return c.solution.status == "failed" and c.solution.solver_status in NOT_CONVERGED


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


def _fallback(problem: Problem, kwargs: dict) -> dict | None:
    """``kwargs`` with :data:`FALLBACK_IPOPT_OPTIONS` added, or ``None`` when they do not apply
    (another backend, or options that already choose the barrier strategy)."""
    from planner.planning.solve import solver_options

    backend = kwargs.get("backend") or problem.solver.backend
    if backend != "ipopt":
        return None
    opts = solver_options(problem, kwargs.get("options"), backend)  # type: ignore[arg-type]
    if opts.get("ipopt.mu_strategy") != "adaptive" or "ipopt.mu_oracle" in opts:
        return None
    return {**kwargs, "options": {**(kwargs.get("options") or {}), **FALLBACK_IPOPT_OPTIONS}}


def _reason(name: str, c: Checked, n_old: int, n_new: int) -> str:
    """One line saying why the mesh is doubled."""
    if _not_converged(c):
        why = f"the solver did not converge ({c.solution.solver_status})"
    else:
        why = f"the simulator replay disagrees ({', '.join(k.replace('_', ' ') for k in _failed(c))})"
    return f"{name}: {why} at {n_old} intervals: solving again at {n_new}"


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


def _left(kwargs: dict, deadline: float | None) -> dict | None:
    """``kwargs`` with ``time_limit_s`` set to what is left before ``deadline`` (monotonic clock);
    ``None`` when less than :data:`MIN_PASS_S` is left."""
    if deadline is None:
        return kwargs
    left = deadline - time.monotonic()
    return None if left < MIN_PASS_S else {**kwargs, "time_limit_s": left}


def solve_verified(problem: Problem, *, intervals: int | None = None, refine_tol: float | None = None,
                   max_refinements: int = MAX_REFINEMENTS, max_intervals: int = 2000,
                   on_refine: Callable[[str], None] | None = None, **kwargs: object) -> Checked:
    """Solve ``problem`` and refine while the replay disagrees; see the module docstring.

    With ``refine_tol`` the first solve is the residual-driven adaptive refinement of
    :func:`planner.planning.refine.solve_adaptive` to that tolerance, started on ``intervals``.
    ``on_refine`` receives a one-line reason before each re-solve; other keyword arguments go
    to :func:`planner.planning.solve.solve` (``warm_start`` only to the first pass;
    ``time_limit_s`` is shared by all passes, a pass that falls back to the simulated guess
    inside :func:`~planner.planning.refine.solve_from_previous` gets the same remainder again).
    """
    from planner.planning.solve import solve

    n = int(intervals or problem.mesh.intervals)
    warm = kwargs.pop("warm_start", None)
    limit = kwargs.get("time_limit_s")
    deadline = None if limit is None else time.monotonic() + float(limit)  # type: ignore[arg-type]
    current, history = _first_pass(problem, n, refine_tol, warm, max_intervals, kwargs)
    breaks = current.solution.breaks_hill / current.solution.breaks_hill[-1]
    alt = _fallback(problem, kwargs) if _not_converged(current) else None
    if alt is not None and (timed := _left(alt, deadline)) is not None:
        if on_refine is not None:
            on_refine(f"{problem.name}: the solver did not converge ({current.solution.solver_status}) at "
                      f"{breaks.size - 1} intervals: solving again with IPOPT's probing barrier oracle")
        kwargs = alt
        current = check(problem, solve(problem, breaks=breaks, **timed))
        history.append(_entry(current, "simulated guess, mu_oracle = probing"))
    for _ in range(max_refinements):
        new = doubled(breaks)
        retry = _not_converged(current)
        timed = _left(kwargs, deadline)
        if not (retry or _refinable(current)) or new.size - 1 > max_intervals or timed is None:
            break
        if on_refine is not None:
            on_refine(_reason(problem.name, current, breaks.size - 1, new.size - 1))
        breaks = new
        if retry:
            sol, start = solve(problem, breaks=breaks, **timed), "simulated guess (no convergence before)"
        else:
            sol, start = solve_from_previous(problem, current.solution, breaks, **timed)
        current = check(problem, sol)
        history.append(_entry(current, start))
    if len(history) > 1 or refine_tol is not None:
        current = dataclasses.replace(current, solution=dataclasses.replace(current.solution,
                                                                              mesh_history=history))
    return current
