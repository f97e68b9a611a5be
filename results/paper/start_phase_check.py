"""Simulated checks of the start-phase estimate of README.md (section "Start phase").

    python results/paper/start_phase_check.py

Runs the spin-reel-deploy deployment (constant rate, 1 km -> 2 km, 116.3-day window) started
at other orbit phases, at spins on both sides of the derived boundary
(``make_figures.start_phase_estimate``), and prints for each whether it went slack and its least
tension (taut runs only). About 1 min of CPU.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from planner.studies.sweep_run import simulate_run
from planner.studies.sweep_spec import RunSpec, load_sweep

HERE = Path(__file__).resolve().parent

CASES = ((0.3, 1e-4, 10.7), (0.3, 1e-4, 11.7), (0.3, 4e-4, 15.2), (0.3, 4e-4, 16.2),
         (0.5, 1e-4, 9.5), (0.5, 1e-4, 10.0), (0.5, 1e-4, 10.6), (0.5, 1e-4, 11.6),
         (0.5, 4e-4, 12.3), (0.5, 4e-4, 13.3),
         (0.8, 1e-4, 14.0), (0.8, 1e-4, 14.7), (0.8, 4e-4, 14.7))
"""(start phase, reel rate m/s, initial spin n)."""


def main() -> None:
    spec = load_sweep(HERE / "spin-reel-deploy.toml")
    print("phase  rate (m/s)  spin (n)  first slack (d)  min tension (nN)")
    for phase, rate, spin in CASES:
        orbit = dataclasses.replace(spec.problem.orbit, start_phase=phase)
        shifted = dataclasses.replace(spec, problem=dataclasses.replace(spec.problem, orbit=orbit))
        m, _ = simulate_run(shifted, RunSpec(0, "check", (("spin_rate_n", spin), ("reel_rate_mps", rate))))
        taut = m["first_slack_days"] is None
        slack = "-" if taut else f"{m['first_slack_days']:.1f}"
        # A slack run's least tension includes the unphysical stretch after the slack time: not shown.
        least = f"{m['min_tension_N'] * 1e9:.2f}" if taut else "-"
        print(f"{phase:5.1f}  {rate:10.1e}  {spin:8.1f}  {slack:>15}  {least:>16}")


if __name__ == "__main__":
    main()
