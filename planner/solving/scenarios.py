"""Solve one reel plan for K scenarios, split it into one Solution per scenario, verify each.

:func:`solve_scenarios` builds the scenario NLP of :mod:`planner.transcription.scenarios`
(each scenario its own states and tensions, the reel plan shared, the floor in every scenario,
the mean objective), starts it from each scenario's own simulated guess (the heuristic reel law
is the same for every scenario, so the guesses already share their reel plan), solves it with
IPOPT and the options of :mod:`planner.solving.solve`, and checks the joint KKT conditions
independently (:func:`planner.solving.kkt.kkt_check` on the solver's own NLP). The solution is
then split into one :class:`~planner.solving.solution.Solution` per scenario (its slice of the
primal point and of the row multipliers, its own objective, the joint KKT report: a scenario's
slice alone is not stationary for its own NLP, the shared reel plan being a compromise; its
row multipliers are zero at the rows the nominal's copy carries) and
each is verified by replay with :func:`planner.solving.verified_solve.check`: the simulator
replays the shared reel plan in scenario k's own model.

Repairs: the repair loop of :func:`~planner.solving.verified_solve.solve_verified` re-solves
one problem at a time, so it is not reused: a scenario that fails its replay makes
``verified = False`` and the result's ``message`` names it and the failed checks.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.errors import InfeasibleError, InputError, SolveError
from planner.problem.initial import initial_state
from planner.problem.precheck import necessary_conditions, summarize
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.solving.kkt import kkt_check, solver_kkt_functions
from planner.solving.solution import Solution
from planner.solving.solve import STATUS_HINTS, package, row_violation, solver_options, solver_outcome
from planner.solving.verified_solve import Checked, check
from planner.transcription.guess import starting_guess
from planner.transcription.scenarios import DEFAULT_SHARING, ScenarioTranscription


@dataclass(frozen=True)
class ScenarioResult:
    """A scenario plan: the nominal's Solution, every scenario's checked Solution and the figures."""

    solution: Solution
    """Scenario 0's Solution (exportable by :func:`planner.surfaces.export.write_results`)."""
    scenarios: list[Checked]
    """One per scenario: its Solution with its KKT figures and replay."""
    verified: bool
    """Every scenario verified (:attr:`Checked.verified`)."""
    objective: float
    """The mean of the scenarios' objectives (the NLP's objective)."""
    objectives: list[float]
    """Each scenario's own objective on the shared plan."""
    status: str
    """``optimal``, ``infeasible`` or ``failed`` (the joint solve)."""
    timings: dict[str, object]
    """Seconds: ``build_s``, ``guess_s``, ``solve_s`` (wall) and ``solve_cpu_s`` (the process's CPU time,
    ``time.process_time``) of the IPOPT run, ``kkt_s``, ``verification_s`` (each scenario's list) and
    ``total_s``."""
    iterations: int
    """IPOPT iterations of the joint solve."""
    message: str = ""
    """Empty when verified, else what failed (the solver status, or the scenarios that fail their replay)."""


