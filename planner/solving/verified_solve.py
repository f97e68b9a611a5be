"""Solve, verify, and repair while the independent checks reject the plan.

A converged collocation is only a plan once the independent checks accept it: the KKT
residuals (:mod:`planner.solving.kkt`) and the simulator replay (:mod:`planner.solving.verify`:
state agreement at every node, fine-grid tension floor and ceiling, no slack).
With the tension margin (``mesh.tension_margin``, :mod:`planner.transcription.margins`) the
first solve is :func:`margin_solve`, so that a plan riding the tension floor is verified on its
first mesh. :func:`solve_verified` repairs what the checks still reject, each repair a new solve
recorded in ``Solution.mesh_history`` (and so in ``summary.json``):

- the states agree but the replay's tension leaves its bounds between the check points: the
  same mesh again with a check point added where each tether's tension is worst in every
  interval that leaves them (:func:`exchanged_checks`, up to :data:`MAX_EXCHANGES` times),
  warm-started; when the reel-acceleration polynomials also exceed their limit between the
  nodes (:func:`reel_overshoot`), with the control polynomials' hull bounded from then on (the
  problem file's ``mesh.hull_checks``, switched on: a bang-bang reel that rides the tension
  floor puts its overshoot and the tension dip it causes between any fixed points);
- the states disagree (or the exchange cannot add points): the mesh with every interval split
  in two, warm-started from the last solution through its polynomials (or from the simulated
  guess when the warm start lands in a worse local optimum), up to ``max_refinements`` times;
- the solver stopped without converging (:data:`NOT_CONVERGED`): once on the same mesh from the
  simulated guess with IPOPT's probing barrier oracle (:data:`FALLBACK_IPOPT_OPTIONS`), then
  on doubled meshes from the simulated guess. Measured on the robustness suite: with the
  default adaptive barrier (quality-function oracle) IPOPT drives mu to 1e-5 in its first
  iteration from the nearly feasible simulated guess of halo-hold, and when the horizon
  exceeds one halo period the primal infeasibility grows from 1e-3 to 0.1-1 and never
  recovers (perturbed cases 12 and 54: 1000 iterations); with the probing oracle they
  converge in 11 and 13 iterations, and halo-hold with check points in 9 instead of failing.
  The probing oracle is not the default: it needs 23 instead of 11 iterations on deploy and
  456 instead of 64 on deploy-min-time.

Every pass is timed stage by stage (``Checked.timings``, the ``timings`` of ``summary.json``;
:func:`sequence_timings`).

``max_refinements = 0`` disables every repair. A ``time_limit_s`` bounds the whole sequence:
each solve gets what is left of it, and no further pass starts once less than
:data:`MIN_PASS_S` remains.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics.formation import DegenerateFormationError
from planner.problem.spec import Problem
from planner.simulation.simulator import tension_on_grid
from planner.solving.free_time import first_solve
from planner.solving.kkt import KKTReport
from planner.solving.refine import MAX_DEGREE as REFINE_MAX_DEGREE
from planner.solving.refine import mesh_transcription, solve_adaptive, solve_from_previous
from planner.solving.solution import Solution
from planner.solving.verify import Verification, solution_kkt, tension_dips, verify
from planner.timing import Stopwatch, merged
from planner.transcription import radau as co

KKT_TOL = 1e-6
"""Largest scaled KKT residual of a verified optimum."""

MAX_REFINEMENTS = 2
"""Default number of re-solves on doubled meshes after a failed replay."""

NOT_CONVERGED = ("Maximum_Iterations_Exceeded", "Restoration_Failed", "Error_In_Step_Computation",
                 "Search_Direction_Becomes_Too_Small")
"""Solver statuses of a run that stopped without converging (and was not classified infeasible):
retried with :data:`FALLBACK_IPOPT_OPTIONS`, then on doubled meshes from the simulated guess.
Wall-clock and CPU limits are not retried."""

FALLBACK_IPOPT_OPTIONS: dict[str, object] = {"ipopt.mu_oracle": "probing"}
"""IPOPT options of the one retry on the same mesh after a run that did not converge."""

MIN_PASS_S = 1.0
"""A pass is not started with less than this much of the time limit left, s."""

MAX_EXCHANGES = 4
"""Most tension-driven passes on one mesh (:func:`exchanged_checks`), besides the doublings."""

MAX_EXTRA_CHECKS = 12
"""Most check points the tension-driven step adds to one interval."""

TENSION_CHECKS = ("tension_floor", "tension_ceiling")
"""Replay checks repaired by more check points on the same mesh when the states agree."""

MESH_CHECKS = ("state_agreement", "tension_floor", "no_slack", "tension_ceiling")
"""Replay checks that a finer mesh can repair."""

HULL_TRIGGER = 1e-3
"""Relative excess of the reel-acceleration limit between the nodes that switches the hull bounds on."""

OVERSHOOT_SAMPLES = 64
"""Points per interval at which :func:`reel_overshoot` evaluates the control polynomials."""

PASS_STAGES = ("precheck_s", "reference_orbit_s", "guess_s", "build_s", "solve_s", "kkt_s", "verification_s",
               "integration_s", "tension_grid_s", "extreme_search_s", "repair_analysis_s")
"""Stages of one pass in ``timings.passes[]``, in the order of the solve (``docs/outputs.md``)."""


@dataclass
class Checked:
    """A solution with its independent checks: ``verification`` is ``None`` unless it was optimal."""

    solution: Solution
    verification: Verification | None
    kkt: KKTReport | None
    note: str = ""
    check_timings: dict[str, float] = dataclasses.field(default_factory=dict)
    """Seconds of :func:`check`: ``kkt_s`` (a recorded KKT report costs nothing), ``verification_s``
    and the replay's own stages (``Verification.timings``)."""
    timings: dict[str, object] | None = None
    """The stage times of the whole sequence of passes (:func:`sequence_timings`), set by
    :func:`solve_verified`."""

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
    watch = Stopwatch()
    with watch("kkt_s"):
        kkt = solution_kkt(problem, solution)
    if solution.status != "optimal":
        return Checked(solution, None, kkt, check_timings=watch.seconds)
    try:
        with watch("verification_s"):
            verification = verify(problem, solution)
    except (SolveError, DegenerateFormationError) as exc:
        return Checked(solution, None, kkt, f"the simulator replay failed: {exc}",
                       check_timings=watch.seconds)
    replay_stages = {k: v for k, v in verification.timings.items() if k != "total_s"}
    return Checked(solution, verification, kkt, check_timings={**watch.seconds, **replay_stages})


