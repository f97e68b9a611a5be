"""Figures and the measured claims of results/paper from the stored sweep records.

    python results/paper/make_figures.py

Reads results/paper/<study>/runs/*.json (written by ``tetherplan sweep``), draws the figures
into results/paper/figures/ and writes results/paper/claims.json, the numbers that README.md
quotes. Nothing is re-simulated except the one run that measures the noise floor of the
deviation integration itself (the baseline at two tolerances of that integration).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from planner.physics.rigid_spin import critical_spin_squared
from planner.studies import sweep_run
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.simulation.simulator import simulate
from planner.studies.sweep_spec import SweepSpec, load_sweep
from planner.surfaces import sweep_plots
from planner.surfaces.sweep import baseline_deviation_m

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"


def records(name: str) -> tuple[SweepSpec, list[dict[str, Any]]]:
    spec = load_sweep(HERE / f"{name}.toml")
    recs = [json.loads(p.read_text()) for p in sorted((HERE / name / "runs").glob("run-*.json"))]
    return spec, recs


def taut(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in recs if r["status"] == "ok" and r["metrics"]["first_slack_days"] is None]


def cm_claims(recs: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for label, subset in (("all_runs", recs), ("taut_runs", taut(recs))):
        for name in ("spin_rate_n", "reel_rate_mps", "orbit_az_km"):
            diff, pair = sweep_plots.pair_differences(subset, name)
            if pair is not None:
                out[f"{label}_max_cm_difference_{name}_km"] = diff / 1e3
                out[f"{label}_max_cm_difference_{name}_pair"] = list(pair)
    # Over the whole window: the runs that stay taut (a slack run's metrics stop at its slack time).
    ok = taut(recs) or [r for r in recs if r["status"] == "ok"]
    out["max_cm_deviation_from_reference_km"] = max(r["metrics"]["cm_dev_reference_max_km"] for r in ok)
    out["min_cm_deviation_from_reference_km"] = min(r["metrics"]["cm_dev_reference_max_km"] for r in ok)
    return out


def deviation_integrator_floor() -> dict[str, float]:
    """The baseline deployment's CM deviation integrated at rtol 1e-12 and 1e-10 (same trajectory)."""
    spec, _ = records("noise-floor")
    run = spec.runs()[2]
    problem = sweep_run.apply_parameters(spec.problem, run)
    units = problem.units
    T = units.time_to_hill(sweep_run.maneuver_duration_s(problem, run, spec))
    l0, l1 = sweep_run.end_lengths_m(problem)
    reel = sweep_run.reel_law("constant", l0, l1, T)
    rates = tuple(units.speed_rel_to_mps(float(x)) for x in reel.profile(0.0)[1])
    formation = dataclasses.replace(problem.formation, initial_rates_mps=rates)
    problem = dataclasses.replace(problem, formation=formation)
    ref = reference_orbit(problem.orbit, units)
    traj = simulate(problem.formation.formation(units), initial_state(problem, ref), reel,
                    units.days_to_hill(spec.simulate.horizon_days), rtol=1e-12)
    t = np.linspace(0.0, float(traj.t[-1]), 2001)
    tight = sweep_run.cm_deviation(traj, ref, t, rtol=1e-12).d
    loose = sweep_run.cm_deviation(traj, ref, t, rtol=1e-10).d
    floor = float(np.max(np.linalg.norm(tight - loose, axis=1)))
    return {"deviation_integration_rtol_1e-10_vs_1e-12_m": floor * units.length_m,
            "deviation_max_m": float(np.max(np.linalg.norm(tight, axis=1))) * units.length_m}


def slack_claims(recs: list[dict[str, Any]]) -> dict[str, Any]:
    boundary = sweep_plots.slack_boundary(recs)
    table: dict[str, Any] = {}
    rates = sorted({r["metrics"]["reel_rate_mps"] for r in recs if r["status"] == "ok"})
    for rate in rates:
        row = [r for r in recs if r["status"] == "ok" and r["metrics"]["reel_rate_mps"] == rate]
        slack = [r["metrics"]["spin_rate_n"] for r in row if r["metrics"]["first_slack_days"] is not None]
        ok = [r["metrics"]["spin_rate_n"] for r in row if r["metrics"]["first_slack_days"] is None]
        table[f"{rate:g}"] = {"highest_spin_that_went_slack_n": max(slack, default=None),
                              "lowest_spin_that_stayed_taut_n": min(ok, default=None)}
    return {"slack_boundary_midpoint": [{"reel_rate_mps": y, "spin_n": x} for y, x in boundary],
            "slack_boundary_bracket": table}