def solve_scenarios(problem: Problem, scenarios: Sequence[Problem], *, intervals: int | None = None,
                    deadline_s: float | None = None, sharing: str = DEFAULT_SHARING,
                    degree: int | None = None) -> ScenarioResult:
    """One reel plan for every problem of ``scenarios``, verified in each (module docstring).

    Parameters
    ----------
    problem
        The maneuver whose mesh, check points and solver options the solve uses (normally
        ``scenarios[0]``, the nominal).
    scenarios
        The scenario problems, the nominal first (:func:`planner.problem.scenarios.scenario_problems`).
    intervals, degree
        The mesh (default: ``problem.mesh``).
    deadline_s
        Wall-clock budget of the build and solve, s (IPOPT's ``max_wall_time`` gets what is left).
    sharing
        How the controls are shared (:data:`planner.transcription.scenarios.SHARING`).
    """
    began = time.perf_counter()
    if not scenarios:
        raise InputError("give at least one scenario (the nominal problem first)")
    if deadline_s is not None and not deadline_s > 0.0:
        raise InputError(f"the deadline must be a positive number of seconds, not {deadline_s!r}")
    for k, p in enumerate(scenarios):
        violations = necessary_conditions(p)
        if violations:
            raise InfeasibleError(f"scenario {k} ({p.name}): {summarize(violations)} "
                                  "(found before the solve)")
    references = [reference_orbit(p.orbit, p.units) for p in scenarios]
    initials = [initial_state(p, r) for p, r in zip(scenarios, references, strict=True)]
    n = int(intervals or problem.mesh.intervals)
    st = ScenarioTranscription(scenarios, initials, references, intervals=n,
                               degree=degree or problem.mesh.degree,
                               check_points=problem.mesh.check_points, sharing=sharing,
                               codegen=problem.solver.codegen)
    if problem.solver.backend != "ipopt":
        raise InputError("scenario plans are solved with IPOPT: set [solver] backend = \"ipopt\"")
    opts = {**solver_options(problem), **st.options}
    if deadline_s is not None:
        left = deadline_s - (time.perf_counter() - began)
        if left <= 0.0:
            raise SolveError(f"the deadline of {deadline_s:g} s passed while building the scenario NLP")
        opts["ipopt.max_wall_time"] = float(left)
    solver = ca.nlpsol("tetherplan_scenarios", "ipopt", st.nlp, opts)
    build_s = time.perf_counter() - began
    start = time.perf_counter()
    guesses = [starting_guess(tr, ini).x for tr, ini in zip(st.transcriptions, initials, strict=True)]
    x0 = np.clip(st.pack(guesses), st.lbx, st.ubx)
    guess_s = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    res = solver(x0=x0, lbx=st.lbx, ubx=st.ubx, lbg=st.lbg, ubg=st.ubg)
    stats = solver.stats()
    solve_s, solve_cpu_s = time.perf_counter() - start, time.process_time() - cpu
    x, lam_g, lam_x = (np.asarray(res[key]).ravel() for key in ("x", "lam_g", "lam_x"))
    start = time.perf_counter()
    report = kkt_check(solver_kkt_functions(solver), x, lam_g, lam_x, st.lbx, st.ubx, st.lbg, st.ubg)
    kkt_s = time.perf_counter() - start
    solver_status = str(stats["return_status"])
    status = solver_outcome(solver_status, report, lambda: max(
        row_violation(tr, xk) for tr, xk in zip(st.transcriptions, st.split(x), strict=True)))
    objectives = st.scenario_objectives(x)
    timings: dict[str, object] = {"build_s": build_s, "guess_s": guess_s, "solve_s": solve_s,
                                  "solve_cpu_s": solve_cpu_s, "kkt_s": kkt_s}
    checked = []
    verification_s: list[float] = []
    for k, (p, tr, xk, lk) in enumerate(zip(scenarios, st.transcriptions, st.split(x), st.split_rows(lam_g),
                                           strict=True)):
        msg = "" if status == "optimal" else _status_message(status, solver_status)
        sol = package(tr, xk, {"f": float(objectives[k]), "lam_g": lk, "lam_x": lam_x[st.maps[k]]}, stats,
                      status, msg, build_s, solve_s)
        sol = dataclasses.replace(sol, kkt=report.as_dict(), derivatives=st.derivatives,
                                  timings={"build_s": build_s, "guess_s": guess_s, "solve_s": solve_s,
                                           "kkt_s": kkt_s})
        start = time.perf_counter()
        checked.append(check(p, sol))
        verification_s.append(time.perf_counter() - start)
    verified = all(c.verified for c in checked)
    timings.update(verification_s=verification_s, total_s=time.perf_counter() - began)
    return ScenarioResult(solution=checked[0].solution, scenarios=checked, verified=verified,
                          objective=float(np.mean(objectives)), objectives=[float(v) for v in objectives],
                          status=status, timings=timings, iterations=int(stats.get("iter_count", 0)),
                          message="" if verified else _failure(status, solver_status, scenarios, checked))


def _status_message(status: str, solver_status: str) -> str:
    verb = "reports an infeasible problem" if status == "infeasible" else "did not converge"
    hint = STATUS_HINTS.get(solver_status, "relax the floor, the horizon or the spreads of the scenarios")
    return f"IPOPT {verb} on the scenario NLP ({solver_status}): {hint}"


def _failure(status: str, solver_status: str, problems: Sequence[Problem], checked: list[Checked]) -> str:
    """One line: the solver status, or the scenarios whose replay failed and which checks."""
    if status != "optimal":
        return _status_message(status, solver_status)
    bad = []
    for k, (p, c) in enumerate(zip(problems, checked, strict=True)):
        if c.verified:
            continue
        if c.verification is None:
            bad.append(f"scenario {k} ({p.name}): {c.note or 'not replayed'}")
        else:
            failed = [name for name, ok in c.verification.checks.items() if not ok]
            what = ", ".join(failed) if failed else "the KKT check"
            bad.append(f"scenario {k} ({p.name}) fails {what}")
    return ("the shared plan does not verify in every scenario: " + "; ".join(bad)
            + " (refine the mesh with more intervals or check points)")