def pass_timings(c: Checked, total_s: float, repair_analysis_s: float = 0.0) -> dict[str, object]:
    """One entry of ``timings.passes``: the pass's intervals, its wall time ``total_s`` and the
    seconds of each of :data:`PASS_STAGES` (0 for a stage it did not run)."""
    spent = merged(c.solution.timings, c.check_timings, {"repair_analysis_s": repair_analysis_s})
    return {"intervals": c.solution.intervals, "total_s": total_s,
            **{stage: spent.get(stage, 0.0) for stage in PASS_STAGES}}


def sequence_timings(passes: list[dict[str, object]]) -> dict[str, object]:
    """The timings of a sequence of passes: each stage summed over them, the first pass's and the
    repairs' wall times, the number of repair passes, and the passes themselves."""
    totals = merged(*({k: cast(float, p[k]) for k in PASS_STAGES} for p in passes))
    walls = [cast(float, p["total_s"]) for p in passes]
    return {**totals, "first_solve_s": walls[0], "repairs_s": float(sum(walls[1:])),
            "repair_passes": len(passes) - 1, "passes": passes}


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


def reel_overshoot(problem: Problem, sol: Solution, samples: int = OVERSHOOT_SAMPLES) -> float:
    """Largest reel acceleration of ``sol``'s control polynomials over the problem's limit, on
    ``samples`` points per interval (0 without a limit)."""
    if problem.bounds.accel_max_mps2 is None:
        return 0.0
    s = (np.arange(samples) + 0.5) / samples
    u = np.einsum("km,imn->ikn", co.control_interpolation_matrix(sol.degree, s), sol.U[..., :sol.n_teth])
    return float(np.abs(u).max() / problem.units.accel_mps2_to_rel(problem.bounds.accel_max_mps2))


