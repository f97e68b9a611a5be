"""Robust plans on the shipped problems: the nominal plan against the backoff plan and the scenario plan.

Usage::

    python benchmarks/robustness_under_uncertainty.py --work DIR [--cases NAME ...] [--workers N]
    python benchmarks/robustness_under_uncertainty.py --work DIR --write [--goal MCDIR]
        [--scenario-goal MCDIR]

The first form runs ``tetherplan solve PROBLEM --robust FILE --out DIR/CASE`` for each case of
:data:`CASES` (a case already in ``DIR`` with a ``robust`` summary is kept). Step 0 of every search is
the nominal plan at the problem's own floor, so its Monte Carlo is the nominal plan's; the chosen step
is the backoff plan's. ``--write`` turns the folders into ``results/robustness-under-uncertainty.md``
and the ``.json`` beside it; ``--goal MCDIR`` adds a ``tetherplan montecarlo`` folder of the
deploy-robust-spin plan flown with more samples (the 1 % goal), ``--scenario-goal MCDIR`` one of its
committed scenario plan (``results/deploy-robust-spin-scenarios``). The cases of :data:`SCENARIO_CASES` are
``tetherplan solve PROBLEM --robust FILE --intervals N`` with ``method = "scenarios"``.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from planner.studies.montecarlo import wilson_interval

ROOT = Path(__file__).resolve().parents[1]

RESULTS = ROOT / "results" / "robustness-under-uncertainty"

CASES: dict[str, dict[str, Any]] = {
    "deploy-planning": {"problem": "deploy", "uncertainty": "planning", "criterion": "slack", "samples": 100,
                        "max_slack_probability": 0.05, "max_steps": 6},
    "deploy-srp": {"problem": "deploy", "uncertainty": "srp", "criterion": "slack", "samples": 10,
                   "max_slack_probability": 0.3, "max_steps": 8, "floor_factor": 4.0},
    "bench-planar-deploy-planning": {"problem": "bench-planar-deploy", "uncertainty": "planning",
                                     "criterion": "floor", "samples": 8, "max_slack_probability": 0.35,
                                     "max_steps": 4},
    "deploy-robust-spin-fast-spin": {"problem": "deploy-robust-spin", "uncertainty": "fast-spin",
                                     "criterion": "slack", "samples": 40, "max_slack_probability": 0.1,
                                     "max_steps": 4},
}
"""Each case: the problem and its ``[robust]`` settings. The sample counts are what the machine affords
(a deploy sample takes about 1.3 s in the planning model, deploy-robust-spin about 6 s in ``full``,
bench-planar-deploy about 2 s); each bound is above the zero-failure Wilson end ``z^2 / (n + z^2)``
of its count, so a plan with no failing sample passes."""


NOTES = {
    "deploy-planning": ("In the planning model deploy keeps about 7 times its floor in every sample: the "
                        "nominal plan passes at step 0 and robustness costs nothing."),
    "deploy-srp": ("Under solar pressure with the 1 % area spread every sample collapses at every floor "
                   "tried: the differential pressure on the areas (about 6e-10 m/s^2, some 30 times the "
                   "tension per unit mass) is not a fraction of the tensions, so a higher floor does not "
                   "lift the least tension (the column is in multiples of the problem's own floor) while "
                   "the objective grows, until the NLP at 64 times the floor fails and the search stops: "
                   "the plan cannot be made robust by its floor."),
    "bench-planar-deploy-planning": ("The samples dip to 0.35-0.74 times the floor without going slack: "
                                     "with the floor itself as the requirement the nominal plan fails, 2 "
                                     "times the floor passes and the bisection brings the price down to "
                                     "the value above."),
}
"""What each case shows (the numbers are in its table)."""

SCENARIO_CASES: dict[str, dict[str, Any]] = {
    "deploy-scenarios": {"problem": "deploy", "uncertainty": "planning", "criterion": "slack", "samples": 100,
                         "max_slack_probability": 0.05, "scenarios": 8, "intervals": 60},
    "bench-planar-deploy-scenarios": {"problem": "bench-planar-deploy", "uncertainty": "planning",
                                      "criterion": "floor", "samples": 40, "max_slack_probability": 0.1,
                                      "scenarios": 8, "intervals": 80},
    "deploy-robust-spin-scenarios": {"problem": "deploy-robust-spin", "uncertainty": "fast-spin",
                                     "criterion": "slack", "samples": 100, "max_slack_probability": 0.05,
                                     "scenarios": 8, "intervals": 30},
}
"""Scenario plans: K = 8 drawn scenarios on the mesh where the problem's own plan verifies (deploy 60,
bench-planar-deploy 80, deploy-robust-spin 30 intervals; the scenario solve does not repair)."""


def robust_toml(case: dict[str, Any]) -> str:
    """The robust file of a case."""
    method = "scenarios" if "scenarios" in case else "backoff"
    lines = ["[robust]", f'method = "{method}"']
    for key in ("uncertainty", "criterion", "samples", "max_slack_probability", "max_steps", "floor_factor",
                "scenarios"):
        if key in case:
            value = case[key]
            lines.append(f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {value!r}")
    return "\n".join(lines) + "\n"


def run_case(name: str, work: Path, workers: int | None) -> None:
    """Solve one case into ``work/name`` (kept when already there)."""
    from planner.surfaces.cli.main import main

    out = work / name
    summary = out / "summary.json"
    if summary.is_file() and json.loads(summary.read_text()).get("robust"):
        print(f"{name}: kept {out}")
        return
    case = {**CASES, **SCENARIO_CASES}[name]
    work.mkdir(parents=True, exist_ok=True)
    robust = work / f"{name}.toml"
    robust.write_text(robust_toml(case))
    argv = ["solve", case["problem"], "--robust", str(robust), "--out", str(out), "--quiet"]
    if "intervals" in case:
        argv += ["--intervals", str(case["intervals"])]
    if workers is not None:
        argv += ["--workers", str(workers)]
    began = time.perf_counter()
    code = main(argv)
    print(f"{name}: exit {code} in {time.perf_counter() - began:.0f} s")


def _interval(mc: dict[str, Any] | None, which: str) -> str:
    if mc is None:
        return "not judged"
    count = mc[f"{which}_samples"]
    lo, hi = mc[f"{which}_wilson95"]
    return f"{count}/{mc['samples']} [{lo:.3g}, {hi:.3g}]"


def _row(label: str, case: dict[str, Any], rob: dict[str, Any], step: dict[str, Any] | None) -> str:
    if step is None:
        return f"| {label} | {case['problem']} | {case['uncertainty']} | none | | | | | | |"
    mc = step["montecarlo"]
    floor0 = rob["problem_floor_N"]
    least = "" if mc is None or mc["least_tension_N"] is None else f"{mc['least_tension_N'] / floor0:.3g}"
    ratio = step["objective"] / rob["nominal_objective"] - 1.0
    price = "0" if step["step"] == 0 else f"{100.0 * ratio:.3g} %"
    return (f"| {label} | {case['problem']} | {case['uncertainty']} ({rob['criterion']}) | "
            f"{step['objective']:.6g} | {step['floor_N']:.4g} ({step['floor_N'] / floor0:.3g}x) | "
            f"{step['least_tension_N'] / floor0:.3g} | {least} | {_interval(mc, 'slack')} | "
            f"{_interval(mc, 'below_floor')} | {price} |")


def _number(value: float | None) -> str:
    return "" if value is None else f"{value:.6g}"


def _steps_table(rob: dict[str, Any]) -> list[str]:
    floor0 = rob["problem_floor_N"]
    lines = ["| step | phase | floor (x own) | status | objective | least MC tension (x own floor) | "
             "failing | 95 % interval | pass | wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for s in rob["steps"]:
        mc = s["montecarlo"]
        if mc is None:
            lines.append(f"| {s['step']} | {s['phase']} | {s['floor_N'] / floor0:.4g} | {s['status']} | "
                         f"{_number(s['objective'])} | | | | no | "
                         f"{s['wall_time_s']:.0f} |")
            continue
        lo, hi = mc["wilson95"]
        least = "failed" if mc["least_tension_N"] is None else f"{mc['least_tension_N'] / floor0:.3g}"
        lines.append(f"| {s['step']} | {s['phase']} | {s['floor_N'] / floor0:.4g} | {s['status']} | "
                     f"{s['objective']:.6g} | {least} | {mc['criterion_samples']}/{mc['samples']} | "
                     f"[{lo:.3g}, {hi:.3g}] | {'yes' if s['passed'] else 'no'} | {s['wall_time_s']:.0f} |")
    return lines


STEP_LINE = re.compile(r"^  step (\d+) \((\w+)\): floor (\S+) N, (\w+), objective (\S+), "
                       r"least tension (\S+) N; "
                       r".*\[(pass|FAIL)[^\]]*\], (\S+) s$")
"""A step line of ``tetherplan solve --robust``'s report."""


