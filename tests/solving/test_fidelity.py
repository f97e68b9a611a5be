"""Planning with the force models on, and judging plans in other models (replays)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.problem.files import load_problem
from planner.problem.model_files import load_model, model_of_plan
from planner.problem.spec import ModelSpec
from planner.solving.fidelity import replay_in_model
from planner.solving.verified_solve import solve_verified
from planner.surfaces.export_json import parameters
from planner.surfaces.results_folder import load_results


def test_the_plans_model_is_recorded_and_read_back() -> None:
    problem = load_problem("deploy-robust-spin")
    assert "model" not in parameters(problem)
    model = dataclasses.replace(load_model("srp", 3), eccentricity=0.0167, name="problem")
    summary = {"parameters": parameters(dataclasses.replace(problem, model=model))}
    back = model_of_plan(summary, 3)
    assert back.forces() == model.forces() and back.tethers == "rigid"
    assert model_of_plan({"parameters": {}}, 3) == ModelSpec()


def test_a_replay_in_the_planning_model_is_the_plans_own_replay() -> None:
    solution, summary = load_results("results/deploy-fast-spin")
    report, traj, planned = replay_in_model(solution, summary, ModelSpec())
    np.testing.assert_array_equal(traj.R, planned.R)
    assert report.keeps_floor and report.max_cm_deviation_km == 0.0
    assert report.min_over_floor == pytest.approx(summary["simulation"]["tension_min_N"]
                                                  / summary["tension_min_N"], rel=1e-6)


@pytest.mark.slow
def test_a_plan_made_with_solar_pressure_and_eccentricity_keeps_its_floor_there() -> None:
    # Planned with the satellites' and the tethers' solar pressure and the elliptic orbit: the
    # collocation then matches the simulator in that model (the verification replay), and the plan
    # keeps its floor when replayed there, while the planning model's plan of the same manoeuvre is
    # judged by the same replay.
    base = load_problem("deploy-robust-spin")
    srp = load_model("srp", 3)
    model = dataclasses.replace(srp, eccentricity=0.0167086, tether_diameter_m=1e-3, name="problem")
    problem = dataclasses.replace(base, model=model)
    checked = solve_verified(problem, intervals=30, options={"ipopt.max_iter": 200})
    assert checked.verified, checked.note
    assert checked.verification is not None and checked.verification.checks["state_agreement"]
    summary = {"masses_kg": list(base.formation.masses_kg), "tethers": [[2, 3], [3, 1], [1, 2]],
               "units": base.units.as_dict(), "tension_min_N": base.bounds.tension_min_N,
               "parameters": parameters(problem)}
    report, _, _ = replay_in_model(checked.solution, summary, dataclasses.replace(model, name="same"))
    assert report.keeps_floor and report.max_cm_deviation_km < 1e-6
    assert report.tethers[0].max_sag_over_length is not None and report.straight_tethers_valid
