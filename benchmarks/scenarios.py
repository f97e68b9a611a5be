"""Cost of scenario plans: one reel plan shared by K scenarios against K single-scenario solves.

Usage::

    python benchmarks/scenarios.py [--problems deploy deploy-robust-spin bench-planar-deploy]
                                   [--counts 1 2 4 8] [--intervals 30] [--repeats 1]
                                   [--write FILE] [--export ROOT]

Each problem is paired with the uncertainty file its scenarios are drawn from (:data:`UNCERTAINTY`).
For each K the scenario NLP (:func:`planner.solving.scenarios.solve_scenarios`, the nominal and
K - 1 drawn scenarios) is built and solved; printed: build time, the IPOPT run's wall and CPU
time (``time.process_time`` of this process: the machine is shared, so the ratio is taken on CPU
time), iterations, the solve's CPU time over K times the single-scenario one (the nominal problem
alone on the same mesh, :func:`planner.solving.solve.prepare` and its IPOPT instance run from the
simulated guess, median of 3), the shared plan's mean objective over the nominal optimum, and
whether every scenario verified by replay. ``--repeats`` takes the median of that many scenario
solves. ``--export ROOT`` writes the plan of the largest K of each problem to
``ROOT/NAME-scenarios/`` with :func:`planner.surfaces.export.write_results`.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
from machine_info import machine_summary

from planner.problem.files import load_problem
from planner.problem.scenarios import scenario_problems
from planner.problem.uncertainty import load_uncertainty
from planner.solving.scenarios import ScenarioResult, solve_scenarios
from planner.solving.solve import prepare
from planner.surfaces.export import write_results
from planner.transcription.guess import starting_guess

UNCERTAINTY = {"deploy": "planning", "deploy-robust-spin": "fast-spin", "bench-planar-deploy": "planning"}
"""The shipped uncertainty file of each benchmarked problem."""

COLUMNS = ("problem", "K", "build s", "solve s", "solve CPU s", "iterations", "CPU / (K x single)",
           "mean objective / nominal", "verified")


def _single(name: str, intervals: int) -> tuple[float, float, int, float]:
    """The nominal problem alone: median CPU and wall time (of 3 runs of one IPOPT instance from the
    simulated guess), iterations and objective."""
    prep = prepare(load_problem(name), intervals=intervals)
    tr = prep.transcription
    x0 = np.clip(starting_guess(tr, prep.initial).x, tr.lbx, tr.ubx)
    cpus, walls = [], []
    for _ in range(3):
        start, cpu = time.perf_counter(), time.process_time()
        res = prep.solver(x0=x0, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
        cpus.append(time.process_time() - cpu)
        walls.append(time.perf_counter() - start)
    iterations = int(prep.solver.stats()["iter_count"])
    return statistics.median(cpus), statistics.median(walls), iterations, float(res["f"])


def _scenario(name: str, count: int, intervals: int, repeats: int
              ) -> tuple[ScenarioResult, float, float, float]:
    """The scenario solve of ``count`` drawn scenarios: its result, median build, solve and solve CPU time."""
    problem = load_problem(name)
    uncertainty = load_uncertainty(UNCERTAINTY[name], len(problem.formation.masses_kg))
    scenarios = scenario_problems(problem, uncertainty, count)
    results = [solve_scenarios(problem, scenarios, intervals=intervals) for _ in range(repeats)]

    def median(key: str) -> float:
        return statistics.median(float(r.timings[key]) for r in results)  # type: ignore[arg-type]

    return results[0], median("build_s"), median("solve_s"), median("solve_cpu_s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--problems", nargs="+", default=list(UNCERTAINTY))
    parser.add_argument("--counts", nargs="+", type=int, default=[1, 2, 4, 8])
    parser.add_argument("--intervals", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--write", type=Path, default=None)
    parser.add_argument("--export", type=Path, default=None)
    args = parser.parse_args()
    rows, singles = [], []
    for name in args.problems:
        single_cpu, single_wall, single_it, nominal = _single(name, args.intervals)
        singles.append(f"{name} {single_cpu:.3f} s CPU, {single_wall:.3f} s wall, {single_it} iterations "
                       f"(objective {nominal:.10g})")
        print(f"{name}: single-scenario solve {singles[-1]} (median of 3)", flush=True)
        for count in args.counts:
            began = time.perf_counter()
            res, build_s, solve_s, solve_cpu = _scenario(name, count, args.intervals, args.repeats)
            row = (name, str(count), f"{build_s:.2f}", f"{solve_s:.2f}", f"{solve_cpu:.2f}",
                   str(res.iterations), f"{solve_cpu / (count * single_cpu):.2f}",
                   f"{res.objective / nominal:.9f}",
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
            f"K - 1 scenarios drawn, {args.repeats} scenario solve(s) per row. Single-scenario solves "
            f"(median of 3): {'; '.join(singles)}.\n\n{table}")
    print(text)
    if args.write is not None:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
