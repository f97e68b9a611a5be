"""``tetherplan solve NAME --robust FILE`` with ``method = "scenarios"``: one reel plan for K scenarios.

Draws (or picks the worst corners of) the uncertainty file's masses, areas, reflectivities and
initial spin into K scenario problems (:func:`planner.problem.scenarios.scenario_problems`), solves
the scenario NLP (:func:`planner.solving.scenarios.solve_scenarios`), replays the shared plan in
every scenario, solves the nominal problem alone on the same mesh for the price, and flies the
plan's Monte Carlo under the uncertainty file as ``tetherplan montecarlo`` flies it (into
``OUT/robust/montecarlo/``). The results folder holds the nominal scenario's plan with
``summary.json``'s ``robust`` object (``docs/outputs.md``). Exit 0 when every scenario verified
and the Monte Carlo passed the bound, 1 otherwise (the folder still written, ``robust.robust``
false), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from planner.problem.scenarios import scenario_problems
from planner.problem.spec import Problem, RobustSpec
from planner.problem.uncertainty import UncertaintySpec
from planner.solving.scenarios import ScenarioResult, solve_scenarios
from planner.solving.solve import solve
from planner.studies.robust import Judgement, judge_records
from planner.surfaces import signals
from planner.surfaces.export import write_results
from planner.surfaces.montecarlo import run_montecarlo
from planner.surfaces.results_folder import load_summary
from planner.surfaces.robust import STEPS_FOLDER, plan_study, scenarios_record

MONTECARLO_FOLDER = f"{STEPS_FOLDER}/montecarlo"
"""Where the scenario plan's Monte Carlo is written, inside the results folder."""


def run_scenarios(args: argparse.Namespace, problem: Problem, out: Path, start: float,
                  timings: dict[str, Any], prepared: tuple[RobustSpec, UncertaintySpec, int]) -> int:
    """Solve, judge, report and write; see the module docstring for the exit codes."""
    spec, uncertainty, samples = prepared
    report = sys.stderr if args.json else sys.stdout  # stdout is the summary with --json
    scenarios = scenario_problems(problem, uncertainty, spec.scenarios, spec.selection, spec.seed)
    print(f"{problem.name}: robust plan for {len(scenarios)} scenarios ({spec.selection}) of "
          f"{spec.uncertainty}, judged by {samples} Monte Carlo samples in the {uncertainty.model.name} "
          f"model, criterion {spec.criterion}, probability <= {spec.max_slack_probability:g} (upper end of "
          "the 95 % interval)",
          file=report, flush=True)
    try:
        result = solve_scenarios(problem, scenarios, intervals=args.intervals, degree=args.degree,
                                 deadline_s=args.time_limit_s)
        signals.raise_if_interrupted()
        print(_solve_line(result), file=report, flush=True)
        mesh = result.solution.breaks_hill.size - 1
        nominal = solve(problem, intervals=mesh, degree=result.solution.degree)  # the price: alone, same mesh
        signals.raise_if_interrupted()
        judgement = None
        if result.verified:
            study = plan_study(problem, result.scenarios[0], uncertainty)
            _, records, _ = run_montecarlo(study, out / MONTECARLO_FOLDER, samples, executor=args.executor,
                                           workers=args.workers, scheduler=args.scheduler,
                                           progress=False if args.quiet else None)
            floor = problem.bounds.tension_min_N
            judgement = judge_records(records, floor, floor, spec.criterion)
            print(_judgement_line(judgement, spec.max_slack_probability), file=report, flush=True)
    except KeyboardInterrupt as exc:
        where = f"during the scenario plan of {problem.name}; no plan written to {out}"
        raise signals.located(exc, where) from None
    record = scenarios_record(spec, uncertainty, samples, problem, scenarios, result, nominal, judgement,
                              MONTECARLO_FOLDER if judgement is not None else None)
    checked = result.scenarios[0]
    with signals.deferred(f"after writing the scenario plan of {problem.name} to {out}"):
        write_results(out, problem, checked.solution, checked.verification, checked.kkt,
                      wall_time_s=time.perf_counter() - start, timings={**timings, **_timings(result)},
                      robust=record)
    if args.json:
        print(json.dumps(load_summary(out), indent=2, allow_nan=False))
    elif record["robust"]:
        price = record["price"]
        print(f"{problem.name}: robust plan for {len(scenarios)} scenarios, objective "
              f"{record['chosen_objective']:.9g} (mean over the scenarios {result.objective:.9g}), price "
              f"{'n/a' if price is None else f'{100.0 * price:.3g} %'} -> {out}")
    else:
        why = result.message if not result.verified else "its Monte Carlo does not pass the bound"
        print(f"{problem.name}: the scenario plan is not robust ({why}); written, flagged robust = false "
              f"-> {out}")
    return 0 if record["robust"] else 1


def _solve_line(result: ScenarioResult) -> str:
    verified = sum(c.verified for c in result.scenarios)
    return (f"  scenario NLP: {result.status}, {result.iterations} iterations, mean objective "
            f"{result.objective:.9g}, {verified} of {len(result.scenarios)} scenarios verified by replay "
            f"(build {_seconds(result, 'build_s'):.1f} s, solve {_seconds(result, 'solve_s'):.1f} s)")


def _seconds(result: ScenarioResult, key: str) -> float:
    value = result.timings[key]
    return float(sum(value)) if isinstance(value, list) else float(value)  # type: ignore[arg-type]


def _judgement_line(j: Judgement, bound: float) -> str:
    lo, hi = j.interval
    verdict = "pass" if j.passes(bound) else "fail"
    return (f"  Monte Carlo: {j.count} of {j.samples} samples fail ({j.criterion}), 95 % interval "
            f"[{lo:.4f}, {hi:.4f}]  [{verdict}]")


def _timings(result: ScenarioResult) -> dict[str, Any]:
    t = result.timings
    return {"build_s": t["build_s"], "guess_s": t["guess_s"], "solve_s": t["solve_s"], "kkt_s": t["kkt_s"],
            "verification_s": _seconds(result, "verification_s")}
