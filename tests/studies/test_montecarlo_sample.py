"""One closed-loop sample of deploy against numbers recorded before its simulation was made cheaper.

The reference outcomes below were recorded by the code of revision 4ec62a0 (before the right-hand
side's inputs were evaluated by index, the slack events shared one tension solve and the outcomes
were vectorized) on the committed plan ``results/deploy`` of 50 intervals: sample 0 of
``problems/uncertainty/default.toml`` (reel loop at a 12-hour tick,
continuous station keeping, ``rtol = 1e-8``) in the truth model ``full`` with its tethers made rigid,
so the sample runs the whole 116 days (with unilateral tethers this plan chatters and fails halfway).
The physics and the tolerances are unchanged, so the outcomes may differ only by the integration
error. Tolerance: ``100 rtol`` times the scale of each outcome. The same sample at ``rtol = 1e-10``
differs from the reference by at most 5e-8 of the least tension and 1.2e-5 m in the final length
error (a difference of 2 km lengths: 6e-9 of them), i.e. a few ``rtol``; 100 ``rtol`` leaves a margin
for another step sequence and still catches any change of the physics (a feedback term, a reel
tick, a force) far above the integration error.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from planner.problem.uncertainty import load_uncertainty
from planner.solving.verify import fine_grid
from planner.studies.montecarlo import MonteCarloStudy, _prepared, fly, run_sample

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "results" / "deploy"

# Recorded from revision 4ec62a0 (see the module docstring): outcome -> (value, scale).
REFERENCE = {
    "min_tension_over_floor": (-477.5569572171427, 477.0),
    "tether1_min_over_floor": (-360.99492309922954, 477.0),
    "tether2_min_over_floor": (-470.1810245999035, 477.0),
    "tether3_min_over_floor": (-477.5569572171427, 477.0),
    "max_libration_deg": (93.52837217635118, 180.0),
    "final_length_error_m": (0.006967084905227239, 2000.0),  # the final tether length, 2 km
    "final_spin_error_fraction": (-1.7430109629685675, 1.0),
    "max_cm_deviation_km": (6265.775295665717, 6265.0),
    "sk_delta_v_mps": (56.57944750309446, 56.6),
}
# Tensions (N) of tethers 1-3 at the middle and the end of the 101 band times, same revision.
BAND_MIDDLE = [1.7287982643901657e-07, -4.425532717941644e-08, -2.9734627560408927e-07]
BAND_END = [8.598521021601022e-07, -5.403196073224699e-07, 1.3853448361833211e-06]


@pytest.fixture(scope="module")
def rigid_study() -> MonteCarloStudy:
    summary = (DEPLOY / "summary.json").read_text()
    unc = load_uncertainty(ROOT / "problems" / "uncertainty" / "default.toml", 3)
    unc = dataclasses.replace(unc, model=dataclasses.replace(unc.model, tethers="rigid"))
    return MonteCarloStudy(unc, (DEPLOY / "solution.npz").read_bytes(), summary, "deploy")


def test_a_deploy_sample_is_unchanged_to_the_integration_tolerance(rigid_study: MonteCarloStudy) -> None:
    study, unc = rigid_study, rigid_study.uncertainty
    assert unc.rtol == 1e-8
    record = run_sample(study, 0)
    assert record["status"] == "ok"
    out = record["outcomes"]
    tol = 100.0 * unc.rtol
    for name, (value, scale) in REFERENCE.items():
        assert out[name] == pytest.approx(value, rel=0.0, abs=tol * scale), name
    assert out["slack"] and out["first_slack_days"] == 0.0 and out["reel_saturated_ticks"] == 0
    band = np.array(record["_tension_band_N"])
    scale = float(np.max(np.abs(band)))
    np.testing.assert_allclose(band[:, 50], BAND_MIDDLE, rtol=0.0, atol=tol * scale)
    np.testing.assert_allclose(band[:, 100], BAND_END, rtol=0.0, atol=tol * scale)


def test_the_delta_v_and_the_cm_deviation_are_those_of_a_twenty_times_finer_grid(
        rigid_study: MonteCarloStudy) -> None:
    """The feedback's ``int |u| dt`` (Gauss-Legendre on the fine grid's cells) and the CM's largest
    deviation (the grid refined around its largest value) agree with the trapezoid rule and the
    maximum on 600 points per mesh interval to 1e-8 and 1e-9 (the trapezoid rule and the maximum
    on the fine grid itself are 2.5e-7 and 1.1e-7 off)."""
    out = run_sample(rigid_study, 0)["outcomes"]
    _, traj, tracker, _ = fly(rigid_study, 0)
    prep = _prepared(rigid_study)
    units = prep.nominal.units
    t, _ = fine_grid(prep.solution.breaks_hill, 600)
    s = traj.sample(t)
    u = np.linalg.norm(tracker.feedback_on(t, s.R, s.V), axis=1)
    assert out["sk_delta_v_mps"] == pytest.approx(float(np.trapezoid(u, t)) * units.velocity_mps, rel=1e-8)
    dev = float(np.max(np.linalg.norm(s.R - prep.planned.sample(t).R, axis=1))) * units.length_m / 1e3
    assert out["max_cm_deviation_km"] == pytest.approx(dev, rel=1e-9)
