"""Robust plans in a results folder: the backoff search's Monte Carlo judge and ``summary.json``'s ``robust``.

:func:`montecarlo_judge` flies each verified plan of :func:`planner.studies.robust.backoff` under the
uncertainty file as ``tetherplan montecarlo`` flies it (the same study, the same sweep executors),
into ``OUT/robust/step-NN/`` (``samples/``, ``samples.csv``, ``montecarlo.json``), and counts the
samples by :func:`~planner.studies.robust.judge_records`. :func:`robust_record` is the ``robust``
object of the written plan's ``summary.json`` (every key: ``docs/outputs.md``).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

from planner.problem.files import shown_source
from planner.problem.spec import Problem, RobustSpec
from planner.problem.uncertainty import SHIPPED_UNCERTAINTY, UncertaintySpec
from planner.solving.scenarios import ScenarioResult
from planner.solving.solution import Solution
from planner.solving.verified_solve import Checked
from planner.studies.montecarlo import MonteCarloStudy
from planner.studies.robust import Backoff, Judge, Judgement, judge_records
from planner.surfaces.export_json import summary, to_json
from planner.surfaces.montecarlo import run_montecarlo

STEPS_FOLDER = "robust"
"""Sub-folder of the results folder holding each step's Monte Carlo."""


def step_folder(out: Path, index: int) -> Path:
    """Where step ``index``'s Monte Carlo is written."""
    return out / STEPS_FOLDER / f"step-{index:02d}"


def plan_study(problem: Problem, checked: Checked, uncertainty: UncertaintySpec) -> MonteCarloStudy:
    """The Monte Carlo study of a verified plan, as ``tetherplan montecarlo`` builds it from the folder."""
    with tempfile.TemporaryDirectory() as tmp:
        npz = checked.solution.save(Path(tmp) / "solution.npz").read_bytes()
    data = json.loads(to_json(summary(problem, checked.solution, checked.verification, checked.kkt,
                                      wall_time_s=0.0)))
    return MonteCarloStudy(uncertainty, npz, json.dumps(data, sort_keys=True), problem.name)


def montecarlo_judge(out: Path, uncertainty: UncertaintySpec, samples: int, criterion: str,
                     problem_floor_N: float, executor: str = "process", workers: int | None = None,
                     scheduler: str | None = None, progress: bool | None = None) -> Judge:
    """A judge for :func:`~planner.studies.robust.backoff` that runs each step's Monte Carlo into ``out``."""

    def judge(index: int, problem: Problem, checked: Checked) -> Judgement:
        study = plan_study(problem, checked, uncertainty)
        _, records, _ = run_montecarlo(study, step_folder(out, index), samples, executor=executor,
                                       workers=workers, scheduler=scheduler, progress=progress)
        return judge_records(records, problem.bounds.tension_min_N, problem_floor_N, criterion)

    return judge


def _shown_uncertainty(spec: RobustSpec) -> str:
    """The uncertainty file as a results folder records it: a shipped name, or the file's shown path."""
    return spec.uncertainty if spec.uncertainty in SHIPPED_UNCERTAINTY else shown_source(spec.uncertainty)


def robust_record(spec: RobustSpec, uncertainty: UncertaintySpec, samples: int, problem_floor_N: float,
                  search: Backoff, out: Path) -> dict[str, Any]:
    """``summary.json``'s ``robust``: the settings, every step, the chosen floor and the price."""
    plan = search.plan
    nominal = search.steps[0].objective if search.steps[0].verified else None
    steps = []
    for step in search.steps:
        record = step.as_dict()
        record["folder"] = (str(step_folder(out, step.index).relative_to(out)) if step.judgement is not None
                            else None)
        steps.append(record)
    chosen = search.steps[plan] if plan is not None else None
    return {"method": spec.method, "criterion": spec.criterion,
            "uncertainty": _shown_uncertainty(spec), "uncertainty_model": uncertainty.model.name,
            "seed": uncertainty.seed,
            "samples": samples, "max_probability": spec.max_slack_probability,
            "floor_factor": spec.floor_factor, "max_steps": spec.max_steps, "floor_max_N": spec.floor_max_N,
            "problem_floor_N": problem_floor_N, "robust": search.robust, "stop": search.stop,
            "chosen_step": plan, "chosen_floor_N": None if chosen is None else chosen.floor_N,
            "nominal_objective": nominal, "chosen_objective": None if chosen is None else chosen.objective,
            "price": search.price, "steps": steps}