def unfinished(work: Path, name: str) -> dict[str, Any] | None:
    """A search stopped before it wrote its summary: its finished steps, from the step lines of its report
    (``work/name.log``) and the Monte Carlo records of each step folder (counted by ``judge_records``)."""
    from planner.studies.robust import judge_records

    log = work / f"{name}.log"
    if not log.is_file():
        return None
    case = CASES[name]
    steps: list[dict[str, Any]] = []
    floor0 = None
    for line in log.read_text().splitlines():
        m = STEP_LINE.match(line)
        if m is None:
            continue
        k, phase, floor, status, objective, least, verdict, wall = m.groups()
        folder = work / name / "robust" / f"step-{int(k):02d}"
        records = [json.loads(p.read_text()) for p in sorted((folder / "samples").glob("sample-*.json"))]
        floor0 = float(floor) if floor0 is None else floor0
        judged = judge_records(records, float(floor), floor0, case["criterion"])
        steps.append({"step": int(k), "phase": phase, "floor_N": float(floor), "status": status,
                      "verified": True, "objective": float(objective), "least_tension_N": float(least),
                      "passed": verdict == "pass", "wall_time_s": float(wall), "montecarlo": judged.as_dict(),
                      "folder": f"robust/step-{int(k):02d}"})
    if not steps:
        return None
    uncertainty = json.loads((work / name / "robust" / "step-00" / "montecarlo.json").read_text())
    return {"method": "backoff", "criterion": case["criterion"], "uncertainty": case["uncertainty"],
            "uncertainty_model": uncertainty["model"]["name"], "seed": uncertainty["seed"],
            "samples": case["samples"], "max_probability": case["max_slack_probability"],
            "floor_factor": case.get("floor_factor", 2.0), "max_steps": case["max_steps"],
            "problem_floor_N": floor0, "robust": False, "stop": "unfinished (stopped by the time available)",
            "chosen_step": None, "chosen_floor_N": None, "nominal_objective": steps[0]["objective"],
            "chosen_objective": None, "price": None, "steps": steps}


