"""Solve, verify, and refine the mesh while the simulator replay disagrees (issues 3, 5 and 6).

A converged collocation is only a plan once the independent checks accept it: the KKT
residuals (:mod:`planner.planning.kkt`) and the simulator replay (:mod:`planner.planning.verify`:
state agreement at every node, fine-grid tension floor and ceiling, no slack). When the KKT
check passes but a replay check fails, the mesh is too coarse for the dynamics or for the
tension between the nodes; :func:`solve_verified` then solves again on a mesh with twice the
intervals, warm-started from the last solution through its polynomials (or from the simulated
guess when the warm start lands in a worse local optimum), up to ``max_refinements`` times.
Every pass is recorded in ``Solution.mesh_history`` (and so in ``summary.json``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from planner.errors import SolveError
from planner.physics.formation import DegenerateFormationError
from planner.planning.kkt import KKTReport
from planner.planning.refine import OBJECTIVE_JUMP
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


def _entry(c: Checked, start: str) -> dict[str, object]:
    sol = c.solution
    failed = [] if c.verification is None else [k for k, ok in c.verification.checks.items() if not ok]
    return {"intervals": sol.intervals, "degree": sol.degree, "objective": sol.objective,
            "iterations": sol.iterations, "solve_time_s": sol.solve_time_s, "status": sol.status,
            "verified": c.verified, "failed_checks": failed, "start": start}


def solve_verified(problem: Problem, *, intervals: int | None = None, max_refinements: int = MAX_REFINEMENTS,
                   max_intervals: int = 2000, on_refine: Callable[[str], None] | None = None,
                   **kwargs: object) -> Checked:
    """Solve ``problem`` and refine while the replay disagrees; see the module docstring.

    ``on_refine`` receives a one-line reason before each re-solve; other keyword arguments go
    to :func:`planner.planning.solve.solve` (``warm_start`` only to the first pass).
    """
    from planner.planning.solve import solve

    n = int(intervals or problem.mesh.intervals)
    warm = kwargs.pop("warm_start", None)
    start = "warm start" if warm is not None else "simulated guess"
    history: list[dict[str, object]] = []
    current = check(problem, solve(problem, intervals=n, warm_start=warm, **kwargs))
    history.append(_entry(current, start))
    for _ in range(max_refinements):
        if not _refinable(current) or 2 * n > max_intervals:
            break
        assert current.verification is not None
        failed = ", ".join(k.replace("_", " ") for k, ok in current.verification.checks.items() if not ok)
        if on_refine is not None:
            on_refine(f"{problem.name}: the simulator replay disagrees at {n} intervals ({failed}): "
                      f"solving again at {2 * n}")
        prev, n = current.solution, 2 * n
        nxt = check(problem, solve(problem, intervals=n, warm_start=prev, **kwargs))
        start = "previous mesh"
        if not nxt.solution.ok or nxt.solution.objective > prev.objective * (1.0 + OBJECTIVE_JUMP):
            cold = check(problem, solve(problem, intervals=n, **kwargs))
            if cold.solution.ok and (not nxt.solution.ok or cold.solution.objective < nxt.solution.objective):
                nxt, start = cold, "simulated guess (the warm start reached a worse optimum)"
        current = nxt
        history.append(_entry(current, start))
    if len(history) > 1:
        current = dataclasses.replace(current, solution=dataclasses.replace(current.solution,
                                                                              mesh_history=history))
    return current