def step_line(step: Any, max_probability: float) -> str:
    """One line of the report per step."""
    head = f"  step {step.index} ({step.phase}): floor {step.floor_N:.4g} N, {step.status}"
    if not step.verified:
        return f"{head}{'' if step.objective is None else f', objective {step.objective:.6g}'}, not judged"
    j = step.judgement
    text = f"{head}, objective {step.objective:.6g}, least tension {step.least_tension_N:.4g} N"
    if j is None:
        return text
    lo, hi = j.interval
    what = "slack" if j.criterion == "slack" else "below the floor"
    verdict = "pass" if step.passed else "FAIL"
    return (f"{text}; {j.count} of {j.samples} {what} (95 % [{lo:.3g}, {hi:.3g}]) "
            f"[{verdict}: <= {max_probability:g}], {step.wall_time_s:.1f} s")


def scenarios_record(spec: RobustSpec, uncertainty: UncertaintySpec, samples: int, problem: Problem,
                     scenarios: list[Problem], result: ScenarioResult, nominal: Solution,
                     judgement: Judgement | None, folder: str | None) -> dict[str, Any]:
    """``summary.json``'s ``robust`` for a scenario plan: the settings, every scenario, the Monte Carlo and
    the price against the nominal problem solved alone on the same mesh (``docs/outputs.md``)."""
    floor = problem.bounds.tension_min_N
    passed = judgement is not None and judgement.passes(spec.max_slack_probability)
    alone = nominal.objective if nominal.status == "optimal" else None
    chosen = result.objectives[0]
    rows = []
    for k, (p, c) in enumerate(zip(scenarios, result.scenarios, strict=True)):
        ver = c.verification
        shown = shown_source(problem.source) + p.source[len(problem.source):]  # the scenario's label kept
        rows.append({"scenario": k, "source": shown, "masses_kg": list(p.formation.masses_kg),
                     "spin_rate_radps": p.formation.spin_rate_radps,
                     "area_m2": list(p.model.area_m2) if p.model.srp else None,
                     "reflectivity": list(p.model.reflectivity) if p.model.srp else None,
                     "objective": result.objectives[k], "verified": c.verified,
                     "failed_checks": [] if ver is None else [n for n, ok in ver.checks.items() if not ok],
                     "least_tension_N": None if ver is None else ver.tension_min.tension_N})
    timings = result.timings
    return {"method": spec.method, "criterion": spec.criterion,
            "uncertainty": _shown_uncertainty(spec), "uncertainty_model": uncertainty.model.name,
            "seed": uncertainty.seed, "samples": samples, "max_probability": spec.max_slack_probability,
            "problem_floor_N": floor, "robust": bool(result.verified and passed),
            "scenarios": len(scenarios), "selection": spec.selection,
            "scenario_seed": None if spec.selection == "worst" else
            (uncertainty.seed if spec.seed is None else spec.seed),
            "status": result.status, "iterations": result.iterations, "verified": result.verified,
            "message": result.message, "mean_objective": result.objective,
            "nominal_objective": alone, "chosen_objective": chosen,
            "price": None if alone is None or alone == 0.0 else chosen / alone - 1.0,
            "build_s": timings["build_s"], "solve_s": timings["solve_s"],
            "single_solve_s": nominal.solve_time_s, "scenario_list": rows,
            "folder": folder, "montecarlo": None if judgement is None else judgement.as_dict()}
