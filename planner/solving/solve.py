"""Solve a problem: transcription, IPOPT through CasADi, and the :class:`Solution`.

IPOPT runs with the exact Hessian and MUMPS; the defaults below are overridden by the
problem's ``solver.options`` (data: IPOPT option names, with or without the ``ipopt.``
prefix). Build time (transcription and solver construction, derivatives included) and
solve time are measured separately; ``Solution.timings`` also splits off the precheck, the
reference orbit, the starting point (the simulated guess) and the KKT check. ``solve`` never
raises for a non-converged or infeasible run: it returns the Solution with its status, and
:meth:`Solution.raise_for_status` raises the typed error.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.errors import InputError
from planner.problem.initial import InitialState, initial_state
from planner.problem.precheck import Violation, necessary_conditions, summarize
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.solving.kkt import KKTReport, kkt_check, solver_kkt_functions, violations_by_family
from planner.solving.solution import Solution
from planner.solving.warm_start import warm_start_guess
from planner.timing import Stopwatch, merged
from planner.transcription.blocks import BlockDerivatives, DerivativeCache, block_derivatives
from planner.transcription.guess import Guess, naive_guess, starting_guess
from planner.transcription.nlp import Transcription
from planner.transcription.stage_form import StageForm, stage_form

OPTIMAL_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected",)
INFEASIBLE_IF_VIOLATED = ("Restoration_Failed", "Error_In_Step_Computation",
                          "Search_Direction_Becomes_Too_Small")
PRIMAL_TOL = 1e-6
"""Scaled constraint violation above which a stalled run counts as infeasible."""

ACCEPTABLE_KKT_TOL = 1e-6
"""An IPOPT "acceptable" point counts as optimal only if the independent KKT check passes this."""

STATUS_HINTS: dict[str, str] = {
    "Maximum_Iterations_Exceeded":
        "IPOPT reached its iteration limit: raise max_iter in [solver.options], refine the mesh or "
        "warm-start from a nearby solution",
    "Maximum_WallTime_Exceeded": "IPOPT reached the wall-clock limit: raise the time limit (--time-limit-s)",
    "Maximum_CpuTime_Exceeded": "IPOPT reached its CPU-time limit: raise max_cpu_time",
    "Restoration_Failed":
        "IPOPT's feasibility restoration failed (the constraints look inconsistent near this point): "
        "relax the named constraint or the horizon",
    "Invalid_Number_Detected":
        "a model function returned NaN or Inf at an iterate (a degenerate, collinear or collapsed "
        "formation): check the length bounds, the triangle margin and the guess",
    "Infeasible_Problem_Detected":
        "IPOPT converged to a point of locally minimal infeasibility: relax the named constraint or "
        "the horizon",
    "Solved_To_Acceptable_Level":
        "IPOPT stopped at an acceptable point that fails the independent KKT check: tighten "
        "acceptable_tol or refine the mesh",
    "Error_In_Step_Computation":
        "IPOPT could not compute a step (singular KKT matrix): check for redundant constraints or a "
        "degenerate formation",
}
"""What each non-optimal IPOPT status means for the user, and what to change."""

IterationCallback = Callable[[int, float, float, float], None]
"""Called after every IPOPT iteration with ``(iteration, objective, inf_pr, inf_du)``."""

GuessMaker = Callable[[Transcription, InitialState], Guess]
"""Makes the starting point of a solve on its transcription (:func:`solve`'s ``guess``)."""

DEFAULT_OPTIONS: dict[str, object] = {
    "ipopt.linear_solver": "mumps",
    "ipopt.hessian_approximation": "exact",
    "ipopt.mu_strategy": "adaptive",
    "ipopt.mumps_pivtol": 1e-8,
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_pivot_order": 0,
    "ipopt.tol": 1e-8,
    "ipopt.honor_original_bounds": "yes",
    "ipopt.max_iter": 500,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
}
"""Measured on bench-planar-deploy (see benchmarks/bench_solve.py): the adaptive barrier
update cuts the iterations from ~50 to ~15, a small MUMPS pivot tolerance avoids repeated
factorizations, and switching MUMPS' own scaling off (the NLP is scaled already) brings the
iterations to 10-11. Ordering: with the check-point states substituted the AMD
ordering (0) is the fastest measured (median solve with compiled derivatives: 0.41 s vs 0.49 s
for AMF at 40 intervals, 2.46 vs 3.22 s at 160, 11.5 vs 13.5 s at 640, 18.8 s and 15
iterations vs 32.9 s and 21 at 1000 (2 solves each, beside other work); before, with the
state copies, AMF was the faster, and 1.6x faster than the automatic choice, METIS, at 160).
deploy-min-time, which keeps the copies (:attr:`Transcription.check_copies`), now also solves
faster with AMD: 5.4 s and 60 iterations against 8.5 s and 72 with AMF (median of 3).
Honouring the original bounds keeps the tension floor exact (IPOPT relaxes bounds by 1e-8
absolute in the scaled variables, 2e-6 of the floor)."""

WARM_START_OPTIONS: dict[str, object] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
}
"""Used when the warm start carries multipliers on the same mesh."""

