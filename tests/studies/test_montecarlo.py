"""Monte Carlo samples: reproducible draws, zero uncertainty is the replay, the Wilson interval."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from planner.problem.uncertainty import load_uncertainty, parse_uncertainty
from planner.solving.fidelity import replay_in_model
from planner.solving.solution import Solution
from planner.studies.montecarlo import MonteCarloStudy, run_sample, wilson_interval
from planner.studies.montecarlo_draws import draw_sample, sample_rng

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "results" / "deploy"


@pytest.mark.parametrize(("x", "n"), [(0, 10), (3, 10), (10, 10), (50, 1000), (1, 1)])
def test_wilson_interval_matches_the_score_test_inversion(x: int, n: int) -> None:
    # Reference: the Wilson interval is {p : |x/n - p| <= z sqrt(p (1 - p) / n)} (Wilson 1927),
    # found here by root finding on each side of x/n, independently of the closed form.
    z = 1.959963984540054  # scipy.stats.norm.ppf(0.975)
    phat = x / n

    def g(p: float) -> float:
        return abs(phat - p) - z * math.sqrt(p * (1 - p) / n)

    lo = 0.0 if x == 0 else brentq(g, 1e-15, phat - 1e-12, xtol=1e-15)
    hi = 1.0 if x == n else brentq(g, phat + 1e-12, 1 - 1e-15, xtol=1e-15)
    got = wilson_interval(x, n)
    assert got[0] == pytest.approx(lo, abs=1e-12)
    assert got[1] == pytest.approx(hi, abs=1e-12)


def test_sample_generator_is_the_spawned_child() -> None:
    children = np.random.SeedSequence(1234).spawn(5)
    for i, child in enumerate(children):
        np.testing.assert_array_equal(sample_rng(1234, i).random(8), np.random.default_rng(child).random(8))


def test_draws_depend_on_seed_and_index_only() -> None:
    spec = load_uncertainty(ROOT / "problems" / "uncertainty" / "default.toml", 3)
    a = draw_sample(spec, 7, 3, 3, 50)
    draw_sample(spec, 3, 3, 3, 50)  # another sample in between changes nothing
    b = draw_sample(spec, 7, 3, 3, 50)
    assert a.columns() == b.columns()
    np.testing.assert_array_equal(a.reel_length_noise_m, b.reel_length_noise_m)
    assert draw_sample(spec, 8, 3, 3, 50).columns() != a.columns()


def test_zero_uncertainty_is_the_deterministic_replay_exactly() -> None:
    # Nothing drawn and no station-keeping feedback: the sample is the open-loop replay of the plan
    # in the truth model, bit for bit (same state, reel and commands into the same simulator).
    unc = parse_uncertainty('model = "srp"\n[simulation]\nrtol = 1e-8\n', "<zero>", 3)
    summary = (DEPLOY / "summary.json").read_text()
    study = MonteCarloStudy(unc, (DEPLOY / "solution.npz").read_bytes(), summary, "deploy")
    record = run_sample(study, 0)
    report, _, _ = replay_in_model(Solution.load(DEPLOY / "solution.npz"), json.loads(summary), unc.model,
                                   rtol=1e-8)
    out = record["outcomes"]
    assert out["min_tension_over_floor"] == report.min_over_floor
    assert out["first_slack_days"] == report.first_slack_days
    assert out["max_libration_deg"] == report.max_libration_deg


def test_uniform_draws_stay_within_their_half_width_and_normal_ones_have_their_sigma() -> None:
    uniform = parse_uncertainty('distribution = "uniform"\n[initial]\ntether_length_m = 0.2\n', "<u>", 3)
    normal = parse_uncertainty("[initial]\ntether_length_m = 0.2\n", "<n>", 3)
    du = np.array([draw_sample(uniform, i, 3, 3, 0).tether_length_m for i in range(400)])
    dn = np.array([draw_sample(normal, i, 3, 3, 0).tether_length_m for i in range(400)])
    assert np.all(np.abs(du) <= 0.2) and np.max(np.abs(du)) > 0.19
    # 1200 normal draws (fixed by seed 0): the sample standard deviation is within 5 % of 0.2,
    # 2.5 times its standard error 1 / sqrt(2 * 1200) = 2 %.
    assert abs(np.std(dn) / 0.2 - 1.0) < 0.05


@pytest.mark.parametrize("name", ["default", "fast-spin", "planning"])
def test_shipped_uncertainty_files_load(name: str) -> None:
    spec = load_uncertainty(ROOT / "problems" / "uncertainty" / f"{name}.toml", 3)
    by_name = load_uncertainty(name, 3)  # the installed copy
    assert dataclasses.replace(by_name, source="") == dataclasses.replace(spec, source="")
    assert spec.model.name == ("planning" if name == "planning" else "full")
    assert spec.station_keeping.mode == "continuous"
    assert spec.reels.rate_gain_per_s == pytest.approx(4.0 * spec.reels.length_gain_per_s)  # critical damping
    assert spec.reels.rate_gain_per_s * spec.reels.period_s < 1.0
