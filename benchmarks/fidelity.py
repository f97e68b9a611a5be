"""Every named plan judged in every shipped model, then re-planned with solar pressure and eccentricity.

Usage::

    python benchmarks/fidelity.py [--problems NAME ...] [--out results/fidelity.json] [--resume]
    python benchmarks/fidelity.py --tables [--out results/fidelity.json]

Part 1, replays: the committed plan of each named problem (``results/NAME/``) replayed through
``problems/models/{planning,srp,eccentric,full}.toml``, open loop and with the CM held on the planned
path (:func:`planner.solving.fidelity.replay_in_model`, ``hold_cm``). Part 2, re-plans: each problem
solved again (``tetherplan solve``'s verified solve, at most :data:`REPLAN_LIMIT_S`) with solar
pressure on the satellites (the shipped ``srp`` values) and the elliptic orbit (e = 0.0167086,
perihelion at t = 0) in its ``[model]``, then replayed in ``full.toml`` with the CM held. Each case is
stored in the JSON file as soon as it is done (``--resume`` skips the stored ones); ``--tables`` prints the
Markdown tables of ``results/fidelity.md`` from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("planning", "srp", "eccentric", "full")
REPLAN_LIMIT_S = 300.0
"""Wall-clock limit of each re-plan (its solves and repairs together)."""
REPLAN_ORDER = ("deploy-robust-spin", "deploy-fast-spin", "reshape", "halo-hold", "deploy", "retrieve",
                "deploy-min-time", "bench-planar-deploy")
"""The re-plans, cheapest first."""
PROBLEMS = ("bench-planar-deploy", "deploy", "deploy-min-time", "deploy-fast-spin", "deploy-robust-spin",
            "retrieve", "reshape", "halo-hold")


def _replay(name: str, model_name: str, hold: bool, solution: Any = None,
            summary: Any = None) -> dict[str, Any]:
    from planner.problem.model_files import load_model
    from planner.solving.fidelity import replay_in_model
    from planner.surfaces.results_folder import load_results

    if solution is None:
        solution, summary = load_results(ROOT / "results" / name)
    model = load_model(model_name, len(summary["masses_kg"]))
    t0 = time.perf_counter()
    report, _, _ = replay_in_model(solution, summary, model, hold_cm=hold)
    out = report.as_dict()
    out["replay_time_s"] = time.perf_counter() - t0
    return out


def _replan(name: str) -> tuple[dict[str, Any], Any, Any]:
    from planner.problem.files import load_problem
    from planner.problem.model_files import load_model
    from planner.solving.verified_solve import solve_verified
    from planner.surfaces.export_json import parameters

    base = load_problem(name)
    srp = load_model("srp", len(base.formation.masses_kg))
    model = dataclasses.replace(srp, eccentricity=0.0167086, name="problem")
    problem = dataclasses.replace(base, model=model)
    t0 = time.perf_counter()
    checked = solve_verified(problem, time_limit_s=REPLAN_LIMIT_S)
    sol = checked.solution
    record = {"status": sol.status, "verified": checked.verified, "objective": sol.objective,
              "solve_wall_s": time.perf_counter() - t0, "iterations": sol.iterations, "note": checked.note}
    summary = {"masses_kg": list(base.formation.masses_kg),
               "tethers": [[a + 1, b + 1] for a, b in base.formation.tethers], "units": base.units.as_dict(),
               "tension_min_N": base.bounds.tension_min_N, "parameters": parameters(problem)}
    if checked.verification is not None:
        least = checked.verification.tension_min.tension_N
        record["planned_min_over_floor"] = least / base.bounds.tension_min_N
    return record, sol, summary


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    data: dict[str, Any] = json.loads(out.read_text()) if args.resume and out.is_file() else {}
    data.setdefault("replays", {})
    data.setdefault("replans", {})

    def save() -> None:
        out.write_text(json.dumps(data, indent=1, allow_nan=True) + "\n")

    for name in args.problems:
        for model in MODELS:
            for hold in (False, True):
                key = f"{name}|{model}|{'held' if hold else 'open'}"
                if "error" not in data["replays"].get(key, {"error": ""}):
                    continue
                try:
                    data["replays"][key] = _replay(name, model, hold)
                except Exception as exc:  # noqa: BLE001 - a benchmark records what failed
                    data["replays"][key] = {"error": f"{type(exc).__name__}: {exc}"}
                print(key, data["replays"][key].get("verdict", data["replays"][key].get("error")), flush=True)
                save()
    if args.replays_only:
        return 0
    from planner.solving.solution import Solution

    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    for name in sorted(args.problems, key=lambda n: REPLAN_ORDER.index(n) if n in REPLAN_ORDER else 99):
        done = data["replans"].get(name, {})
        if done and "error" not in done and ("full_held" in done or not done.get("verified")) \
                and "error" not in done.get("full_held", {}):
            continue
        try:
            stored = cache / f"{name}.npz"
            if done and "error" not in done and stored.is_file():
                record, sol, summary = done, Solution.load(stored), done["summary"]
            else:
                record, sol, summary = _replan(name)
                record["summary"] = summary
                sol.save(stored)
            if record["verified"]:
                record["full_held"] = _replay(name, "full", True, sol, summary)
        except Exception as exc:  # noqa: BLE001
            record = {"error": f"{type(exc).__name__}: {exc}"}
        data["replans"][name] = record
        print("replan", name, record.get("status"), record.get("full_held", {}).get("verdict"), flush=True)
        save()
    return 0


def _f(x: Any, fmt: str = ".3g") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "inf"
    return format(x, fmt)


def _sag(r: dict[str, Any]) -> str:
    sags = [t["max_sag_over_length"] for t in r["tethers"] if t["max_sag_over_length"] is not None]
    return _f(max(sags)) if sags else "-"


def tables(args: argparse.Namespace) -> int:
    data = json.loads(Path(args.out).read_text())
    print("| problem | model | CM | verdict | least T / floor | first slack (d) | max libration (deg) "
          "(planned) | CM off path (km) | hold delta-v (m/s) | max sag / L |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key, r in data["replays"].items():
        name, model, hold = key.split("|")
        if "error" in r:
            print(f"| {name} | {model} | {hold} | error: {r['error'][:60]} |||||||")
            continue
        lib = f"{_f(r['max_libration_deg'])} ({_f(r['planned_max_libration_deg'])})"
        dv = _f(r["hold_delta_v_mps"]) if hold == "held" else "-"
        cells = [name, model, hold, r["verdict"], _f(r["min_tension_over_floor"]),
                 _f(r["first_slack_days"], ".4g"), lib, _f(r["max_cm_deviation_km"]), dv, _sag(r)]
        print("| " + " | ".join(cells) + " |")
    print()
    print("| problem | re-plan | objective | iterations | least T / floor (own model) | full model, CM held: "
          "verdict | least T / floor | first slack (d) | max sag / L |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, r in data["replans"].items():
        if "error" in r:
            print(f"| {name} | error: {r['error'][:60]} ||||||||")
            continue
        f = r.get("full_held")
        status = r["status"] + (" (verified)" if r["verified"] else "")
        cells = [name, status, _f(r["objective"], ".4g"), str(r["iterations"]),
                 _f(r.get("planned_min_over_floor"))]
        if f and "error" not in f:
            cells += [f["verdict"], _f(f["min_tension_over_floor"]), _f(f["first_slack_days"], ".4g"),
                      _sag(f)]
        else:
            cells += ["-"] * 4
        print("| " + " | ".join(cells) + " |")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--problems", nargs="+", default=list(PROBLEMS))
    p.add_argument("--out", default=str(ROOT / "results" / "fidelity.json"))
    p.add_argument("--resume", action="store_true")
    p.add_argument("--cache", default="/tmp/tetherplan-fidelity", help="re-planned solutions, for --resume")
    p.add_argument("--tables", action="store_true")
    p.add_argument("--replays-only", action="store_true", help="part 1 only")
    args = p.parse_args(argv)
    return tables(args) if args.tables else run(args)


if __name__ == "__main__":
    sys.exit(main())