_CASADI_LEVEL = {"print_time", "expand", "record_time", "error_on_fail", "verbose", "calc_lam_p"}


FATROP_OPTIONS: dict[str, object] = {
    "fatrop.print_level": 0,
    "fatrop.tol": 1e-8,
    "fatrop.mu_init": 1e-5,
    "fatrop.max_iter": 500,
    "print_time": False,
}
"""Defaults of the fatrop backend. Fatrop's barrier update is monotone; from the simulated
guess a small initial barrier keeps it in the basin IPOPT's adaptive update finds (on
bench-planar-deploy at 40 intervals ``mu_init`` 0.1 and 1e-3 end at the other local optimum
0.05288, 1e-5 at 0.0457335 in 30 iterations)."""

FATROP_STATUS = {"SOLVER_RET_SUCCESS": "Solve_Succeeded", "SOLVER_RET_LIMITED": "Maximum_Iterations_Exceeded",
                 "SOLVER_RET_NAN": "Invalid_Number_Detected",
                 "SOLVER_RET_INFEASIBLE": "Infeasible_Problem_Detected"}
"""Fatrop's unified return statuses in IPOPT's names (which :func:`classify` reads)."""

FATROP_FLAGS = {1: "Maximum_Iterations_Exceeded"}
"""Fatrop return flags that CasADi reports as ``SOLVER_RET_UNKNOWN``: flag 1 is the iteration
limit (measured with ``fatrop.max_iter = 1``, tests/transcription/test_stage_form.py)."""

BACKENDS = ("ipopt", "fatrop")


def solver_options(problem: Problem, extra: dict[str, object] | None = None,
                   backend: str = "ipopt") -> dict[str, object]:
    """Solver/CasADi options: the backend's defaults, then the problem's data, then ``extra``.

    Option names without a dot go to the backend (``ipopt.`` or ``fatrop.`` prefix); CasADi's
    own options (``print_time``, ``expand``, ...) pass as they are. The problem's options are
    written for its own ``[solver] backend`` and are left out when another backend is asked for.
    """
    opts = dict(DEFAULT_OPTIONS if backend == "ipopt" else FATROP_OPTIONS)
    own = list(problem.solver.options) if backend == problem.solver.backend else []
    for key, value in [*own, *(extra or {}).items()]:
        name = key if ("." in key or key in _CASADI_LEVEL) else f"{backend}.{key}"
        opts[name] = value
    return opts