def _goal_record(mc_dir: Path, plan: Path) -> dict[str, Any]:
    """A ``tetherplan montecarlo`` folder of the committed plan ``plan``: its verdict and margins."""
    mc = json.loads((mc_dir / "montecarlo.json").read_text())
    committed = json.loads((plan / "summary.json").read_text())
    out = {key: mc[key] for key in ("plan", "uncertainty", "seed", "samples", "slack_samples",
                                    "failed_samples", "slack_probability",
                                    "slack_probability_wilson95", "tension_floor_N")}
    out["uncertainty"] = "fast-spin"
    out["min_tension_over_floor"] = mc["quantiles"]["min_tension_over_floor"]
    out["plan_objective"] = committed["objective"]
    out["plan_least_tension_N"] = committed["simulation"]["tension_min_N"]
    with (mc_dir / "samples.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    ratios = [float(r["min_tension_over_floor"]) for r in rows]
    below = mc["failed_samples"] + sum(x < 1.0 for x in ratios)
    out["least_over_floor"] = min(ratios) if ratios else None
    out["below_floor_samples"] = below
    out["below_floor_wilson95"] = list(wilson_interval(below, mc["samples"]))
    return out


def collect(work: Path, goal: Path | None, scenario_goal: Path | None = None) -> dict[str, Any]:
    """The record of every case (its ``robust`` object) and of the goal runs."""
    out: dict[str, Any] = {"cases": {}}
    for name, case in CASES.items():
        path = work / name / "summary.json"
        if not path.is_file():
            partial = unfinished(work, name)
            if partial is not None:
                out["cases"][name] = {"case": case, "robust": partial, "objective": None,
                                      "tension_min_N": None}
            continue
        data = json.loads(path.read_text())
        out["cases"][name] = {"case": case, "robust": data["robust"], "objective": data["objective"],
                              "tension_min_N": data["tension_min_N"]}
    out["scenarios"] = {}
    for name, case in SCENARIO_CASES.items():
        path = work / name / "summary.json"
        if path.is_file():
            data = json.loads(path.read_text())
            out["scenarios"][name] = {"case": case, "robust": data["robust"], "objective": data["objective"]}
    if goal is not None:
        out["goal"] = _goal_record(goal, ROOT / "results" / "deploy-robust-spin")
    if scenario_goal is not None:
        plan = ROOT / "results" / "deploy-robust-spin-scenarios"
        out["scenario_goal"] = _goal_record(scenario_goal, plan)
        robust = json.loads((plan / "summary.json").read_text())["robust"]
        out["scenario_goal"].update({key: robust[key] for key in ("scenarios", "price", "mean_objective",
                                                                  "nominal_objective")})
    return out


def markdown(record: dict[str, Any]) -> str:
    """``results/robustness-under-uncertainty.md``."""
    lines = ["# Robust plans under uncertainty", "",
             "Made by `python benchmarks/robustness_under_uncertainty.py --work DIR` and `--write`. "
              "Each case is "
             "`tetherplan solve PROBLEM --robust FILE` with `method = \"backoff\"` (`docs/robust-plans.md`): "
             "step 0 is the nominal plan at the problem's own floor, judged by its Monte Carlo under the "
             "uncertainty file; the floor is raised (bracketing by `floor_factor`, then "
              "bisection in log floor) "
             "until a plan passes. Tensions are given in multiples of the problem's own floor. "
             "`slack` counts samples with a tension <= 0, `below floor` samples whose least tension fell "
             "below the problem's floor (a failed simulation counts in both); "
              "each count with its 95 % Wilson "
             "interval. Wall times are on a 2-core machine shared with other jobs (load averages of 10 "
             "to 16 during these runs): they say what the runs cost here, not what the samples cost.", "",
             "| plan | problem | uncertainty (criterion) | objective | floor N (x own) "
             "| least replay tension "
             "| least MC tension | slack | below floor | price |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, item in record["cases"].items():
        rob, case = item["robust"], item["case"]
        steps = rob["steps"]
        lines.append(_row("nominal", case, rob, steps[0]))
        chosen = rob["chosen_step"]
        if chosen is None:  # an unfinished search: its highest verified floor
            verified = [s for s in steps if s["verified"]]
            chosen = max(verified, key=lambda s: s["floor_N"])["step"] if verified else None
        label = "backoff" if rob["robust"] else "backoff, not robust: highest feasible floor"
        lines.append(_row(label, case, rob, steps[chosen] if chosen is not None else None))
        del name
    goal = record.get("goal")
    if goal is not None:
        lo, hi = goal["slack_probability_wilson95"]
        blo, bhi = goal["below_floor_wilson95"]
        n = goal["samples"]
        least = "" if goal["least_over_floor"] is None else f"{goal['least_over_floor']:.3g}"
        label = "nominal = backoff (step 0 passes)" if hi <= 0.01 else "nominal (step 0)"
        lines.append(f"| {label} | deploy-robust-spin | fast-spin (slack) | "
                     f"{goal['plan_objective']:.6g} | {goal['tension_floor_N']:.4g} (1x) | "
                     f"{goal['plan_least_tension_N'] / goal['tension_floor_N']:.3g} | {least} | "
                     f"{goal['slack_samples']}/{n} [{lo:.3g}, {hi:.3g}] | "
                     f"{goal['below_floor_samples']}/{n} [{blo:.3g}, {bhi:.3g}] | 0 |")
    for name, item in record["cases"].items():
        rob, case = item["robust"], item["case"]
        total = sum(s["wall_time_s"] for s in rob["steps"])
        lines += ["", f"## {name}", "",
                  f"`{case['problem']}` under `{case['uncertainty']}` "
                  f"(truth model `{rob['uncertainty_model']}`), "
                  f"criterion `{rob['criterion']}`, {rob['samples']} samples per step (seed {rob['seed']}), "
                  f"pass at an upper end <= {rob['max_probability']:g}, "
                  f"floor factor {rob['floor_factor']:g}, "
                  f"at most {rob['max_steps']} raised floors. Stop: `{rob['stop']}`; "
                  f"{len(rob['steps'])} steps in {total:.0f} s of wall time.", "", *_steps_table(rob)]
        if name in NOTES:
            lines += ["", NOTES[name]]
    if goal is not None:
        lo, hi = goal["slack_probability_wilson95"]
        q = goal["min_tension_over_floor"]
        n = goal["samples"]
        verdict = ("would pass the 1 % bound: the backoff plan is the nominal plan, price 0" if hi <= 0.01
                   else "would not show the 1 % bound at this sample count")
        wall = "" if goal.get("wall_min") is None else f" ({goal['wall_min']:.0f} minutes of wall time)"
        lines += ["", "## The 1 % goal: deploy-robust-spin under fast-spin", "",
                  "The backoff search's step 0 is the problem solved at its own floor: the committed plan "
                  f"`results/deploy-robust-spin/` (objective {goal['plan_objective']:.9g}). "
                  f"Its Monte Carlo (on a copy "
                  f"of the folder), "
                  f"`tetherplan montecarlo results/deploy-robust-spin --uncertainty fast-spin --samples {n} "
                  f"--workers 2`{wall}: **{goal['slack_samples']} of {n} samples slack, 95 % Wilson "
                  f"interval [{lo:.4f}, {hi:.4f}]** ({goal['failed_samples']} failed; below the floor: "
                  f"{goal['below_floor_samples']}), least tension {q['q01']:.3f} / {q['q50']:.3f} / "
                  f"{q['q99']:.3f} times the floor (1 / 50 / 99 %), {goal['least_over_floor']:.3f} at the "
                  f"least. Step 0 therefore {verdict}. This row was flown with `tetherplan montecarlo` "
                  "rather than inside `tetherplan solve --robust`, whose step 0 flies the same samples "
                  "of its own solve at that floor, so the search was not run a second time for it. "
                  "At zero slack the upper end of the interval is `z^2 / (n + z^2)`: 1 % needs at least "
                  f"381 samples, and {n} bound it at {100 * hi:.2f} %."]
    sgoal = record.get("scenario_goal")
    if sgoal is not None:
        lo, hi = sgoal["slack_probability_wilson95"]
        q = sgoal["min_tension_over_floor"]
        n = sgoal["samples"]
        lines += ["", f"The scenario plan `results/deploy-robust-spin-scenarios/` (K = {sgoal['scenarios']}, "
                  f"mean objective {sgoal['mean_objective']:.9g} against {sgoal['nominal_objective']:.9g} "
                  "for the nominal problem alone on the same 30 intervals: "
                  f"price {100 * sgoal['price']:.3f} %), "
                  f"flown the same way with `--samples {n}`: **{sgoal['slack_samples']} of {n} samples "
                  f"slack, 95 % Wilson interval [{lo:.4f}, {hi:.4f}]** ({sgoal['failed_samples']} failed; "
                  f"below the floor: {sgoal['below_floor_samples']}), least tension {q['q01']:.3f} / "
                  f"{q['q50']:.3f} / {q['q99']:.3f} times the floor (1 / 50 / 99 %), "
                  f"{sgoal['least_over_floor']:.3f} at the least."]
    lines += ["", *scenario_lines(record.get("scenarios", {})), ""]
    return "\n".join(lines)


def scenario_lines(cases: dict[str, Any]) -> list[str]:
    """The ``## Scenarios`` section: one row per scenario plan."""
    lines = ["## Scenarios", "",
             "`method = \"scenarios\"`: one reel plan shared by the nominal problem and K - 1 scenarios "
             "drawn from the uncertainty file's spreads of masses and initial spin (`docs/robust-plans.md`), "
             "every scenario replayed, then the plan's Monte Carlo under the same file (on draws the "
             "scenarios were not made from). The price is the nominal scenario's objective on the shared "
             "plan against the nominal problem solved alone on the same mesh; `least replay` is the least "
             "tension of any scenario's replay, in multiples of the floor; build and solve times are wall "
             "times on this 2-core machine while other jobs ran (load average up to 8: upper bounds).", "",
             "| problem | uncertainty (criterion) | K | intervals | verified | mean objective "
             "| nominal alone | price | least replay | slack | below floor | least MC tension | build s "
             "| solve s "
             "| single solve s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for item in cases.values():
        rob, case = item["robust"], item["case"]
        floor = rob["problem_floor_N"]
        rows = rob["scenario_list"]
        least = [r["least_tension_N"] for r in rows if r["least_tension_N"] is not None]
        mc = rob["montecarlo"]
        least_mc = ("" if mc is None or mc["least_tension_N"] is None
                    else f"{mc['least_tension_N'] / floor:.3g}")
        verified = f"{sum(r['verified'] for r in rows)} of {len(rows)}"
        price = "" if rob["price"] is None else f"{100.0 * rob['price']:.3g} %"
        lines.append(f"| {case['problem']} | {rob['uncertainty']} ({rob['criterion']}) | "
                     f"{rob['scenarios']} | {case['intervals']} | {verified} | {rob['mean_objective']:.6g} | "
                     f"{_number(rob['nominal_objective'])} | {price} | "
                     f"{(min(least) / floor if least else float('nan')):.3g} | {_interval(mc, 'slack')} | "
                     f"{_interval(mc, 'below_floor')} | {least_mc} | {rob['build_s']:.1f} | "
                     f"{rob['solve_s']:.1f} | {rob['single_solve_s']:.1f} |")
        if not rob["verified"]:
            notes.append(f"- {case['problem']}: {rob['message']}; a plan that fails a scenario's replay "
                         "is not judged by the Monte Carlo.")
    for name, case in SCENARIO_CASES.items():
        if name not in cases:
            notes.append(f"- {case['problem']} ({case['intervals']} intervals, K = {case['scenarios']}): "
                         "not in this run.")
    return lines + ([""] + notes if notes else [])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", required=True, type=Path, help="folder of the cases' results folders")
    parser.add_argument("--cases", nargs="*", choices=sorted({**CASES, **SCENARIO_CASES}),
                        help="cases to run (default: all)")
    parser.add_argument("--workers", type=int, help="Monte Carlo worker processes")
    parser.add_argument("--write", action="store_true", help="write the results files from --work")
    parser.add_argument("--goal", type=Path, help="a tetherplan montecarlo folder of deploy-robust-spin")
    parser.add_argument("--scenario-goal", type=Path,
                        help="a tetherplan montecarlo folder of results/deploy-robust-spin-scenarios")
    parser.add_argument("--goal-wall-min", type=float, help="measured wall time of the --goal run, minutes")
    args = parser.parse_args(argv)
    if args.write:
        record = collect(args.work, args.goal, args.scenario_goal)
        if "goal" in record:
            record["goal"]["wall_min"] = args.goal_wall_min
        RESULTS.with_suffix(".json").write_text(json.dumps(record, indent=1, allow_nan=False) + "\n")
        RESULTS.with_suffix(".md").write_text(markdown(record))
        print(f"wrote {RESULTS.with_suffix('.md')} and .json ({len(record['cases'])} cases)")
        return 0
    for name in args.cases or [*CASES, *SCENARIO_CASES]:
        run_case(name, args.work, args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
