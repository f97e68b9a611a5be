"""Cost of scenario plans: one reel plan shared by K scenarios against K single-scenario solves.

Usage::

    python benchmarks/scenarios.py [--problems deploy deploy-robust-spin bench-planar-deploy]
                                   [--counts 1 2 4 8] [--intervals 30] [--repeats 1]
                                   [--write FILE] [--export ROOT]

Each problem is paired with the uncertainty file its scenarios are drawn from (:data:`UNCERTAINTY`).
For each K the scenario NLP (:func:`planner.solving.scenarios.solve_scenarios`, the nominal and
K - 1 drawn scenarios) is built and solved; printed: build time, solve time (IPOPT), iterations,
the solve time over K times the single-scenario solve time (the nominal problem alone on the same
mesh, :func:`planner.solving.solve.solve`, median of 3), the shared plan's mean objective over
the nominal optimum, and whether every scenario verified by replay. ``--repeats`` takes the median
of that many scenario solves. ``--export ROOT`` writes the plan of the largest K of each problem
to ``ROOT/NAME-scenarios/`` with :func:`planner.surfaces.export.write_results`.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from machine_info import machine_summary

from planner.problem.files import load_problem
from planner.problem.scenarios import scenario_problems
from planner.problem.uncertainty import load_uncertainty
from planner.solving.scenarios import ScenarioResult, solve_scenarios
from planner.solving.solve import solve
from planner.surfaces.export import write_results

UNCERTAINTY = {"deploy": "planning", "deploy-robust-spin": "fast-spin", "bench-planar-deploy": "planning"}
"""The shipped uncertainty file of each benchmarked problem."""

COLUMNS = ("problem", "K", "build s", "solve s", "iterations", "solve / (K x single)",
           "mean objective / nominal",
           "verified")


def _single(name: str, intervals: int) -> tuple[float, float]:
    """Median solve time (of 3) and objective of the nominal problem alone."""
    problem = load_problem(name)
    runs = [solve(problem, intervals=intervals) for _ in range(3)]
    return statistics.median(s.solve_time_s for s in runs), runs[0].objective


def _scenario(name: str, count: int, intervals: int, repeats: int) -> tuple[ScenarioResult, float, float]:
    """The scenario solve of ``count`` drawn scenarios: its result, median build and solve time."""
    problem = load_problem(name)
    uncertainty = load_uncertainty(UNCERTAINTY[name], len(problem.formation.masses_kg))
    scenarios = scenario_problems(problem, uncertainty, count)
    results = [solve_scenarios(problem, scenarios, intervals=intervals) for _ in range(repeats)]
    return (results[0], statistics.median(float(r.timings["build_s"]) for r in results),  # type: ignore[arg-type]
            statistics.median(float(r.timings["solve_s"]) for r in results))  # type: ignore[arg-type]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--problems", nargs="+", default=list(UNCERTAINTY))
    parser.add_argument("--counts", nargs="+", type=int, default=[1, 2, 4, 8])
    parser.add_argument("--intervals", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--write", type=Path, default=None)
    parser.add_argument("--export", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for name in args.problems:
        single_s, nominal = _single(name, args.intervals)
        print(f"{name}: single-scenario solve {single_s:.2f} s (median of 3), objective {nominal:.10g}",
              flush=True)
        for count in args.counts:
            began = time.perf_counter()
            res, build_s, solve_s = _scenario(name, count, args.intervals, args.repeats)
            row = (name, str(count), f"{build_s:.2f}", f"{solve_s:.2f}", str(res.iterations),
                   f"{solve_s / (count * single_s):.2f}", f"{res.objective / nominal:.6f}",
                   "yes" if res.verified else f"no ({res.message})" if res.status == "optimal"
                   else res.status)
            rows.append(row)
            print(" | ".join(row), f"({time.perf_counter() - began:.1f} s wall)", flush=True)
            if args.export is not None and count == max(args.counts):
                c0 = res.scenarios[0]
                out = args.export / f"{name}-scenarios"
                write_results(out, load_problem(name), res.solution, c0.verification, c0.kkt,
                              wall_time_s=float(res.timings["total_s"]),  # type: ignore[arg-type]
                              timings={k: v for k, v in res.timings.items() if k != "verification_s"})
                print(f"  wrote {out}", flush=True)
    header = f"| {' | '.join(COLUMNS)} |\n|{'|'.join('---' for _ in COLUMNS)}|\n"
    table = header + "".join(f"| {' | '.join(r)} |\n" for r in rows)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    text = (f"Machine: {machine_summary()}; load average at the end {load}. {args.intervals} intervals, "
            f"K - 1 scenarios drawn, {args.repeats} scenario solve(s) per row.\n\n{table}")
    print(text)
    if args.write is not None:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
