"""``tetherplan solve NAME|FILE [--intervals N] [--degree D] [--out DIR] [--warm-start DIR] [--quiet]
[--time-limit-s S] [--max-refinements K] [--refine-tol TOL] [--refine-max-degree D] [--backend ipopt|fatrop]
[--codegen] [--timings]``.

Solves a named maneuver or a problem file, verifies the optimum (independent KKT check and
simulator replay, :mod:`planner.solving.verify`), repairs what the checks reject
(:mod:`planner.solving.verified_solve`: check points where the replay's tension dips, a doubled
mesh where the states disagree, at most ``--max-refinements`` doublings; a second barrier
strategy where IPOPT does not converge) and writes the exports (``profile.csv``,
``summary.json``, ``solution.npz``, figures) into ``--out`` (default ``tetherplan-out/NAME/``
under the current directory: :func:`~planner.surfaces.results_folder.default_out_dir`); the
figures are drawn by a process forked before the solve, which loads matplotlib meanwhile
(:mod:`planner.surfaces.figure_process`). On a
terminal a one-line progress display follows IPOPT's iterations. Every stage is timed into
``summary.json``'s ``timings`` (:mod:`planner.surfaces.timings`); ``--timings`` also prints them.
Exit code 0 for a verified
optimum, 1 for an infeasible, failed or unverified solve (the summary is still written and says
so), 2 for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
import time
from pathlib import Path

from planner.errors import InputError
from planner.physics.constants import SECONDS_PER_DAY
from planner.problem import sections
from planner.problem.catalog import safe_name
from planner.problem.files import load_problem
from planner.problem.presolve import presolve_checks
from planner.problem.robust import check_robust, load_robust
from planner.problem.spec import Problem
from planner.solving.kkt import KKTReport
from planner.solving.refine import MAX_DEGREE as REFINE_MAX_DEGREE
from planner.solving.solution import Solution
from planner.solving.solve import BACKENDS
from planner.solving.verified_solve import KKT_TOL, MAX_REFINEMENTS, is_verified, solve_verified
from planner.solving.verify import TENSION_MARGIN, Verification
from planner.solving.warm_start import read_warm_start
from planner.surfaces import figure_process, output_set, signals
from planner.surfaces.export import write_results
from planner.surfaces.export_json import unverified_message
from planner.surfaces.progress import IterationProgress, StageLines
from planner.surfaces.results_folder import default_out_dir, load_summary
from planner.surfaces.summary_table import summary_table
from planner.surfaces.timings import startup_s, timings_table
from planner.transcription.blocks import DerivativeCache

_HELP = """Solve a named maneuver or a problem file by Radau collocation and IPOPT, verify the optimum
(independent KKT check, replay through the forward simulator) and write profile.csv, summary.json,
solution.npz and figures/ into --out (default tetherplan-out/NAME/ under the current directory).
A NAME solves the installed copy of a named maneuver; to change one, edit a copy and solve the
file (tetherplan solve my.toml). Exit code 0 for a verified optimum,
1 for an infeasible, failed or unverified solve (the summary still says why), 2 for bad input."""


MAX_DEGREE = 9

MAX_INTERVALS = sections.MAX_INTERVALS
"""Most mesh intervals ``--intervals`` may ask for (the problem file's ``mesh.intervals`` limit)."""

MAX_DOUBLINGS = 10
"""Most doublings ``--max-refinements`` may allow (the doubled meshes stop at 2000 intervals anyway)."""

MAX_TIME_LIMIT_S = 1e7
"""Longest ``--time-limit-s`` (about 116 days)."""


def _warm_start(folder: str, problem: Problem) -> Solution:
    path = Path(folder) / "solution.npz"
    if not path.is_file():
        raise InputError(f"--warm-start {folder}: no solution.npz there; "
                         "give a folder written by tetherplan solve")
    return read_warm_start(path, problem, f"--warm-start {folder}")


def _check_mesh(args: argparse.Namespace) -> None:
    if args.intervals is not None and not 1 <= args.intervals <= MAX_INTERVALS:
        raise InputError(f"--intervals must lie in 1..{MAX_INTERVALS}, not {args.intervals}")
    if args.degree is not None and not 1 <= args.degree <= MAX_DEGREE:
        raise InputError(f"--degree must lie in 1..{MAX_DEGREE}, not {args.degree}")
    if args.refine_tol is not None and not 0.0 < args.refine_tol < 1.0:
        raise InputError(f"--refine-tol must lie between 0 and 1 (e.g. 1e-6), not {args.refine_tol}")
    if args.refine_tol is not None and args.warm_start:
        raise InputError("--refine-tol starts from the simulated guess: drop --warm-start or --refine-tol")
    if not 1 <= args.refine_max_degree <= MAX_DEGREE:
        raise InputError(f"--refine-max-degree must lie in 1..{MAX_DEGREE}, not {args.refine_max_degree}")
    if not 0 <= args.max_refinements <= MAX_DOUBLINGS:
        raise InputError(f"--max-refinements must lie in 0..{MAX_DOUBLINGS}, not {args.max_refinements}")
    if args.time_limit_s is not None and not 0 < args.time_limit_s <= MAX_TIME_LIMIT_S:
        raise InputError(f"--time-limit-s must be a number of seconds in (0, {MAX_TIME_LIMIT_S:g}], "
                         f"not {args.time_limit_s}")


def _when(t_s: float) -> str:
    """A time for the summary: days beyond two days, hours beyond two hours, else seconds."""
    if t_s >= 2 * SECONDS_PER_DAY:
        return f"{t_s / SECONDS_PER_DAY:.4g} d"
    return f"{t_s / 3600.0:.4g} h" if t_s >= 7200.0 else f"{t_s:.4g} s"


def objective_terms(problem: Problem) -> str:
    """The weighted terms the objective sums, e.g. ``1 x libration + 0.1 x reel_effort``."""
    ob = problem.objective
    names = ("libration", "spin_deviation", "station_keeping", "reel_effort", "final_time")
    terms = [f"{getattr(ob, name):g} x {name}" for name in names if getattr(ob, name)]
    return " + ".join(terms) if terms else "no terms: a feasibility problem"


def _verification_lines(ver: Verification, station_keeping: bool) -> list[str]:
    """Summary lines of the simulator replay: state agreement, tensions, reel limits, delta-v."""
    a, tm = ver.agreement, ver.tension_min
    ok = "pass" if ver.checks["state_agreement"] else "FAIL"
    lines = [f"  simulator replay: scaled state error {a.scaled_error:.3g} at rtol {ver.state_rtol:g} "
             f"[{ok} <= 1], max position error {a.position_error_m:.3g} m, drift {ver.max_drift:.1e}"]
    ok = "pass" if ver.checks["tension_floor"] and ver.checks["no_slack"] else "FAIL"
    slack = "" if ver.first_slack_time_s is None else f", slack at {_when(ver.first_slack_time_s)}"
    criterion = f">= {100.0 * (1.0 - TENSION_MARGIN):.1f} % of the floor"
    lines.append(f"  min tension {tm.tension_N:.4g} N on tether {tm.tether} at {_when(tm.time_s)} "
                 f"vs floor {ver.tension_floor_N:.4g} N [{ok}: {criterion}]{slack}")
    if ver.tension_ceiling_N is not None:
        ok = "pass" if ver.checks["tension_ceiling"] else "FAIL"
        tx = ver.tension_max
        lines.append(f"  max tension {tx.tension_N:.4g} N on tether {tx.tether} at {_when(tx.time_s)} "
                     f"vs ceiling {ver.tension_ceiling_N:.4g} N [{ok}]")
    ratios = (("max reel rate", ver.reel_limits["rate_max_ratio"]),
              ("max reel acceleration", ver.reel_limits["accel_max_ratio"]))
    limits = [f"{name} {value:.4g} x limit" for name, value in ratios if value is not None]
    if limits:
        over = any(value is not None and value > 1.0 + 1e-6 for _, value in ratios)
        lines.append("  " + ", ".join(limits) + (" (exceeded between collocation points)" if over else ""))
    if station_keeping:
        lines.append(f"  station-keeping delta-v {ver.delta_v_mps:.3g} m/s")
    return lines


def _report(problem: Problem, sol: Solution, ver: Verification | None, kkt: KKTReport | None,
            out: Path, note: str) -> list[str]:
    verified = is_verified(sol, ver, kkt)
    status = "failed" if sol.status == "optimal" and not verified else sol.status
    lines = [f"{problem.name}: {status} ({sol.solver_status}), objective {sol.objective:.9g} "
             f"({objective_terms(problem)}), "
             f"{sol.iterations} iterations, solve {sol.solve_time_s:.2f} s (build {sol.build_time_s:.2f} s)"]
    if sol.status != "optimal":
        lines.append(f"  {sol.message}")
    elif not verified:
        lines.append(f"  {unverified_message(ver, kkt)}")
    if kkt is not None:
        verdict = "pass" if kkt.passes(KKT_TOL) else "FAIL"
        primal = max(kkt.primal_g, kkt.primal_x)
        lines.append(f"  KKT (scaled): stationarity {kkt.stationarity:.1e}, primal {primal:.1e}, "
                     f"complementarity {kkt.complementarity:.1e}, signs {kkt.sign_violation:.1e} "
                     f"[{verdict} <= {KKT_TOL:g}]")
    if ver is not None:
        lines += _verification_lines(ver, sol.station_keeping)
    if note:
        lines.append(f"  {note}")
    if problem.solver.codegen and sol.derivatives not in (None, "compiled"):
        lines.append(f"  codegen not applied: this solve used {sol.derivatives} derivatives (compiled "
                     "derivatives exist for IPOPT only)")
    passes = sol.mesh_history or []
    if len(passes) > 1 or (passes and "max_error" in passes[0]):
        degrees = len({p["degree"] for p in passes}) > 1  # ph refinement: show intervals x degree
        steps = ", ".join(f"{p['intervals']}{'x' + str(p['degree']) if degrees else ''} "
                          f"({'verified' if p.get('verified') else p['status']})" for p in passes)
        lines.append(f"  meshes solved: {steps}")
    lines.append(f"  results: {out}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Solve, verify, export; see the module docstring for the exit codes."""
    start = time.perf_counter()
    age = startup_s()
    _check_mesh(args)
    problem = load_problem(args.problem, check_orbit=True)
    if args.robust:
        spec = load_robust(args.robust)
        check_robust(spec, problem.bounds.tension_min_N, args.robust)
        problem = dataclasses.replace(problem, robust=spec)
    robust = None
    if problem.robust is not None:
        # The Monte Carlo and scenario machinery, imported for robust plans only.
        from planner.surfaces.cli import solve_robust, solve_scenarios

        robust = solve_robust.prepare(args, problem)
    presolve_checks(problem)  # bad input is refused before --out is touched (infeasibility is reported)
    loaded = time.perf_counter()
    if args.codegen:
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, codegen=True))
    if problem.solver.codegen:
        from planner.transcription import codegen  # compiled derivatives: imported by the solves that ask

        if (why := codegen.cache_problem()) is not None:
            print(f"tetherplan: warning: code generation off: the cache {why} (TETHERPLAN_CACHE_DIR); "
                  "solving with uncompiled derivatives", file=sys.stderr)
            problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, codegen=False))
    out = Path(args.out) if args.out else default_out_dir(safe_name(problem.name))
    warm = _warm_start(args.warm_start, problem) if args.warm_start else None
    if args.time_limit_s is not None and (args.backend or problem.solver.backend) == "fatrop":
        raise InputError("the fatrop backend has no wall-clock limit: drop the time limit or use ipopt")
    created = not out.exists()
    output_set.probe(out)
    try:
        if robust is not None:
            with output_set.locked(out):
                timings = {"startup_s": age, "problem_load_s": loaded - start}
                if robust[0].method == "scenarios":
                    return solve_scenarios.run_scenarios(args, problem, out, start, timings, robust)
                return solve_robust.run_robust(args, problem, out, start, timings, robust)
        # The figure processes start before the lock is taken (they must not hold it) and import
        # matplotlib while this process builds and solves.
        with figure_process.started() as painter, output_set.locked(out):
            return _solve_and_write(args, problem, warm, out, start, age, loaded, painter)
    except InputError:
        if created:  # bad input found only by the solver: leave no empty folder behind
            with contextlib.suppress(OSError):
                out.rmdir()
        raise


