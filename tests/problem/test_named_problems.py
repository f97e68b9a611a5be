"""The named maneuvers in problems/: they load, match their definitions, and their physics is feasible.

Reference numbers are from the maneuver definitions (the files' header comments) and
docs/model.md section 6 (the rigid equilateral triangle's tension
T = (m L / 3)(W^2 + 2 + 12 cos 2 phi) n^2 and W L^2 conservation). The tension law is
re-implemented here from docs/model.md as an independent check of the feasibility arguments
written in the files' header comments.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from planner.physics.formation import triangle_positions
from planner.problem.files import list_problems, load_problem
from planner.problem.spec import Problem

ROOT = Path(__file__).resolve().parents[2]
NAMED = ("deploy", "retrieve", "deploy-min-time", "reshape", "halo-hold", "deploy-fast-spin",
         "bench-planar-deploy", "deploy-robust-spin")


def rigid_tension_range(problem: Problem, side_m: float, spin_n: float) -> tuple[float, float, float]:
    """(min, max, least possible largest-of-three) rigid tensions in N, the planar law of docs/model.md."""
    m = problem.formation.masses_kg[0]
    scale = m * side_m / 3.0 * problem.units.n_radps**2
    lo = scale * (spin_n**2 + 2.0 - 12.0)
    hi = scale * (spin_n**2 + 2.0 + 12.0)
    best_max = scale * (spin_n**2 + 2.0 + 6.0)  # min over phi of max_k cos(2 phi + 2 pi k / 3) is 1/2
    return lo, hi, best_max


def spin_n(problem: Problem) -> float:
    return problem.formation.spin_rate_radps / problem.units.n_radps


@pytest.fixture(scope="module")
def problems() -> dict[str, Problem]:
    return {name: load_problem(name) for name in NAMED}


def test_exactly_the_named_problems_are_listed() -> None:
    assert sorted(name for name, _ in list_problems()) == sorted(NAMED)


@pytest.mark.parametrize("name", NAMED)
def test_named_problem_is_sound_and_documented(name: str, problems: dict[str, Problem]) -> None:
    p = problems[name]
    text = (ROOT / "problems" / f"{name}.toml").read_text()
    assert p.name == name
    assert text.startswith(f"# {name} -- ")
    header = [line for line in text.splitlines() if line.startswith("#")]
    assert len(header) >= 10  # the maneuver, its reasoning and the source of each number
    assert 20 <= p.mesh.intervals <= 50 and p.mesh.degree == 3
    assert p.guess.law == "cosine"
    assert p.solver.backend == "ipopt" and p.solver.options_dict()["tol"] == 1.0e-8
    assert p.formation.masses_kg == (100.0, 100.0, 100.0)
    assert p.final.lengths_m is not None and p.final.rates_mps == (0.0,) * 3


def test_deploy_matches_issue_3(problems: dict[str, Problem]) -> None:
    p = problems["deploy"]
    assert p.formation.initial_lengths_m == (1000.0,) * 3 and p.final.lengths_m == (2000.0,) * 3
    assert (p.orbit.family, p.orbit.parameter, p.orbit.value, p.orbit.branch) == (
        "halo", "az_km", 120000.0, "northern")
    assert p.bounds.station_keeping
    assert spin_n(p) == pytest.approx(16.0, rel=1e-14)
    assert math.degrees(math.acos(p.formation.normal[2])) == pytest.approx(5.0, rel=1e-12)
    assert p.horizon.duration_s * p.units.n_radps == pytest.approx(2.0, rel=1e-14)
    assert p.horizon.duration_s / 86400.0 == pytest.approx(116.3, abs=0.05)  # "about 116 days"
    assert p.bounds.tension_min_N == 2.0e-9 and p.bounds.rate_max_mps == 4.0e-4
    assert p.final.taut_after_stop
    w = p.objective
    assert w.libration > 0 and w.station_keeping > 0 and w.reel_effort > 0 and w.final_time == 0


@pytest.mark.parametrize("name", ["deploy", "deploy-min-time"])
def test_deployed_state_stays_taut(name: str, problems: dict[str, Problem]) -> None:
    p = problems[name]
    w1 = spin_n(p) * (p.formation.initial_lengths_m[0] / p.final.lengths_m[0]) ** 2  # W L^2 conserved
    assert w1 == pytest.approx(4.0, rel=1e-14)
    lo, _, _ = rigid_tension_range(p, p.final.lengths_m[0], w1)
    assert lo > 5.0 * p.bounds.tension_min_N  # header: 1.6e-8 N against the 2e-9 N floor


def test_retrieve_ceiling_binds_but_is_feasible(problems: dict[str, Problem]) -> None:
    p = problems["retrieve"]
    assert p.formation.initial_lengths_m == (2000.0,) * 3 and p.final.lengths_m == (1000.0,) * 3
    assert spin_n(p) == pytest.approx(4.0, rel=1e-14)
    w1 = 4.0 * (2000.0 / 1000.0) ** 2
    lo, hi, best_max = rigid_tension_range(p, 1000.0, w1)
    ceiling = p.bounds.tension_max_N
    assert ceiling is not None
    # Below the free retrieval's peak (the rigid end state at its worst orientation) ...
    assert best_max < ceiling < hi
    # ... by a few per cent only, and far above the floor along the way.
    assert ceiling > 0.97 * hi and lo > 100 * p.bounds.tension_min_N
    start_lo, _, _ = rigid_tension_range(p, 2000.0, 4.0)
    assert start_lo > 5.0 * p.bounds.tension_min_N


def test_deploy_min_time_is_free_time_with_reel_limits(problems: dict[str, Problem]) -> None:
    p = problems["deploy-min-time"]
    h = p.horizon
    assert h.free_final_time and h.duration_min_s is not None and h.duration_max_s is not None
    assert p.bounds.rate_max_mps is not None and p.bounds.accel_max_mps2 is not None
    assert p.objective.final_time > 0
    # Bang-coast-bang lower bound on the duration (header): must lie inside the time bounds.
    v, a, dl = p.bounds.rate_max_mps, p.bounds.accel_max_mps2, 1000.0
    t_min = dl / v + v / a
    assert h.duration_min_s < t_min < h.duration_max_s
    # The cosine guess over the guessed duration respects both reel limits.
    assert math.pi / 2 * dl / h.duration_s < v and dl / 2 * (math.pi / h.duration_s) ** 2 < a


def test_reshape_targets_the_isosceles_triangle(problems: dict[str, Problem]) -> None:
    p = problems["reshape"]
    assert p.formation.initial_lengths_m == (1500.0,) * 3
    assert p.final.lengths_m == (1200.0, 1800.0, 1800.0)
    inertia0 = sum(x * x for x in p.formation.initial_lengths_m)
    inertia1 = sum(x * x for x in p.final.lengths_m)
    assert spin_n(p) * inertia0 / inertia1 > 2.0 * math.sqrt(10.0)  # 8.52 n, header


def test_halo_hold_is_one_period_with_ten_percent_reels(problems: dict[str, Problem]) -> None:
    p = problems["halo-hold"]
    assert math.degrees(math.acos(p.formation.normal[2])) == pytest.approx(10.0, rel=1e-12)
    assert p.final.lengths_m == p.formation.initial_lengths_m
    for lo, hi, nominal in zip(p.bounds.length_min_m, p.bounds.length_max_m, p.formation.initial_lengths_m,
                               strict=True):
        assert lo == pytest.approx(0.9 * nominal) and hi == pytest.approx(1.1 * nominal)
    assert p.bounds.cm_box_km is not None and p.bounds.station_keeping
    # Reel acceleration lowers a tension by at most m a / 3 (symmetric triangle): less than half
    # the smallest rigid tension over the modulation (longest tethers, slowest spin; W L^2 kept).
    longest = max(p.bounds.length_max_m)
    w_slow = spin_n(p) * (p.formation.initial_lengths_m[0] / longest) ** 2
    lo, _, _ = rigid_tension_range(p, longest, w_slow)
    assert p.bounds.accel_max_mps2 is not None
    assert p.formation.masses_kg[0] * p.bounds.accel_max_mps2 / 3.0 < 0.5 * lo


@pytest.mark.slow
def test_halo_hold_duration_is_the_orbit_period() -> None:
    from planner.problem.reference import reference_orbit

    p = load_problem("halo-hold", check_orbit=True)
    period_days = p.units.hill_to_days(reference_orbit(p.orbit, p.units).period)
    assert p.horizon.duration_s / 86400.0 == pytest.approx(period_days, abs=1e-4)  # 4 decimals in the file


def test_fast_spin_regime(problems: dict[str, Problem]) -> None:
    p = problems["deploy-fast-spin"]
    assert p.formation.spin_rate_radps == 1.0e-2
    assert p.formation.initial_lengths_m == (100.0,) * 3 and p.final.lengths_m == (1000.0,) * 3
    assert 3600.0 <= p.horizon.duration_s <= 6 * 3600.0  # "over hours"
    w1 = 1.0e-2 * (100.0 / 1000.0) ** 2
    assert w1 == pytest.approx(1.0e-4, rel=1e-14)
    assert w1 / p.units.n_radps > math.sqrt(10.0)
    # Free-space rigid tension (m L w^2 / 3) of the final state clears the floor.
    assert 100.0 * 1000.0 * w1**2 / 3.0 > 2.0 * p.bounds.tension_min_N
    # The cosine profile respects the reel limits.
    dl, t = 900.0, p.horizon.duration_s
    assert math.pi / 2 * dl / t < p.bounds.rate_max_mps
    assert dl / 2 * (math.pi / t) ** 2 < p.bounds.accel_max_mps2


def test_benchmark_is_exactly_issue_3(problems: dict[str, Problem]) -> None:
    p = problems["bench-planar-deploy"]
    n, m, l0 = p.units.n_radps, 100.0, 1000.0
    assert p.orbit.family == "l2" and not p.bounds.station_keeping
    assert p.formation.normal == (0.0, 0.0, 1.0)
    assert spin_n(p) == pytest.approx(11.0, rel=1e-14)  # relative 10 n + frame rate n
    assert p.bounds.tension_min_N == pytest.approx(0.5 * m * l0 * n**2, rel=1e-9)  # 9 digits in the file
    assert p.bounds.rate_max_mps == pytest.approx(2.0 * l0 * n, rel=1e-9)
    assert p.bounds.length_min_m == (0.9 * l0,) * 3 and p.bounds.length_max_m == (2.2 * l0,) * 3
    assert p.horizon.duration_s * n == pytest.approx(2.0, rel=1e-14)
    assert p.formation.initial_rates_mps == (0.0,) * 3 and p.final.rates_mps == (0.0,) * 3
    assert (p.objective.libration, p.objective.reel_effort) == (10.0, 0.01)
    assert p.objective.station_keeping == 0.0 and p.objective.spin_deviation == 0.0
    assert p.scales.length_ref_m == l0 and p.scales.time_ref_s == pytest.approx(1.0 / n, rel=1e-15)
    assert (p.mesh.intervals, p.mesh.degree) == (40, 3)
    r = triangle_positions(p.formation.formation(p.units), p.formation.initial_lengths_m,
                           np.array(p.formation.normal), p.formation.phase_rad)
    angles = np.degrees(np.arctan2(r[1], r[0])) % 360.0
    np.testing.assert_allclose(angles, [90.0, 210.0, 330.0], atol=1e-9)  # rounding of the trig only
    np.testing.assert_allclose(np.hypot(r[0], r[1]), l0 / math.sqrt(3.0), rtol=1e-12)


def test_too_fast_variant_cannot_reach_its_lengths() -> None:
    p = load_problem(str(ROOT / "tests" / "data" / "deploy-too-fast.toml"))
    assert p.name == "deploy-too-fast"
    reach = p.bounds.rate_max_mps * p.horizon.duration_s
    assert reach < 0.05 * (p.final.lengths_m[0] - p.formation.initial_lengths_m[0])
