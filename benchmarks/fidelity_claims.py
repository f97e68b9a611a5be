"""The founding paper's two conclusions, tested in the truth model's forces.

Usage::

    python benchmarks/fidelity_claims.py [--out results/fidelity-claims.json] [--days 116.3]

Conclusion 1 (the initial spin and the reel rate barely change the CM path) and conclusion 2 (a
higher initial spin or a slower reel is more stable), on the paper-study deployment (``deploy``:
1 km -> 2 km at a constant rate, halo Az = 120,000 km, 116.3-day window), simulated with rigid
tethers in the planning model and in the forces of ``problems/models/full.toml`` (CR3BP Sun-EMB,
e = 0.0167, solar pressure on the satellites with a 1 % area spread and on 1 mm tethers):

1. the largest CM distance between two runs that differ only in the initial spin (16 n and 20 n
   at 1e-4 m/s), and between two reel rates (1e-4 and 4e-4 m/s at 16 n), open loop;
2. for spins 16, 100, 300, 600 and 1000 n and rates 1e-4 and 4e-4 m/s, with the CM held on the
   planning model's path (the replay's feedback, so the comparison is of the attitude alone): the
   least tension over the 2 nN floor, the first slack, the largest libration, and the largest
   static sag over length of the tethers under solar pressure (valid below 1 %).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FLOOR_N = 2e-9


def _run(spin_n: float, rate_mps: float, forces: Any, days: float, hold_path: Any = None) -> Any:
    from planner.problem.files import load_problem
    from planner.problem.initial import initial_state
    from planner.problem.reference import reference_orbit
    from planner.simulation.rhs import CmHold
    from planner.simulation.simulator import simulate
    from planner.studies.sweep_run import reel_law

    problem = load_problem("deploy")
    units = problem.units
    l0 = np.asarray(problem.formation.initial_lengths_m, float)
    l1 = np.full(3, 2000.0)
    T = units.time_to_hill(float(np.max(np.abs(l1 - l0))) / rate_mps)
    reel = reel_law("constant", l0, l1, T)
    _, ldot0, _ = reel.profile(0.0)
    formation = dataclasses.replace(problem.formation, spin_rate_radps=units.rate_to_radps(spin_n),
                                    initial_rates_mps=tuple(units.speed_rel_to_mps(float(x)) for x in ldot0))
    problem = dataclasses.replace(problem, formation=formation)
    reference = reference_orbit(problem.orbit, units)
    state0 = initial_state(problem, reference)
    hold = None if hold_path is None else CmHold(hold_path, 30.0)
    return simulate(formation.formation(units, forces), state0, reel, units.days_to_hill(days), rtol=1e-10,
                    cm_hold=hold)


def _path(traj: Any) -> Any:
    end = float(traj.t[-1])

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = traj.sample(min(max(float(t), 0.0), end))
        return s.R, s.V
    return path


def _cm_diff_km(a: Any, b: Any) -> float:
    t = np.linspace(0.0, min(a.t[-1], b.t[-1]), 4000)
    dist = np.linalg.norm(a.sample(t).R - b.sample(t).R, axis=1)
    return float(np.max(dist)) * a.formation.units.length_m / 1e3


def _sag_max(traj: Any) -> float:
    from planner.simulation.simulator import tension_on_grid
    from planner.solving.fidelity import static_sag

    t = np.linspace(0.0, traj.t[-1], 4000)
    sag = static_sag(traj.formation, traj, t, tension_on_grid(traj, t))
    finite = sag[np.isfinite(sag)] if sag is not None else np.array([])
    return float(finite.max()) if finite.size else float("nan")


def main(argv: list[str] | None = None) -> int:
    from planner.problem.model_files import load_model

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "results" / "fidelity-claims.json"))
    p.add_argument("--days", type=float, default=116.3)
    args = p.parse_args(argv)
    full = load_model("full", 3).forces()
    from planner.physics.forces import ForceModel

    planning = ForceModel()
    out: dict[str, Any] = {"days": args.days, "floor_N": FLOOR_N, "conclusion_1": {}, "conclusion_2": []}
    t0 = time.perf_counter()
    for label, forces in (("planning", planning), ("full", full)):
        a = _run(16.0, 1e-4, forces, args.days)
        b = _run(20.0, 1e-4, forces, args.days)
        c = _run(16.0, 4e-4, forces, args.days)
        out["conclusion_1"][label] = {"spin_16_vs_20_km": _cm_diff_km(a, b),
                                      "rate_1e-4_vs_4e-4_km": _cm_diff_km(a, c)}
        print(label, out["conclusion_1"][label], flush=True)
    for spin in (16.0, 100.0, 300.0, 600.0, 1000.0):
        for rate in (1e-4, 4e-4):
            plan = _run(spin, rate, planning, args.days)
            try:
                traj = _run(spin, rate, full, args.days, _path(plan))
            except Exception as exc:  # noqa: BLE001 - a collapsed strut-tether run is a result too
                out["conclusion_2"].append({"spin_n": spin, "rate_mps": rate, "error": str(exc)[:200]})
                continue
            units = traj.formation.units
            row = {"spin_n": spin, "rate_mps": rate,
                   "planning_min_over_floor": plan.min_tension_N / FLOOR_N,
                   "planning_max_libration_deg": float(np.degrees(plan.derived.libration_rad.max())),
                   "full_min_over_floor": traj.min_tension_N / FLOOR_N,
                   "full_first_slack_days": None if traj.first_slack_time is None
                   else float(units.hill_to_days(traj.first_slack_time)),
                   "full_max_libration_deg": float(np.degrees(traj.derived.libration_rad.max())),
                   "full_max_sag_over_length": _sag_max(traj)}
            out["conclusion_2"].append(row)
            print(row, flush=True)
    out["wall_time_s"] = time.perf_counter() - t0
    Path(args.out).write_text(json.dumps(out, indent=1, allow_nan=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