def _solve_and_write(args: argparse.Namespace, problem: Problem, warm: Solution | None, out: Path,
                     start: float, age: float | None, loaded: float,
                     painter: figure_process.FigureProcess | None) -> int:
    progress = IterationProgress(sys.stderr, enabled=False if args.quiet else None, label=problem.name)
    stage = StageLines(sys.stderr, enabled=not args.quiet and not progress.enabled, label=problem.name)
    progress.show(f"{problem.name}: building the transcription and the solver ...")
    stage("building the transcription and the solver")

    def where() -> str:
        return (f"during the solve of {problem.name} at IPOPT iteration {max(progress.calls - 1, 0)}; "
                f"nothing written to {out}")

    def iteration(*values: float) -> None:
        # Once a signal has arrived (and a solver swallowed it), every later IPOPT run stops at once.
        signals.raise_if_interrupted()
        stage.iteration()
        progress(*values)  # type: ignore[arg-type]

    def after_solve() -> None:
        signals.raise_if_interrupted(where())
        stage.next_run()
        stage("verifying (KKT check, simulator replay)")

    def repairing(text: str) -> None:
        progress.show(text)
        stage(text)

    try:
        checked = solve_verified(problem, intervals=args.intervals, degree=args.degree, warm_start=warm,
                                 callback=iteration, time_limit_s=args.time_limit_s, backend=args.backend,
                                 max_refinements=args.max_refinements, on_refine=repairing,
                                 refine_tol=args.refine_tol, refine_max_degree=args.refine_max_degree,
                                 checkpoint=after_solve, templates=DerivativeCache())
    except signals.Interrupted as exc:
        raise signals.located(exc, exc.where or where()) from None
    finally:
        progress.finish()
    sol, verification, kkt, note = checked.solution, checked.verification, checked.kkt, checked.note
    signals.raise_if_interrupted(where())
    timings = {"startup_s": age, "problem_load_s": loaded - start, **(checked.timings or {})}
    stage(f"writing the results to {out}")
    with signals.deferred(f"after writing the results of {problem.name} to {out}"):
        write_results(out, problem, sol, verification, kkt, wall_time_s=time.perf_counter() - start,
                      warm_start=args.warm_start, timings=timings, started=start - (age or 0.0),
                      painter=painter)
    if args.json:  # the summary.json just written, on stdout
        print(json.dumps(load_summary(out), indent=2, allow_nan=False))
        return 0 if is_verified(sol, verification, kkt) else 1
    for line in _report(problem, sol, verification, kkt, out, note):
        print(line)
    data = load_summary(out)
    print(f"\n{problem.name} summary:\n{summary_table(data, out)}")
    if args.timings:
        print(f"\n{timings_table(data['timings'])}")
    return 0 if is_verified(sol, verification, kkt) else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``solve`` sub-command."""
    p = subparsers.add_parser("solve", help="solve a maneuver to a verified optimum and export it",
                              description=_HELP,
                              epilog="Every file written, column by column and key by key: docs/outputs.md; "
                                     "the checks and repairs: docs/model.md, sections 13 and 14.")
    p.add_argument("problem", metavar="NAME|FILE", help="named maneuver (tetherplan list) or a problem file")
    p.add_argument("--intervals", type=int, metavar="N", help="mesh intervals (default: the problem's)")
    p.add_argument("--degree", type=int, metavar="D", help="Radau degree (default: the problem's)")
    p.add_argument("--out", metavar="DIR", help="output folder (default tetherplan-out/NAME/)")
    p.add_argument("--warm-start", metavar="DIR", help="start from the solution.npz in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout instead of the report")
    p.add_argument("--time-limit-s", type=float, metavar="S",
                   help="wall-clock limit of the IPOPT runs, s, shared by the re-solves (default: none); "
                        "a stopped run is failed")
    p.add_argument("--max-refinements", type=int, default=MAX_REFINEMENTS, metavar="K",
                   help="when the simulator replay disagrees with a converged solve, or the solver does not "
                        "converge, solve again on twice the intervals, up to K times (default "
                        f"{MAX_REFINEMENTS}; 0 disables every re-solve, also the tension check points "
                        "and the second barrier strategy)")
    p.add_argument("--refine-tol", type=float, default=None, metavar="TOL",
                   help="adaptive mesh refinement first: raise the degree or split intervals until the "
                        "dynamics residual between collocation points is below TOL in the state scales "
                        "(e.g. 1e-6; default: off)")
    p.add_argument("--refine-max-degree", type=int, default=REFINE_MAX_DEGREE, metavar="D",
                   help=f"highest degree --refine-tol raises the mesh to (default {REFINE_MAX_DEGREE}; the "
                        "starting degree or less: split intervals only)")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="NLP solver (default: the problem's [solver] backend, ipopt unless set); fatrop "
                        "exploits the stage structure, has no wall-clock limit and shows no progress")
    p.add_argument("--codegen", action="store_true",
                   help="compile the per-interval derivative functions to C with the system compiler ($CC or "
                        "cc), cached in $TETHERPLAN_CACHE_DIR (default ~/.cache/tetherplan/codegen); the "
                        "first build of a layout compiles for ~10 s; IPOPT only (default: the problem's "
                        "[solver] codegen)")
    p.add_argument("--timings", action="store_true",
                   help="print the seconds of every stage (start-up, load, reference orbit, guess, build, "
                        "solve, checks, replay, repairs, export, figures); summary.json has them anyway")
    p.add_argument("--robust", metavar="FILE",
                   help="a robust plan: a TOML file with a [robust] table (replacing the problem's): "
                        "method backoff raises the tension floor until the Monte Carlo probability of slack "
                        "under its uncertainty file is small enough, method scenarios shares one reel plan "
                        "between K drawn or worst-case scenarios (docs/robust-plans.md); exit 1 when the "
                        "plan does not pass")
    p.add_argument("--executor", choices=("serial", "process", "dask"), default="process",
                   help="where a robust plan's Monte Carlo samples execute (default: a local process pool)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the Monte Carlo (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="address of a running Dask scheduler (--executor dask)")
    p.set_defaults(handler=run)