def _hull_repair(problem: Problem, c: Checked) -> float | None:
    """The overshoot of :func:`reel_overshoot` when it calls for the hull bounds, else ``None``."""
    if c.solution.hull_checks or (c.solution.hull_checks is None and problem.mesh.hull_checks):
        return None
    over = reel_overshoot(problem, c.solution)
    return over if over > 1.0 + HULL_TRIGGER else None


def _entry(c: Checked, start: str) -> dict[str, object]:
    sol = c.solution
    extra = None if sol.extra_checks is None else sum(int(e.size) for e in sol.extra_checks)
    return {"intervals": sol.intervals, "degree": sol.degree, "extra_check_points": extra,
            "hull_checks": sol.hull_checks,
            "objective": sol.objective, "iterations": sol.iterations, "solve_time_s": sol.solve_time_s,
            "status": sol.status,
            "verified": c.verified, "failed_checks": _failed(c), "start": start}


def exchanged_checks(problem: Problem, c: Checked) -> list[np.ndarray] | None:
    """The extra check points with the replay's worst tension excursions added, or ``None``
    when that is not the repair: the states disagree (the mesh is too coarse), the solution
    does not record its check points, or the dipping intervals are full (:data:`MAX_EXTRA_CHECKS`).

    A converged plan that meets the floor at its nodes and check points can still dip between
    them when the tension is a near-cancellation of large terms (perturbed deploy-min-time: one
    reel-acceleration limit changes a tension by 17 times the floor, and the optimal tension
    touches the floor at the vertex of a parabola with a curvature of ~180 floors per unit
    interval time squared, so 7 evenly spaced points per gap still allow an 8 % dip). A finer
    uniform mesh does not help either: the optimizer places the dip between the new points.
    This step adds a check point where each tether's tension is worst in each interval where it
    leaves its bounds: the exchange method of semi-infinite programming.
    """
    sol, ver = c.solution, c.verification
    if ver is None or sol.extra_checks is None or not ver.checks.get("state_agreement", False):
        return None
    if not any(not ver.checks.get(k, True) for k in TENSION_CHECKS):
        return None
    dips = _binding(problem, sol, ver, tension_dips(problem, sol, ver))
    extra = [np.unique(np.concatenate([old, new])) if old.size + new.size <= MAX_EXTRA_CHECKS else old
             for old, new in zip(sol.extra_checks, dips, strict=True)]
    if all(e.size == old.size for e, old in zip(extra, sol.extra_checks, strict=True)):
        return None
    return extra


def _binding(problem: Problem, sol: Solution, ver: Verification, dips: list[np.ndarray]) -> list[np.ndarray]:
    """The dip positions where the collocation's own tension ``A^-1 b`` of its state and control
    polynomials accounts for at least half of the replay's excursion, so that a check point
    there binds. Where the polynomials stay (nearly) within the bounds and only the replay
    leaves them, the replay departs from the polynomials and the mesh is too coarse: on
    bench-planar-deploy at 20 intervals the polynomials touch the floor (0.9990 of it) where the
    replay is at 0.883, and added check points there change nothing."""
    rows = [i for i, s in enumerate(dips) if s.size]
    if not rows:
        return dips
    tr = mesh_transcription(problem, sol)
    lay, b, d = tr.layout, sol.breaks_hill, sol.degree
    s_all = np.concatenate([dips[i] for i in rows])
    owner = np.concatenate([[i] * dips[i].size for i in rows])
    X, U = sol.X / lay.x_scale, sol.U / lay.u_scale
    xs = np.stack([co.state_interpolation_matrix(d, s_all[k:k + 1])[0] @ X[i] for k, i in enumerate(owner)])
    us = np.stack([co.control_interpolation_matrix(d, s_all[k:k + 1])[0] @ U[i] for k, i in enumerate(owner)])
    t = b[owner] + np.diff(b)[owner] * s_all
    z = tr.polynomial_tensions(xs, us, t)
    T = problem.units.force_rel_to_n(z * lay.z_scale)
    T_rep = tension_on_grid(ver.trajectory, t)
    lo, hi = problem.bounds.tension_min_N, problem.bounds.tension_max_N
    bad = (lo - T > 0.5 * (lo - T_rep)) & (T_rep < lo)
    if hi is not None:
        bad |= (T - hi > 0.5 * (T_rep - hi)) & (T_rep > hi)
    bad = bad.any(axis=1)
    out = [np.zeros(0) for _ in dips]
    for i in rows:
        out[i] = s_all[(owner == i) & bad]
    return out


