"""The first solve of deploy-min-time and perturbed copies: from the problem's guess or the reel-limited plan.

Usage::

    python benchmarks/free_time.py [--cases named case2 spin+15 spin-15 masses] [--json FILE]

Each case is solved the way ``tetherplan solve`` solves it
(:func:`planner.solving.verified_solve.solve_verified` with one derivative cache), twice: with
the first solve of :mod:`planner.solving.free_time` (``after``) and with the plain-floor solve
from the problem's own guess (``before``, :func:`first_solve` replaced by a plain solve). Every
call of :func:`planner.solving.solve.solve` that ``solve_verified`` makes itself is recorded
(IPOPT iterations, status, objective; a repair's solve from the previous solution is not);
the CPU time (``time.process_time``) covers the whole of ``solve_verified`` (builds, solves,
checks, repairs), so that a loaded machine does not change it much. Cases: ``named`` is
deploy-min-time as shipped, ``case2`` the perturbed copy of benchmarks/robustness.py case 2
(seed 20261213), the others perturbations of the same kind (robustness.py's ``perturb``):
``spin+15`` (spin x 1.15, masses x 0.85 / 1.10 / 1.00), ``spin-15`` (spin x 0.85, masses
x 1.15 / 0.90 / 1.05) and ``masses`` (masses x 1.20 / 0.90 / 1.00).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from robustness import Case, make_cases, perturb

CUSTOM = {"spin+15": (1.15, 1.0, 1.0, (0.85, 1.10, 1.00)),
          "spin-15": (0.85, 1.0, 1.0, (1.15, 0.90, 1.05)),
          "masses": (1.00, 1.0, 1.0, (1.20, 0.90, 1.00))}
"""Perturbation factors (spin, lengths, duration, masses) of the cases made here."""


def case_problem(name: str) -> Any:
    """The problem of a case name (see the module docstring)."""
    from planner.problem.files import load_problem

    problem = load_problem("deploy-min-time")
    if name == "named":
        return problem
    if name == "case2":
        return perturb(problem, make_cases(1, 20261213)[2])
    spin, length, duration, masses = CUSTOM[name]
    return perturb(problem, Case(0, "deploy-min-time", spin, length, duration, masses))


def run(name: str, mode: str) -> dict[str, Any]:
    """Solve case ``name`` with the first solve ``mode`` (``before`` or ``after``); a JSON-ready record."""
    import planner.solving.solve as solve_module
    import planner.solving.verified_solve as vs
    from planner.transcription.blocks import DerivativeCache

    calls: list[dict[str, Any]] = []
    plain_solve = solve_module.solve

    def recorded(*args: Any, **kwargs: Any) -> Any:
        sol = plain_solve(*args, **kwargs)
        calls.append({"iterations": sol.iterations, "status": sol.status, "objective": sol.objective})
        return sol

    solve_module.solve = recorded
    first = vs.first_solve
    if mode == "before":
        vs.first_solve = lambda problem, n, kwargs, solve: solve(problem, intervals=n, **kwargs)
    try:
        problem = case_problem(name)
        cpu0 = time.process_time()
        checked = vs.solve_verified(problem, templates=DerivativeCache())
        cpu = time.process_time() - cpu0
    finally:
        solve_module.solve, vs.first_solve = plain_solve, first
    sol = checked.solution
    days = problem.units.hill_to_days(float(sol.breaks_hill[-1]))
    return {"case": name, "mode": mode, "cpu_s": cpu, "objective": sol.objective,
            "verified": checked.verified,
            "duration_days": days, "solves": calls,
            "iterations": sum(c["iterations"] for c in calls)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=["named", "case2", *CUSTOM])
    parser.add_argument("--modes", nargs="*", default=["before", "after"])
    parser.add_argument("--json", default="")
    args = parser.parse_args()
    records = []
    for name in args.cases:
        for mode in args.modes:
            rec = run(name, mode)
            records.append(rec)
            its = " + ".join(str(s["iterations"]) for s in rec["solves"])
            print(f"| {name} | {mode} | {its} | {rec['cpu_s']:.1f} | {rec['objective']:.10f} | "
                  f"{rec['duration_days']:.3f} | {rec['verified']} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(records, fh, indent=1)


if __name__ == "__main__":
    main()
