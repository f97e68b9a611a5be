"""Monte Carlo samples of deploy with impulsive station keeping (a targeting burn every interval).

The law (planner/simulation/impulsive.py) targets the planned CM path at the next burn with the
state transition matrix of Hill's equations along the path: in the planning model, where the path
is the flown dynamics' own, an initial CM error is removed in two burns (on the path at the second,
to the linearisation's order, and no velocity error after it). Deploy lasts 116.26 days, so a
7-day interval gives floor(116.26 / 7) = 16 burns at 0, 7, ..., 105 days.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.errors import InputError
from planner.problem.uncertainty import load_uncertainty, parse_uncertainty
from planner.studies.montecarlo import MonteCarloStudy, _prepared, fly, run_sample
from planner.surfaces.montecarlo import run_montecarlo

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "results" / "deploy"
DURATION_DAYS = 116.26471133443536  # results/deploy/summary.json, duration_s / 86400
WEEKLY = "[station_keeping]\nmode = 'impulsive'\ninterval_days = 7.0\n"


def _study(text: str) -> MonteCarloStudy:
    return MonteCarloStudy(parse_uncertainty(text, "<impulsive>", 3), (DEPLOY / "solution.npz").read_bytes(),
                           (DEPLOY / "summary.json").read_text(), "deploy")


def _km(study: MonteCarloStudy, x: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(x, axis=-1) * _prepared(study).nominal.units.length_m / 1e3)


def test_an_initial_cm_error_is_removed_in_two_burns() -> None:
    # 1 km and 1 mm/s per axis (sample 0) in the planning model, rigid tethers, no execution error.
    # Linearisation order: |dR|^2 / |R| ~ (1e3 m)^2 / 1.5e9 m ~ 1 mm of the kilometre offset; the
    # integration (rtol 1e-8) and the path's spline are far below 1 m; 1e-3 of the offset is asserted.
    study = _study("[initial]\ncm_position_km = 1.0\ncm_velocity_mps = 1e-3\n" + WEEKLY
                   + "[simulation]\nrtol = 1e-8\n")
    prep = _prepared(study)
    _, traj, _, _ = fly(study, 0)
    units = prep.nominal.units
    days = np.array([units.hill_to_days(b.t) for b in traj.burns])
    assert len(traj.burns) == math.floor(DURATION_DAYS / 7.0) == 16
    np.testing.assert_allclose(days, 7.0 * np.arange(16), rtol=0, atol=1e-9)
    t = np.array([b.t for b in traj.burns] + [prep.duration])
    dev = _km(study, traj.sample(t).R - prep.planned.sample(t).R)
    assert 0.3 < dev[0] < 5.0  # the drawn offset, three axes of 1 km
    assert np.all(dev[1:] <= 1e-3 * dev[0])
    dv = np.array([np.linalg.norm(b.dv) for b in traj.burns])
    assert dv[0] > 0.0 and dv[1] > 0.0
    assert np.all(dv[2:] <= 1e-3 * dv[0])


def test_with_no_error_no_burn_is_larger_than_the_integration_leaves() -> None:
    # Nothing uncertain in the planning model: the flight is the planned path but for the
    # integration and the path's spline. A burn that removed a 1 cm position error over 7 days
    # would be 0.01 m / 604800 s = 1.65e-8 m/s; every burn must stay below it and the CM within 1 cm.
    study = _study(WEEKLY + "[simulation]\nrtol = 1e-8\n")
    record = run_sample(study, 0)
    assert record["status"] == "ok"
    burns = record["sk_burns"]
    assert len(burns) == 16
    assert max(b["dv_magnitude_mps"] for b in burns) <= 0.01 / (7 * 86400.0)
    assert burns[0]["dv_magnitude_mps"] <= 1e-15  # t = 0: the state is the path's first sample
    assert record["outcomes"]["sk_delta_v_mps"] <= 16 * 0.01 / (7 * 86400.0)
    assert record["outcomes"]["max_cm_deviation_km"] <= 1e-5


def test_records_csv_and_summary_agree_on_the_burns(tmp_path: Path) -> None:
    study = _study("seed = 5\n[initial]\ncm_position_km = 1.0\n" + WEEKLY
                   + "execution_fraction = 0.05\n[simulation]\nrtol = 1e-6\n")
    summary, records, _ = run_montecarlo(study, tmp_path, 2, executor="serial", progress=False)
    rows = list(csv.DictReader((tmp_path / "samples.csv").open(encoding="utf-8")))
    totals = []
    for record, row in zip(records, rows, strict=True):
        burns = record["sk_burns"]
        stored = json.loads((tmp_path / "samples" / f"{record['sample_id']}.json").read_text())
        assert stored["sk_burns"] == burns
        assert len(burns) == int(row["sk_burn_count"]) == record["outcomes"]["sk_burn_count"] == 16
        for j, b in enumerate(burns):
            assert b["t_days"] == pytest.approx(7.0 * j, abs=1e-9)
            assert b["dv_magnitude_mps"] == pytest.approx(float(np.linalg.norm(b["dv_mps"])), rel=1e-12)
        total = sum(b["dv_magnitude_mps"] for b in burns)
        assert record["outcomes"]["sk_delta_v_mps"] == pytest.approx(total, rel=1e-12)
        assert float(row["sk_delta_v_mps"]) == pytest.approx(total, rel=1e-11)  # 12 significant digits
        totals.append(total)
    assert summary["station_keeping"] == "impulsive" and summary["station_keeping_interval_days"] == 7.0
    assert summary["quantiles"]["sk_delta_v_mps"]["q50"] == pytest.approx(float(np.median(totals)), rel=1e-12)
    # The execution error scales the delivered burns: not the same totals as sample 0 without it.
    assert totals[0] > 0.0


def test_execution_error_is_in_the_delivered_burns() -> None:
    # The first burn acts on the same drawn initial error whatever the execution error, so the
    # delivered burn is the exact one scaled per axis by (1 + epsilon), the draw recorded in the table.
    base = "seed = 3\n[initial]\ncm_position_km = 1.0\n" + WEEKLY
    exact = run_sample(_study(base + "[simulation]\nrtol = 1e-6\n"), 0)
    scaled = run_sample(_study(base + "execution_fraction = 0.1\n[simulation]\nrtol = 1e-6\n"), 0)
    eps = np.array([scaled["draws"][f"sk_execution_{a}"] for a in "xyz"])
    assert np.all(eps != 0.0)
    np.testing.assert_allclose(scaled["sk_burns"][0]["dv_mps"], (1 + eps) * exact["sk_burns"][0]["dv_mps"],
                               rtol=1e-12)


def test_impulsive_holds_the_cm_about_as_well_as_continuous_under_solar_pressure() -> None:
    # Solar pressure pushes the CM off its planned path of Hill's problem with a nearly constant
    # acceleration a. The continuous tracker at k = 5 n settles at a / k^2 = 0.04 a (Hill units);
    # the targeting burns, which do not know a, arrive each interval T off by about a T^2 / 2:
    # 0.0072 a at 7 days (T = 0.120), 0.019 a over the last span of 11.3 days (0.194). The
    # impulsive law's largest deviation should be about 0.47 of the continuous one; [0.25, 0.9] is
    # asserted. Both spend about |a| per unit time: delta-v within a factor of two of each other.
    base = ("model = 'srp'\n[initial]\ncm_position_km = 1.0\ncm_velocity_mps = 1e-3\n[simulation]\n"
            "rtol = 1e-6\n[station_keeping]\n")
    impulsive = run_sample(_study(base + "mode = 'impulsive'\ninterval_days = 7.0\n"), 0)["outcomes"]
    continuous = run_sample(_study(base + "mode = 'continuous'\nrate_n = 5.0\n"), 0)["outcomes"]
    ratio = impulsive["max_cm_deviation_km"] / continuous["max_cm_deviation_km"]
    assert 0.25 <= ratio <= 0.9, ratio
    assert continuous["max_cm_deviation_km"] > 10.0  # the pressure acts (1 km of initial offset)
    dv = impulsive["sk_delta_v_mps"]
    assert math.isfinite(dv) and 0.5 <= dv / continuous["sk_delta_v_mps"] <= 2.0
    assert impulsive["sk_burn_count"] == 16 and continuous["sk_burn_count"] == 0


def test_unilateral_tethers_fly_the_same_burns() -> None:
    # Deploy stays taut in the planning model (least tension 7.4 times its floor), so unilateral
    # tethers must fly as the rigid ones do: the same burns to the integration tolerance (rtol 1e-6
    # on burns of order 1e-3 m/s; 1e-3 relative asserted).
    base = "seed = 2\n[initial]\ncm_position_km = 1.0\n" + WEEKLY + "[simulation]\nrtol = 1e-6\n"
    rigid = run_sample(_study(base), 0)
    one_sided = run_sample(_study(base + "[model]\ntethers = 'unilateral'\n"), 0)
    assert one_sided["status"] == "ok" and not one_sided["outcomes"]["slack"]
    a = np.array([b["dv_mps"] for b in rigid["sk_burns"]])
    b = np.array([b["dv_mps"] for b in one_sided["sk_burns"]])
    assert a.shape == b.shape == (16, 3)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-3 * np.max(np.abs(a)))


def test_an_interval_longer_than_the_plan_is_refused() -> None:
    summary = json.loads((DEPLOY / "summary.json").read_text())
    summary["duration_s"] = 86400.0 * 5.0
    unc = parse_uncertainty(WEEKLY, "u.toml", 3)
    with pytest.raises(InputError, match=r"u.toml: station_keeping.interval_days = 7 is longer than the plan "
                                         r"\(5 days\)"):
        MonteCarloStudy(unc, b"", json.dumps(summary), "short")


def test_the_shipped_impulsive_file_is_the_default_with_burns_every_two_days() -> None:
    spec = load_uncertainty(ROOT / "problems" / "uncertainty" / "impulsive.toml", 3)
    by_name = load_uncertainty("impulsive", 3)  # the installed copy
    assert dataclasses.replace(by_name, source="") == dataclasses.replace(spec, source="")
    default = load_uncertainty("default", 3)
    assert spec.station_keeping.mode == "impulsive" and spec.station_keeping.interval_days == 2.0
    same = dataclasses.replace(spec, station_keeping=default.station_keeping, description="", source="")
    assert same == dataclasses.replace(default, description="", source="")