def _split_extra(extra: list[np.ndarray]) -> list[np.ndarray]:
    """Extra check points of each interval carried to its two halves (:func:`doubled`); one at the
    midpoint becomes the new break, where the nodes are checked already."""
    out = []
    for e in extra:
        out += [2.0 * e[e < 0.5], 2.0 * e[e > 0.5] - 1.0]
    return out


def doubled(breaks: np.ndarray) -> np.ndarray:
    """The mesh with every interval split at its midpoint."""
    breaks = np.asarray(breaks, float)
    return np.sort(np.concatenate([breaks, 0.5 * (breaks[:-1] + breaks[1:])]))


def _fallback(problem: Problem, kwargs: dict) -> dict | None:
    """``kwargs`` with :data:`FALLBACK_IPOPT_OPTIONS` added, or ``None`` when they do not apply
    (another backend, or options that already choose the barrier strategy)."""
    from planner.solving.solve import solver_options

    backend = kwargs.get("backend") or problem.solver.backend
    if backend != "ipopt":
        return None
    opts = solver_options(problem, kwargs.get("options"), backend)
    if opts.get("ipopt.mu_strategy") != "adaptive" or "ipopt.mu_oracle" in opts:
        return None
    return {**kwargs, "options": {**(kwargs.get("options") or {}), **FALLBACK_IPOPT_OPTIONS}}


def _reason(name: str, c: Checked, n_old: int, n_new: int, denser: list[np.ndarray] | None = None,
            overshoot: float | None = None) -> str:
    """One line saying why the mesh is refined."""
    if _not_converged(c):
        why = f"the solver did not converge ({c.solution.solver_status})"
    else:
        why = f"the simulator replay disagrees ({', '.join(k.replace('_', ' ') for k in _failed(c))})"
    if denser is not None:
        added = [e.size - o.size for e, o in zip(denser, c.solution.extra_checks or [], strict=True)]
        hull = ("" if overshoot is None else f", and the reel-acceleration polynomials bounded by their hull "
                f"(they reach {overshoot:.4g} of the limit between the nodes)")
        return (f"{name}: {why} at {n_old} intervals: solving again with {sum(added)} check points where "
                f"the tension is worst in the {sum(a > 0 for a in added)} intervals that leave its "
                f"bounds{hull}")
    return f"{name}: {why} at {n_old} intervals: solving again at {n_new}"


def plain_floor(problem: Problem) -> Problem:
    """``problem`` with the plain tension limits (``mesh.tension_margin`` off)."""
    return dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, tension_margin=False))