@dataclass
class Prepared:
    """A transcription with its initial state and the solver built for it."""

    transcription: Transcription
    initial: InitialState
    solver: ca.Function
    build_time_s: float
    stage: StageForm | None = None
    """The stage-ordered form the solver was built on (fatrop backend), else ``None``."""
    derivatives: str = "casadi"
    """``Solution.derivatives``: ``"compiled"``, ``"templates"`` or ``"casadi"``."""
    callback: ca.Callback | None = None
    """The IPOPT iteration callback, kept alive as long as the solver that calls it."""
    reference_orbit_s: float = 0.0
    """The part of ``build_time_s`` spent on the reference orbit and the initial state."""
    oracle: dict | None = None
    """The NLP handed to ``nlpsol`` (the solver's own functions are derived from it)."""
    request: dict[str, object] = dataclasses.field(default_factory=dict)
    """The extra solver options of the request (``options`` of :func:`prepare`)."""
    built_on: dict[str, object] = dataclasses.field(default_factory=dict)
    """The ``nlpsol`` options that hand over the derivatives, the iteration callback and the stage
    structure (besides the solver's own options)."""
    precheck_s: float = 0.0
    """Seconds of the necessary conditions checked before the build (:func:`build`)."""
    added_s: float | None = None
    """The seconds a solve on this build counts as its ``build_s``: ``None`` for all of
    ``build_time_s`` (the first solve on a build), else what it added to a build another solve
    has counted (:meth:`warm`; :meth:`counted`)."""

    def counted(self) -> Prepared:
        """This build with its seconds counted already (by the solve made on it first)."""
        return dataclasses.replace(self, added_s=self.added_s or 0.0)

    def without_margin(self) -> Prepared:
        """The same solver on the plain tension limits (:meth:`Transcription.without_margin`):
        only the simple bounds differ, which a solver takes with every call."""
        tr = self.transcription.without_margin()
        stage = self.stage
        if stage is not None:  # the stage form's variables: the transcription's, then x_N (free)
            stage = dataclasses.replace(stage, lbx=np.concatenate([tr.lbx, stage.lbx[tr.nw:]]),
                                        ubx=np.concatenate([tr.ubx, stage.ubx[tr.nw:]]))
        return dataclasses.replace(self, transcription=tr, stage=stage)

    def warm(self) -> Prepared:
        """The solver of a warm start on this mesh (IPOPT with :data:`WARM_START_OPTIONS` under the
        request's own options, as :func:`solve` builds it); fatrop's is this one."""
        return self.with_options(WARM_START_OPTIONS)

    def with_options(self, options: dict[str, object]) -> Prepared:
        """This build's IPOPT solver with ``options`` under the request's own options (fatrop's
        is this one).

        The new ``nlpsol`` is built on the same NLP functions and derivative functions, whose
        derived functions CasADi keeps: bench-planar-deploy at 40 intervals 2 ms against 0.2 s for
        the first. A solve on it counts those seconds, and the build's where no solve on this build
        has counted them yet.
        """
        if self.stage is not None or self.oracle is None:
            return self
        start = time.perf_counter()
        problem = self.transcription.problem
        opts = {**solver_options(problem, {**options, **self.request}), **self.built_on}
        solver = ca.nlpsol("tetherplan", "ipopt", self.oracle, opts)
        added = time.perf_counter() - start
        return dataclasses.replace(self, solver=solver, build_time_s=self.build_time_s + added,
                                   added_s=None if self.added_s is None else self.added_s + added)


class _ProgressCallback(ca.Callback):
    """IPOPT iteration hook reporting ``(iteration, objective, inf_pr, inf_du)``.

    ``inf_pr`` is the largest bound violation of ``g`` and ``inf_du`` the largest entry of
    ``grad f + J^T lam_g + lam_x``, both in the scaled NLP, computed at the iterate.
    """

    def __init__(self, tr: Transcription, user: IterationCallback,
                 blocks: BlockDerivatives | None = None) -> None:
        ca.Callback.__init__(self)
        self.tr, self.user, self.count = tr, user, 0
        if blocks is None:
            x = tr.nlp["x"]
            lg = (ca.MX if isinstance(x, ca.MX) else ca.SX).sym("lg", tr.ng)
            grad = ca.gradient(tr.nlp["f"] + ca.dot(lg, tr.nlp["g"]), x)
            self.grad_l = ca.Function("grad_l", [x, lg], [grad])
        else:  # the reverse derivative of the mapped templates: no flat graph, no Jacobian
            w, lam = ca.MX.sym("x", tr.nw), ca.MX.sym("lg", tr.ng)
            grad = ca.gradient(blocks.objective(w) + ca.dot(lam, blocks.constraints(w)), w)
            self.grad_l = ca.Function("grad_l", [w, lam], [grad])
        self.construct("progress", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.tr.nw, "lam_x": self.tr.nw, "g": self.tr.ng, "lam_g": self.tr.ng}.get(name)
        return ca.Sparsity.dense(size, 1) if size is not None else ca.Sparsity(0, 0)

    def eval(self, arg: list[ca.DM]) -> list[int]:
        x, f, g, lam_x, lam_g = (np.asarray(arg[k]).ravel() for k in range(5))
        viol = np.maximum(self.tr.lbg - g, g - self.tr.ubg)
        inf_pr = float(np.max(viol, initial=0.0))
        inf_du = float(np.max(np.abs(np.asarray(self.grad_l(x, lam_g)).ravel() + lam_x), initial=0.0))
        self.user(self.count, float(f[0]), inf_pr, inf_du)
        self.count += 1
        return [0]


