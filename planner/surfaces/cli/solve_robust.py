"""``tetherplan solve NAME --robust FILE`` (or a problem with ``[robust]``): a robust plan by floor backoff.

(``method = "scenarios"`` is :mod:`planner.surfaces.cli.solve_scenarios`; :func:`prepare` checks both.)

Runs :func:`planner.studies.robust.backoff` with a verified solve per floor and each plan's Monte
Carlo (:func:`planner.surfaces.robust.montecarlo_judge`, on ``--executor``/``--workers``/``--scheduler``
as ``tetherplan montecarlo``), prints one line per step and writes the usual results folder for the
chosen plan (or, when none passed, the highest feasible plan) with ``summary.json``'s ``robust``
object. Exit 0 when a plan passed, 1 when none did (the folder still written, ``robust.robust`` false),
2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from planner.errors import InputError
from planner.problem.scenarios import scenario_problems
from planner.problem.spec import Problem, RobustSpec
from planner.problem.uncertainty import UncertaintySpec, load_uncertainty
from planner.solving.verified_solve import solve_verified
from planner.studies.robust import Step, backoff, least_samples
from planner.surfaces import signals
from planner.surfaces.export import write_results
from planner.surfaces.results_folder import load_summary
from planner.surfaces.robust import montecarlo_judge, robust_record, step_line
from planner.surfaces.sweep_executors import check_options

STOPS = {"infeasible": "a raised floor made the NLP infeasible (or its plan failed verification)",
         "floor_max": "floor_max_N was reached", "max_steps": "max_steps were used"}


def prepare(args: argparse.Namespace, problem: Problem) -> tuple[RobustSpec, UncertaintySpec, int]:
    """The robust settings, their uncertainty file and the samples per step; bad input raises first."""
    spec = problem.robust
    assert spec is not None
    if spec.method == "scenarios" and (args.backend or problem.solver.backend) != "ipopt":
        raise InputError('a scenario plan is solved with IPOPT: drop --backend fatrop (or [solver] backend)')
    if args.warm_start:
        raise InputError("--warm-start does not apply to a robust plan (every plan is solved afresh)")
    check_options(args.executor, args.workers, args.scheduler)
    uncertainty = load_uncertainty(spec.uncertainty, len(problem.formation.masses_kg))
    if spec.method == "scenarios":  # refused here, before the output folder is touched
        scenario_problems(problem, uncertainty, spec.scenarios, spec.selection, spec.seed)
    return spec, uncertainty, spec.samples or uncertainty.samples


def run_robust(args: argparse.Namespace, problem: Problem, out: Path, start: float,
               timings: dict[str, Any], prepared: tuple[RobustSpec, UncertaintySpec, int]) -> int:
    """Search, report and write; see the module docstring for the exit codes."""
    spec, uncertainty, samples = prepared
    floor0 = problem.bounds.tension_min_N
    report = sys.stderr if args.json else sys.stdout  # stdout is the summary with --json
    print(f"{problem.name}: robust plan by floor backoff under {spec.uncertainty} ({uncertainty.model.name} "
          f"model), criterion {spec.criterion}, {samples} samples per step, probability <= "
          f"{spec.max_slack_probability:g} (upper end of the 95 % interval)", file=report)
    if samples < least_samples(spec.max_slack_probability):
        print(f"  warning: {samples} samples cannot show <= {spec.max_slack_probability:g} even with "
              f"no failing sample (needs at least {least_samples(spec.max_slack_probability)})", file=report)
    judge = montecarlo_judge(out, uncertainty, samples, spec.criterion, floor0, executor=args.executor,
                             workers=args.workers, scheduler=args.scheduler,
                             progress=False if args.quiet else None)
    current = {"step": 0}

    def on_step(step: Step) -> None:
        current["step"] = step.index + 1
        print(step_line(step, spec.max_slack_probability), file=report, flush=True)

    def checkpoint() -> None:
        signals.raise_if_interrupted()

    def iteration(*_: float) -> None:
        signals.raise_if_interrupted()

    try:
        search, plans = backoff(problem, spec, judge, solve_verified, on_step=on_step,
                                intervals=args.intervals, degree=args.degree, callback=iteration,
                                time_limit_s=args.time_limit_s,
                                backend=args.backend, max_refinements=args.max_refinements,
                                refine_tol=args.refine_tol, refine_max_degree=args.refine_max_degree,
                                checkpoint=checkpoint)
    except KeyboardInterrupt as exc:
        raise signals.located(exc, f"during step {current['step']} of the robust search of {problem.name}; "
                                   f"no plan written to {out}") from None
    index = search.plan if search.plan is not None else min(plans)
    plan_problem, checked = plans[index]
    record = robust_record(spec, uncertainty, samples, floor0, search, out)
    with signals.deferred(f"after writing the robust plan of {problem.name} to {out}"):
        write_results(out, plan_problem, checked.solution, checked.verification, checked.kkt,
                      wall_time_s=time.perf_counter() - start, timings={**timings, **(checked.timings or {})},
                      robust=record)
    if args.json:  # the summary.json just written, on stdout
        print(json.dumps(load_summary(out), indent=2, allow_nan=False))
        return 0 if search.robust else 1
    if search.robust:
        step = search.steps[index]
        price = record["price"]
        print(f"{problem.name}: robust plan at floor {step.floor_N:.4g} N (step {index}, "
              f"{step.floor_N / floor0:.4g} x the problem's), objective {step.objective:.9g}, price "
              f"{'n/a' if price is None else f'{100.0 * price:.3g} %'} -> {out}")
        return 0
    why = STOPS.get(search.stop, search.stop)
    if search.plan is None:
        print(f"{problem.name}: no verified plan at the problem's floor; not robust ({why}) -> {out}")
    else:
        step = search.steps[index]
        print(f"{problem.name}: could not be made robust ({why}); the highest feasible plan (floor "
              f"{step.floor_N:.4g} N, step {index}) is written, flagged robust = false -> {out}")
    return 1