def margin_solve(problem: Problem, n: int, kwargs: dict,
                 checkpoint: Callable[[], None] | None = None) -> tuple[Solution, str]:
    """The first solve from the simulated guess with the tension margin, by continuation: on the
    plain limits first, then with the margin warm-started from that optimum; and the start it
    records. ``kwargs`` go to :func:`planner.solving.solve.build`; ``checkpoint`` is called after
    each solve.

    The tension limits are a nonconvex constraint and the problem has several local optima: on
    the plain limits and with the margin the same simulated guess can lead IPOPT to different
    ones. Measured on the perturbed bench-planar-deploy cases 14 and 28 of
    benchmarks/robustness.py at 40 intervals: 0.049695 and 0.082967 on the plain floor, 0.059037
    and 0.085972 with the margin from the guess, 0.049717 and 0.082983 with the margin
    warm-started from the plain optimum (2 iterations each; bench-planar-deploy 3). Where the
    plain solve is not optimal, the margin solve starts from the simulated guess; where the
    warm-started one is not, the plain solution is the pass's (its replay decides, and the
    repairs follow with the margin). The plain solve of a minimum-time problem starts from the
    reel-limited plan (:func:`planner.solving.free_time.first_solve`).

    The margin tightens only the simple bounds of the tensions, so the mesh is built once
    (:func:`~planner.solving.solve.build`) and every solve of the continuation is a call of its
    solver with other bounds (:meth:`~planner.solving.solve.Prepared.without_margin`); the warm
    start's IPOPT options need a second ``nlpsol`` on the same functions
    (:meth:`~planner.solving.solve.Prepared.warm`, milliseconds). The solutions are those of
    separate builds: the same NLP, bounds, starting points and options.
    """
    from planner.solving.solve import build, solve_prepared

    def after(sol: Solution) -> Solution:
        if checkpoint is not None:
            checkpoint()
        return sol

    built = build(problem, intervals=n, **kwargs)
    if isinstance(built, Solution):  # the request fails a necessary condition: its report
        return after(built), "simulated guess"
    plain = after(first_solve(problem, kwargs, built.without_margin()))  # its timings count the build
    built = built.counted()
    if plain.status != "optimal":
        sol = after(solve_prepared(built))
        return dataclasses.replace(sol, timings=merged(plain.timings, sol.timings)), "simulated guess"
    sol = after(solve_prepared(built.warm(), warm_start=plain))
    both = merged(plain.timings, sol.timings)
    if sol.status != "optimal":
        return dataclasses.replace(plain, timings=both), "simulated guess (plain limits)"
    return (dataclasses.replace(sol, timings=both),
            "simulated guess on the plain limits, then the tension margin warm-started")