def prepare(problem: Problem, *, intervals: int | None = None, degree: int | None = None,
            breaks: np.ndarray | None = None, callback: IterationCallback | None = None,
            options: dict[str, object] | None = None, explicit_starts: bool = False,
            graph: str = "sx", check_points: int | Sequence[int] | None = None,
            backend: str | None = None, extra_checks: Sequence[Sequence[float]] | None = None,
            derivatives: str = "blocks", codegen: bool | None = None, reduce: bool | None = None,
            hull_checks: bool | None = None, templates: DerivativeCache | None = None) -> Prepared:
    """Build the transcription and the solver (timed as the build).

    ``explicit_starts`` and ``graph`` select the transcription variants of
    :class:`~planner.transcription.nlp.Transcription` (the stage form a
    structure-exploiting solver needs, and the mapped MX graph). ``backend`` is ``ipopt``
    or ``fatrop`` (default: the problem's ``[solver] backend``); fatrop is built on the
    :mod:`~planner.transcription.stage_form` of an ``explicit_starts`` transcription and reports
    no iterations to ``callback``. ``derivatives="blocks"`` hands IPOPT the Jacobian and
    Hessian assembled from per-interval derivatives (:mod:`planner.transcription.blocks`; the
    same values, a fraction of the build time) where the transcription allows it; ``"flat"``
    lets CasADi differentiate the whole graph. ``codegen`` compiles the per-interval
    derivative functions to C (:mod:`planner.transcription.codegen`; blocks only; default: the
    problem's ``[solver] codegen``). ``reduce`` carries the node states in the reduced
    coordinates of :func:`~planner.transcription.model.state_reduction` (default: for
    ipopt only). Fatrop keeps the full state: given the reduced form it solved
    bench-planar-deploy at 40 intervals in 1.00 s instead of 2.52 s (30 iterations each), but
    stopped without converging on halo-hold at 40 and 50 intervals (full state: 19 and 105
    iterations); the cause was not found. ``hull_checks``
    overrides the problem's ``mesh.hull_checks``. ``templates`` keeps the interval templates'
    derivatives for the next build (:class:`~planner.transcription.blocks.DerivativeCache`: the
    passes of a repair loop, the runs of a sweep); ``None`` shares nothing.
    """
    start = time.perf_counter()
    backend = backend or problem.solver.backend
    if backend not in BACKENDS:
        raise InputError(f"unknown solver backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    reference = reference_orbit(problem.orbit, problem.units)
    initial = initial_state(problem, reference)
    reference_s = time.perf_counter() - start
    tr = Transcription(problem, initial, reference, intervals=intervals, degree=degree, breaks=breaks,
                       explicit_starts=explicit_starts or backend == "fatrop", graph=graph,
                       check_points=check_points, extra_checks=extra_checks, hull_checks=hull_checks,
                       reduce=backend != "fatrop" if reduce is None else reduce)
    opts = solver_options(problem, options, backend)
    request = dict(options or {})
    if backend == "fatrop":
        sf = stage_form(tr)
        structure = {"structure_detection": "manual", **sf.structure}
        solver = ca.nlpsol("tetherplan", "fatrop", sf.nlp, {**opts, **structure})
        return Prepared(tr, initial, solver, time.perf_counter() - start, sf, reference_orbit_s=reference_s,
                        oracle=sf.nlp, request=request, built_on=structure)
    if derivatives not in ("blocks", "flat"):
        raise InputError(f"derivatives must be 'blocks' or 'flat', not {derivatives!r}")
    codegen = problem.solver.codegen if codegen is None else codegen
    blocks = block_derivatives(tr, codegen=codegen, cache=templates) if derivatives == "blocks" else None
    built_on: dict[str, object] = {} if blocks is None else dict(blocks.options())
    if blocks is not None:  # the messages of a failed solve read the rows: no flat graph for them
        tr.evaluate_rows_with(blocks.constraints)
    progress = None if callback is None else _ProgressCallback(tr, callback, blocks)
    if progress is not None:
        built_on["iteration_callback"] = progress
    oracle = tr.nlp if blocks is None else blocks.oracle()
    solver = ca.nlpsol("tetherplan", "ipopt", oracle, {**opts, **built_on})
    kind = "casadi" if blocks is None else "compiled" if codegen else "templates"
    return Prepared(tr, initial, solver, time.perf_counter() - start, derivatives=kind, callback=progress,
                    reference_orbit_s=reference_s, oracle=oracle, request=request, built_on=built_on)


def run(prep: Prepared, guess: Guess) -> Solution:
    """Solve a prepared NLP from ``guess`` and package the result with its independent KKT check."""
    tr, sf = prep.transcription, prep.stage
    x0 = np.clip(guess.x, tr.lbx, tr.ubx)
    bounds = (tr.lbx, tr.ubx, tr.lbg, tr.ubg) if sf is None else (sf.lbx, sf.ubx, sf.lbg, sf.ubg)
    args: dict[str, object] = dict(zip(("lbx", "ubx", "lbg", "ubg"), bounds, strict=True))
    args["x0"] = x0 if sf is None else sf.primal(x0)
    if guess.lam_g is not None and guess.lam_x is not None:
        lam = (guess.lam_g, guess.lam_x) if sf is None else sf.multipliers(guess.lam_g, guess.lam_x)
        args.update(lam_g0=lam[0], lam_x0=lam[1])
    if prep.callback is not None:  # each run counts its own iterations
        prep.callback.count = 0
    start = time.perf_counter()
    try:
        res = dict(prep.solver(**args))
        stats = prep.solver.stats()
    except RuntimeError as exc:  # an evaluation error CasADi raises instead of returning a status
        res = {"x": args["x0"], "f": np.nan, "lam_g": np.zeros(bounds[2].size),
               "lam_x": np.zeros(bounds[0].size)}
        stats = {"return_status": f"Solver_Error: {str(exc).splitlines()[0][:200]}", "iter_count": 0}
    solve_time = time.perf_counter() - start
    # The independent check runs in the solver's own ordering (CasADi's derivatives of that NLP).
    start = time.perf_counter()
    report = kkt_check(solver_kkt_functions(prep.solver), np.asarray(res["x"]).ravel(),
                       np.asarray(res["lam_g"]).ravel(), np.asarray(res["lam_x"]).ravel(), *bounds)
    kkt_s = time.perf_counter() - start
    if sf is not None:
        res["x"], res["lam_g"], res["lam_x"] = sf.back(res["x"], res["lam_g"], res["lam_x"])
        stats = _fatrop_stats(stats)
    x = np.asarray(res["x"]).ravel()
    solver_status = str(stats["return_status"])
    status = classify(solver_status, tr, x, report)
    message = failure_message(status, solver_status, tr, x, solver="IPOPT" if sf is None else "fatrop")
    sol = package(tr, x, res, stats, status, message, prep.build_time_s, solve_time)
    timings = ({"precheck_s": prep.precheck_s, "reference_orbit_s": prep.reference_orbit_s,
                "build_s": prep.build_time_s - prep.reference_orbit_s}
               if prep.added_s is None else {"reference_orbit_s": 0.0, "build_s": prep.added_s})
    timings.update(solve_s=solve_time, kkt_s=kkt_s)
    return dataclasses.replace(sol, kkt=report.as_dict(), derivatives=prep.derivatives, timings=timings)


def _fatrop_stats(stats: dict) -> dict:
    """Fatrop's statistics with its status in IPOPT's names (:data:`FATROP_STATUS`)."""
    unified = str(stats.get("unified_return_status", ""))
    flag = stats.get("return_status")
    status = FATROP_STATUS.get(unified) or FATROP_FLAGS.get(flag if isinstance(flag, int) else -999)
    status = status or f"Fatrop_Failed (return flag {flag}, {unified})"
    if str(flag).startswith("Solver_Error"):
        status = str(flag)
    return {**stats, "return_status": status}


def precheck_report(problem: Problem, violations: list[Violation], *, intervals: int, degree: int,
                    check_points: int | Sequence[int] | None = None) -> Solution:
    """The ``infeasible`` :class:`Solution` of a request that fails a necessary condition.

    IPOPT is not run: the transcription is built (exports need its layout) and the report
    holds the constant-state starting point, zero multipliers and its KKT residuals, with the
    violated conditions as the message.
    """
    start = time.perf_counter()
    reference = reference_orbit(problem.orbit, problem.units)
    initial = initial_state(problem, reference)
    tr = Transcription(problem, initial, reference, intervals=intervals, degree=degree,
                       check_points=check_points)
    x = np.clip(naive_guess(tr).x, tr.lbx, tr.ubx)
    f = float(ca.Function("f", [tr.nlp["x"]], [tr.nlp["f"]])(x))
    res = {"f": f, "lam_g": np.zeros(tr.ng), "lam_x": np.zeros(tr.nw)}
    stats = {"return_status": "Not_Solved_Infeasible_Request", "iter_count": 0}
    message = summarize(violations) + " (found before the solve)"
    sol = package(tr, x, res, stats, "infeasible", message, time.perf_counter() - start, 0.0)
    report = kkt_check(tr.nlp, x, sol.lam_g, sol.lam_x, tr.lbx, tr.ubx, tr.lbg, tr.ubg)
    return dataclasses.replace(sol, kkt=report.as_dict(), timings={"build_s": time.perf_counter() - start})


def package(tr: Transcription, x: np.ndarray, res: dict, stats: dict, status: str, message: str,
            build_time_s: float, solve_time_s: float) -> Solution:
    """The :class:`Solution` of a transcription at the primal point ``x``."""
    X, U, Z = tr.unpack(x)
    t_hill = tr.node_times_hill(x)
    it = stats.get("iterations", {})
    hist = np.column_stack([np.arange(len(it.get("obj", []))), it.get("obj", []), it.get("inf_pr", []),
                            it.get("inf_du", [])]) if it else np.zeros((0, 4))
    breaks = tr.breaks * float(tr.tau_final(x)) * tr.scales.t_ref_hill
    lay = tr.layout
    return Solution(
        problem=tr.problem.name, status=status, solver_status=str(stats["return_status"]), message=message,
        iterations=int(stats.get("iter_count", 0)), objective=float(res["f"]), build_time_s=build_time_s,
        solve_time_s=solve_time_s, degree=tr.degree, n_sat=lay.n_sat, n_teth=lay.n_teth,
        cm_states=lay.cm_states, station_keeping=lay.station_keeping, n_radps=tr.problem.units.n_radps,
        hill_length_m=tr.problem.units.length_m,
        breaks_hill=breaks, t_hill=t_hill, X=X, U=U, Z=Z,
        R_ref=tr.reference_states(t_hill.ravel()).reshape(*t_hill.shape, 6), x=x,
        lam_g=np.asarray(res["lam_g"]).ravel(), lam_x=np.asarray(res["lam_x"]).ravel(),
        lbx=tr.lbx.copy(), ubx=tr.ubx.copy(), lbg=tr.lbg.copy(), ubg=tr.ubg.copy(),
        x_scale=lay.x_scale.copy(), u_scale=lay.u_scale.copy(), z_scale=lay.z_scale.copy(), history=hist,
        check_points=tr.check_counts.copy(), extra_checks=[e.copy() for e in tr.extra_checks],
        hull_checks=tr.hull_checks, reduced_states=tr.reduced, explicit_starts=tr.explicit_starts,
    )


def solve(problem: Problem, *, intervals: int | None = None, degree: int | None = None,
          warm_start: Solution | None = None, callback: IterationCallback | None = None,
          guess: Guess | GuessMaker | None = None, options: dict[str, object] | None = None,
          check_points: int | Sequence[int] | None = None, time_limit_s: float | None = None,
          breaks: np.ndarray | None = None, backend: str | None = None,
          extra_checks: Sequence[Sequence[float]] | None = None, hull_checks: bool | None = None,
          templates: DerivativeCache | None = None) -> Solution:
    """Transcribe and solve ``problem``; see the module docstring.

    Parameters
    ----------
    problem
        The maneuver.
    intervals, degree
        Mesh (defaults from ``problem.mesh``).
    warm_start
        A previous solution: reused as it is on the same mesh, interpolated otherwise.
    callback
        Progress hook ``(iteration, objective, inf_pr, inf_du)``.
    guess
        An explicit starting point, or a function making one on the prepared transcription
        (overrides ``warm_start`` and the simulated guess).
    options
        Extra solver options (after the problem's own).
    check_points
        Check points per gap between nodes where the tension and reel limits are also enforced
        (:meth:`Transcription.check_fractions`), one count or one per interval; 0 bounds the
        collocation points only.
    extra_checks
        Further check-point positions of each interval, in its unit time ``(0, 1)``.
    hull_checks
        Bound the control polynomials' hull in every interval (default: the problem's
        ``mesh.hull_checks``).
    time_limit_s
        Wall-clock limit of the IPOPT run (its ``max_wall_time``), s; ``None`` for none.
    breaks
        Non-uniform mesh: increasing breaks from 0 to 1 as fractions of the horizon
        (overrides ``intervals``).
    backend
        ``ipopt`` or ``fatrop`` (default: the problem's ``[solver] backend``). Fatrop is given
        a copy of a free final time in every stage and has no wall-clock limit.
    templates
        Derivatives of interval templates shared with other solves (:func:`prepare`).

    A request that violates a necessary condition (:mod:`planner.problem.precheck`) is
    reported ``infeasible`` without running IPOPT.
    """
    opts = dict(options or {})
    backend = backend or problem.solver.backend
    n_int = int(intervals or problem.mesh.intervals) if breaks is None else int(np.size(breaks) - 1)
    deg = int(degree or problem.mesh.degree)
    same_mesh = warm_start is not None and warm_start.intervals == n_int and warm_start.degree == deg
    if same_mesh and breaks is not None and warm_start is not None:
        same_mesh = bool(np.allclose(warm_start.breaks_hill / warm_start.breaks_hill[-1], breaks))
    if guess is None and same_mesh and backend == "ipopt":
        opts = {**WARM_START_OPTIONS, **opts}
    built = build(problem, intervals=n_int, degree=deg, breaks=breaks, callback=callback, options=opts,
                  check_points=check_points, time_limit_s=time_limit_s, backend=backend,
                  extra_checks=extra_checks, hull_checks=hull_checks, templates=templates)
    if isinstance(built, Solution):
        return built
    return solve_prepared(built, warm_start=warm_start, guess=guess)


def build(problem: Problem, *, intervals: int | None = None, degree: int | None = None,
          breaks: np.ndarray | None = None, callback: IterationCallback | None = None,
          options: dict[str, object] | None = None, check_points: int | Sequence[int] | None = None,
          time_limit_s: float | None = None, backend: str | None = None,
          extra_checks: Sequence[Sequence[float]] | None = None, hull_checks: bool | None = None,
          templates: DerivativeCache | None = None) -> Prepared | Solution:
    """What :func:`solve` builds, to be solved by :func:`solve_prepared` (once or several times):
    the necessary conditions checked, then :func:`prepare` with the time limit as IPOPT's
    ``max_wall_time``; a request that violates a condition gives its ``infeasible`` report instead.
    The arguments are :func:`solve`'s."""
    opts = dict(options or {})
    backend = backend or problem.solver.backend
    if time_limit_s is not None:
        if backend == "fatrop":
            raise InputError("the fatrop backend has no wall-clock limit: drop the time limit or use ipopt")
        opts["ipopt.max_wall_time"] = float(time_limit_s)
    n_int = int(intervals or problem.mesh.intervals) if breaks is None else int(np.size(breaks) - 1)
    deg = int(degree or problem.mesh.degree)
    watch = Stopwatch()
    with watch("precheck_s"):
        violations = necessary_conditions(problem)
    if violations:
        sol = precheck_report(problem, violations, intervals=n_int, degree=deg, check_points=check_points)
        return dataclasses.replace(sol, timings=merged(watch.seconds, sol.timings))
    prep = prepare(problem, intervals=n_int, degree=deg, breaks=breaks, callback=callback, options=opts,
                   check_points=check_points, backend=backend, extra_checks=extra_checks,
                   hull_checks=hull_checks, templates=templates)
    return dataclasses.replace(prep, precheck_s=watch.seconds["precheck_s"])


def solve_prepared(prep: Prepared, *, warm_start: Solution | None = None,
                   guess: Guess | GuessMaker | None = None) -> Solution:
    """Solve a build of :func:`build` from ``guess``, else from ``warm_start`` (as it is on the same
    mesh, interpolated otherwise), else from the simulated guess; a callable ``guess`` makes the
    starting point from the transcription and the initial state."""
    watch = Stopwatch()
    if guess is None or callable(guess):
        with watch("guess_s"):
            guess = (_starting_point(prep, warm_start) if guess is None
                     else guess(prep.transcription, prep.initial))
    sol = run(prep, guess)
    return dataclasses.replace(sol, timings=merged(watch.seconds, sol.timings))


def _starting_point(prep: Prepared, warm_start: Solution | None) -> Guess:
    """The warm start interpolated onto the prepared mesh, else the simulated guess."""
    tr = prep.transcription
    if warm_start is not None:
        return warm_start_guess(tr, warm_start)
    return starting_guess(tr, prep.initial)


def classify(solver_status: str, tr: Transcription, x: np.ndarray, kkt: KKTReport | None = None) -> str:
    """``optimal``, ``infeasible`` or ``failed`` from IPOPT's status and the returned point.

    ``Solved_To_Acceptable_Level`` is optimal only when the independent KKT check ``kkt``
    passes :data:`ACCEPTABLE_KKT_TOL`.
    """
    return solver_outcome(solver_status, kkt, lambda: row_violation(tr, x))


def solver_outcome(solver_status: str, kkt: KKTReport | None, violation: Callable[[], float]) -> str:
    """:func:`classify` of any NLP: ``violation()`` is the largest row violation of the returned point,
    asked only when the status leaves feasibility open."""
    if solver_status == "Solved_To_Acceptable_Level":
        return "optimal" if kkt is not None and kkt.passes(ACCEPTABLE_KKT_TOL) else "failed"
    if solver_status in OPTIMAL_STATUSES:
        return "optimal"
    if solver_status in INFEASIBLE_STATUSES:
        return "infeasible"
    if solver_status in INFEASIBLE_IF_VIOLATED and violation() > PRIMAL_TOL:
        return "infeasible"
    return "failed"


def row_violation(tr: Transcription, x: np.ndarray) -> float:
    """The largest violation of ``tr``'s rows at ``x`` (0 when every row holds)."""
    g = tr.constraint_values(x)
    return float(np.max(np.maximum(tr.lbg - g, g - tr.ubg), initial=0.0))


def failure_message(status: str, solver_status: str, tr: Transcription, x: np.ndarray,
                    solver: str = "IPOPT") -> str:
    """One line naming the most violated constraint family, where, and the binding bounds.

    ``solver`` names the backend that ran (IPOPT or fatrop) in the message.
    """
    if status == "optimal":
        return ""
    fams = violations_by_family(tr.constraint_values(x), tr.lbg, tr.ubg, tr.g_family, x, tr.lbx, tr.ubx,
                                tr.x_family)
    t_days = tr.problem.units.hill_to_days(1.0) * tr.node_times_hill(x)
    parts = []
    if fams:
        top = fams[0]
        i, j = tr.x_node[top.index] if top.is_bound else tr.g_node[top.index]
        size = f"{top.violation:.3g} (scaled)"
        if top.is_bound and top.family.startswith("tension"):
            scale = tr.layout.z_scale[0]
            size = f"{tr.problem.units.force_rel_to_n(top.violation * scale):.3g} N"
        parts.append(f"{top.family} cannot be met: deepest violation {size} at t = {t_days[i, j]:.4g} d")
    else:
        parts.append("no constraint is violated at the returned point")
    active = _active_bounds(tr, x)
    if active:
        listed = ", ".join(f"{name} ({count} nodes)" for name, count in active)
        parts.append(f"bounds active at most nodes: {listed}")
    verb = "reports an infeasible problem" if status == "infeasible" else "did not converge"
    hint = STATUS_HINTS.get(solver_status, "relax the named constraint or the horizon")
    return "; ".join(parts) + f"; {solver} {verb} ({solver_status}): {hint}"


def _active_bounds(tr: Transcription, x: np.ndarray, count: int = 2) -> list[tuple[str, int]]:
    """Families of simple bounds active at the most nodes (the ones that push back)."""
    tol = 1e-6 * np.maximum(1.0, np.abs(np.where(np.isfinite(tr.lbx), tr.lbx, 0.0)))
    at_lo = np.isfinite(tr.lbx) & (x - tr.lbx <= tol)
    at_hi = np.isfinite(tr.ubx) & (tr.ubx - x <= tol)
    fixed = tr.lbx == tr.ubx
    tally: dict[str, int] = {}
    for k in np.flatnonzero((at_lo | at_hi) & ~fixed):
        tally[tr.x_family[k]] = tally.get(tr.x_family[k], 0) + 1
    return sorted(tally.items(), key=lambda kv: -kv[1])[:count]