def slack_estimate(spec: SweepSpec) -> list[dict[str, Any]]:
    """The slack boundary of a constant-rate deployment derived from the tide along the orbit.

    With the reel at a constant rate (no reel acceleration) ``W L^2`` is conserved, so
    ``W(t) = W0 (l0 / L(t))^2``, and a rigid equilateral triangle stays taut while
    ``W(t)^2 >= kappa(t)``, the critical squared spin of the tide at the CM position ``R(t)`` in
    the spin plane (``planner.physics.rigid_spin.critical_spin_squared``; the normal inertially
    fixed, so ``Rz(-t) n0`` in the Hill frame). The least initial spin that stays taut over the
    window is therefore ``max_t sqrt(kappa(t)) (L(t) / l0)^2``: per reel rate, that spin and the
    day and length where the maximum is reached.
    """
    problem = spec.problem
    units = problem.units
    ref = reference_orbit(problem.orbit, units)
    l0 = float(problem.formation.initial_lengths_m[0])
    l1 = float(problem.final.lengths_m[0])
    n0 = np.asarray(problem.formation.normal, float)
    t = np.linspace(0.0, units.days_to_hill(spec.simulate.horizon_days), 20001)
    R = ref.state(t)[:, 0:3]
    c, s_ = np.cos(-t), np.sin(-t)
    normals = np.stack([c * n0[0] - s_ * n0[1], s_ * n0[0] + c * n0[1], np.full_like(t, n0[2])], axis=1)
    kappa = np.array([critical_spin_squared(Ri, ni) for Ri, ni in zip(R, normals, strict=True)])
    out = []
    for axis in spec.axes:
        if axis.name != "reel_rate_mps":
            continue
        for rate in axis.values:
            length = np.minimum(l0 + rate * units.time_to_s(t), l1)
            need = np.sqrt(kappa) * (length / l0) ** 2
            i = int(np.argmax(need))
            out.append({"reel_rate_mps": rate, "spin_n": float(need[i]),
                        "day": float(units.hill_to_days(t[i])), "length_m": float(length[i])})
    return out


PHASES = tuple(k / 10 for k in range(10))
"""Start phases (fractions of the orbit period after its far crossing) of the start-phase estimate."""


def start_phase_estimate(spec: SweepSpec) -> list[dict[str, Any]]:
    """:func:`slack_estimate` for the same deployments started at each of :data:`PHASES`."""
    out = []
    for phase in PHASES:
        orbit = dataclasses.replace(spec.problem.orbit, start_phase=phase)
        shifted = dataclasses.replace(spec, problem=dataclasses.replace(spec.problem, orbit=orbit))
        out.append({"start_phase": phase, "boundary": slack_estimate(shifted)})
    return out


def summary_rows(recs: list[dict[str, Any]], keys: tuple[str, ...]) -> list[dict[str, Any]]:
    return [{"run_id": r["run_id"], **r["parameters"], **{k: r["metrics"].get(k) for k in keys}}
            for r in recs if r["status"] == "ok"]


def main() -> None:
    claims: dict[str, Any] = {}
    keys = ("min_tension_N", "first_slack_days", "max_libration_deg", "spin_min_n", "cm_dev_reference_max_km",
            "sk_delta_v_mps")
    for name in ("spin-reel-deploy", "spin-reel-retrieve", "orbit-amplitude", "tether-length", "noise-floor"):
        spec, recs = records(name)
        sweep_plots.plot_sweep(spec, recs, FIGURES)
        failed = [r["run_id"] for r in recs if r["status"] != "ok"]
        entry: dict[str, Any] = {"runs": len(recs), "failed": failed}
        entry.update(cm_claims(recs))
        if name == "spin-reel-deploy":
            entry["slack_boundary_derived"] = slack_estimate(spec)
            entry["start_phase_derived"] = start_phase_estimate(spec)
        if name.startswith("spin-reel"):
            entry.update(slack_claims(recs))
        else:
            base = next(r for r in recs if r["index"] == spec.baseline_index())
            entry["runs_table"] = summary_rows(recs, keys)
            for row, rec in zip(entry["runs_table"], [r for r in recs if r["status"] == "ok"], strict=True):
                row["cm_dev_baseline_max_m"] = baseline_deviation_m(rec, base)
        claims[name] = entry
    noise_spec, noise = records("noise-floor")
    base = next(r for r in noise if r["index"] == noise_spec.baseline_index())
    claims["noise-floor"]["simulator_rtol_change_m"] = {
        f"{r['parameters']['rtol']:g}": sweep_plots.pair_differences([r, base], "rtol")[0] for r in noise
        if r is not base}
    claims["noise-floor"].update(deviation_integrator_floor())
    opt_dir = HERE / "optimized-deploy" / "runs"
    if opt_dir.is_dir() and any(opt_dir.glob("run-*.json")):
        _, const = records("spin-reel-deploy")
        _, opt = records("optimized-deploy")
        sweep_plots.stability_map(const, FIGURES / "optimized-vs-constant.png", optimized=opt)
        claims["optimized-deploy"] = {"runs_table": summary_rows(opt, (
            "solution_status", "verified", "objective", "iterations", "min_tension_N", "max_libration_deg",
            "sk_delta_v_mps", "kkt_worst", "sim_state_error_max"))}
    (HERE / "claims.json").write_text(json.dumps(claims, indent=1) + "\n")
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "runs_table"} for k, v in claims.items()},
                     indent=1))


if __name__ == "__main__":
    main()