def _first_pass(problem: Problem, n: int, refine_tol: float | None, warm: Solution | None,
                max_intervals: int, max_degree: int, kwargs: dict, solve: Callable[..., Solution],
                checkpoint: Callable[[], None] | None) -> tuple[Checked, list[dict[str, object]]]:
    """The first solve: on ``n`` uniform intervals (:func:`margin_solve` with the tension margin),
    or adaptive to ``refine_tol`` (refine.py)."""
    if refine_tol is None:
        if warm is None and problem.mesh.tension_margin:
            sol, start = margin_solve(problem, n, kwargs, checkpoint)
        elif warm is None:
            from planner.solving.solve import build

            built = build(problem, intervals=n, **kwargs)
            sol = built if isinstance(built, Solution) else first_solve(problem, kwargs, built)
            if checkpoint is not None:
                checkpoint()
            start = "simulated guess"
        else:
            sol, start = solve(problem, intervals=n, warm_start=warm, **kwargs), "warm start"
        current = check(problem, sol)
        return current, [_entry(current, start)]
    if warm is not None:
        raise InputError("adaptive refinement starts from the simulated guess: drop the warm start or the "
                         "refinement tolerance")
    first = solve_adaptive(problem, tol=refine_tol, intervals=n, max_intervals=max_intervals,
                           max_degree=max_degree, **kwargs)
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
                   refine_max_degree: int = REFINE_MAX_DEGREE,
                   on_refine: Callable[[str], None] | None = None,
                   checkpoint: Callable[[], None] | None = None, **kwargs: object) -> Checked:
    """Solve ``problem`` and refine while the replay disagrees; see the module docstring.

    With ``refine_tol`` the first solve is the residual-driven adaptive refinement of
    :func:`planner.solving.refine.solve_adaptive` to that tolerance, started on ``intervals``,
    raising the degree up to ``refine_max_degree``; the repairs after it keep the degree it reached.
    ``on_refine`` receives a one-line reason before each re-solve. ``checkpoint`` is called after
    every solve (before its checks); it stops the whole sequence by raising (the CLI raises
    when a signal arrived that a solver swallowed, so that an interrupt ends the repairs too).
    Other keyword arguments go
    to :func:`planner.solving.solve.solve` (``warm_start`` only to the first pass;
    ``time_limit_s`` is shared by all passes, a pass that falls back to the simulated guess
    inside :func:`~planner.solving.refine.solve_from_previous` gets the same remainder again).
    """
    from planner.solving.solve import solve as plain_solve

    def solve(*args: object, **kw: object) -> Solution:
        sol = plain_solve(*args, **kw)  # type: ignore[arg-type]
        if checkpoint is not None:
            checkpoint()
        return sol

    n = int(intervals or problem.mesh.intervals)
    warm = cast("Solution | None", kwargs.pop("warm_start", None))
    limit = kwargs.get("time_limit_s")
    deadline = None if limit is None else time.monotonic() + float(limit)  # type: ignore[arg-type]
    began = time.perf_counter()
    current, history = _first_pass(problem, n, refine_tol, warm, max_intervals, refine_max_degree, kwargs,
                                   solve, checkpoint)
    passes = [pass_timings(current, time.perf_counter() - began)]
    kwargs["degree"] = current.solution.degree
    breaks = current.solution.breaks_hill / current.solution.breaks_hill[-1]
    alt = _fallback(problem, kwargs) if _not_converged(current) and max_refinements > 0 else None
    if alt is not None and (timed := _left(alt, deadline)) is not None:
        if on_refine is not None:
            on_refine(f"{problem.name}: the solver did not converge ({current.solution.solver_status}) at "
                      f"{breaks.size - 1} intervals: solving again with IPOPT's probing barrier oracle")
        kwargs = alt
        began = time.perf_counter()
        current = check(problem, solve(problem, breaks=breaks, **timed))
        passes.append(pass_timings(current, time.perf_counter() - began))
        history.append(_entry(current, "simulated guess, mu_oracle = probing"))
    extra = current.solution.extra_checks
    doublings = exchanges = 0
    while max_refinements > 0:
        began = time.perf_counter()
        retry = _not_converged(current)
        denser = None
        if not retry and _refinable(current) and exchanges < MAX_EXCHANGES:
            denser = exchanged_checks(problem, current)
        overshoot = None if denser is None else _hull_repair(problem, current)
        if overshoot is not None:
            kwargs["hull_checks"] = True
        new = breaks if denser is not None else doubled(breaks)
        timed = _left(kwargs, deadline)
        if (not (retry or _refinable(current)) or new.size - 1 > max_intervals or timed is None
                or (denser is None and doublings >= max_refinements)):
            last = passes[-1]
            last["repair_analysis_s"] = cast(float, last["repair_analysis_s"]) + time.perf_counter() - began
            last["total_s"] = cast(float, last["total_s"]) + time.perf_counter() - began
            break
        analysis_s = time.perf_counter() - began
        doublings, exchanges = doublings + (denser is None), exchanges + (denser is not None)
        if on_refine is not None:
            on_refine(_reason(problem.name, current, breaks.size - 1, new.size - 1, denser, overshoot))
        if extra is not None:
            extra = denser if denser is not None else _split_extra(extra)
            timed = {**timed, "extra_checks": extra}
            if denser is None and current.solution.check_points is not None:
                timed["check_points"] = np.repeat(current.solution.check_points, 2)
        breaks = new
        if retry:
            sol, start = solve(problem, breaks=breaks, **timed), "simulated guess (no convergence before)"
        else:
            sol, start = solve_from_previous(problem, current.solution, breaks, **timed)
            if checkpoint is not None:
                checkpoint()
        current = check(problem, sol)
        passes.append(pass_timings(current, time.perf_counter() - began, analysis_s))
        history.append(_entry(current, start))
    if len(history) > 1 or refine_tol is not None:
        current = dataclasses.replace(current, solution=dataclasses.replace(current.solution,
                                                                              mesh_history=history))
    return dataclasses.replace(current, timings=sequence_timings(passes))
