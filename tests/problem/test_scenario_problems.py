"""Scenario problems (:mod:`planner.problem.scenarios`): drawn variants and worst corners."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.errors import InputError
from planner.problem.files import load_problem
from planner.problem.scenarios import scenario_problems, worst_corners
from planner.problem.spec import Problem
from planner.problem.uncertainty import parse_uncertainty

SPREADS = """
seed = 7
[initial]
spin_rate_fraction = 0.02
[satellites]
mass_fraction = 0.05
area_fraction = 0.1
reflectivity = 0.2
"""


def _uncertainty(text: str = SPREADS, distribution: str = "normal"):
    return parse_uncertainty(f'distribution = "{distribution}"\n' + text, "<test>", 3)


def _srp(problem: Problem) -> Problem:
    """``problem`` planned with solar pressure on 1 m^2 plates of Cr 1.5."""
    model = dataclasses.replace(problem.model, srp=True, area_m2=(1.0, 1.0, 1.0),
                                reflectivity=(1.5, 1.5, 1.5))
    return dataclasses.replace(problem, model=model)


@pytest.fixture(scope="module")
def bench() -> Problem:
    return load_problem("bench-planar-deploy")


def _fractions(nominal: Problem, variants: list[Problem]) -> dict[str, np.ndarray]:
    m0 = np.asarray(nominal.formation.masses_kg)
    w0 = nominal.formation.spin_rate_radps
    a0, c0 = np.asarray(nominal.model.area_m2), np.asarray(nominal.model.reflectivity)
    return {"mass": np.array([np.asarray(p.formation.masses_kg) / m0 - 1.0 for p in variants]),
            "spin": np.array([p.formation.spin_rate_radps / w0 - 1.0 for p in variants]),
            "area": np.array([np.asarray(p.model.area_m2) / a0 - 1.0 for p in variants]),
            "refl": np.array([np.asarray(p.model.reflectivity) - c0 for p in variants])}


def test_nominal_first_and_variants_named(bench: Problem) -> None:
    out = scenario_problems(bench, _uncertainty(), 4)
    assert len(out) == 4 and out[0] is bench
    assert len({p.name for p in out}) == 4 and all("scenario" in p.source for p in out[1:])
    for p in out[1:]:  # only the physical parameters differ
        assert p.formation.masses_kg != bench.formation.masses_kg
        assert p.formation.spin_rate_radps != bench.formation.spin_rate_radps
        assert (p.horizon, p.bounds, p.mesh, p.objective) == (bench.horizon, bench.bounds, bench.mesh,
                                                                bench.objective)
        assert p.model == bench.model  # no solar pressure: areas and reflectivities act on nothing
    assert scenario_problems(bench, _uncertainty(), 1) == [bench]


def test_drawn_reproducible(bench: Problem) -> None:
    unc = _uncertainty()
    a = scenario_problems(bench, unc, 5)
    b = scenario_problems(bench, unc, 5)
    assert [p.formation for p in a] == [p.formation for p in b]
    assert [p.formation for p in scenario_problems(bench, unc, 5, seed=7)] == [p.formation for p in a]
    c = scenario_problems(bench, unc, 5, seed=8)
    assert all(x.formation != y.formation for x, y in zip(a[1:], c[1:], strict=True))
    # variant k depends on (seed, k) alone: a longer list starts with the same variants
    assert [p.formation for p in scenario_problems(bench, unc, 9)[:5]] == [p.formation for p in a]


@pytest.mark.parametrize("distribution", ["normal", "uniform"])
def test_drawn_follow_the_spreads(bench: Problem, distribution: str) -> None:
    """Sample moments of 4000 draws against the law: a normal's standard deviation is the size, a
    uniform on [-s, s] has standard deviation s / sqrt(3); the tolerance is 5 standard errors
    (the standard error of a sample standard deviation is about sigma / sqrt(2 n), of a mean
    sigma / sqrt(n))."""
    n = 4000
    problem = _srp(bench)
    f = _fractions(problem, scenario_problems(problem, _uncertainty(distribution=distribution), n + 1)[1:])
    sizes = {"mass": 0.05, "spin": 0.02, "area": 0.1}
    for key, size in sizes.items():
        sigma = size if distribution == "normal" else size / np.sqrt(3.0)
        values = f[key].ravel()
        assert abs(values.mean()) < 5 * sigma / np.sqrt(values.size), key
        assert abs(values.std() - sigma) < 5 * sigma / np.sqrt(2 * values.size), key
        if distribution == "uniform":
            assert np.all(np.abs(values) <= size * (1 + 1e-12)), key
    # satellites drawn independently: the sample correlation of two satellites' masses ~ N(0, 1/n)
    assert abs(np.corrcoef(f["mass"][:, 0], f["mass"][:, 1])[0, 1]) < 5 / np.sqrt(n)
    # reflectivity: Cr 1.5 + offset clipped to [1, 2]; sigma 0.2 clips rarely (|offset| > 0.5)
    refl = f["refl"].ravel()
    assert refl.min() >= -0.5 and refl.max() <= 0.5
    assert abs(np.median(refl)) < 5 * 0.2 / np.sqrt(refl.size)


def test_worst_corners(bench: Problem) -> None:
    """The documented order: low spin first, all light, each one heavy, each one light; +-2 sigma."""
    problem = _srp(bench)
    out = scenario_problems(problem, _uncertainty(), 8, selection="worst")
    f = _fractions(problem, out[1:])
    np.testing.assert_allclose(f["spin"], -0.04, rtol=1e-12)
    expected = np.array([[-1, -1, -1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1],
                         [-1, 1, 1], [1, -1, 1], [1, 1, -1]])
    np.testing.assert_allclose(f["mass"], 0.1 * expected, rtol=1e-12)
    np.testing.assert_allclose(f["area"], -0.2 * expected, rtol=1e-12)  # a light satellite: the large area
    np.testing.assert_allclose(f["refl"], -0.4 * expected, rtol=1e-12)
    full = scenario_problems(problem, _uncertainty(), 17, selection="worst")
    slow = [p.formation.spin_rate_radps < problem.formation.spin_rate_radps for p in full[1:]]
    assert slow == [True] * 8 + [False] * 8
    assert len(worst_corners(3)) == 16
    uniform = _fractions(problem, scenario_problems(problem, _uncertainty(distribution="uniform"), 2,
                                                    selection="worst")[1:])
    np.testing.assert_allclose(uniform["mass"], [[-0.05] * 3], rtol=1e-12)  # a uniform spread: its bound
    np.testing.assert_allclose(uniform["spin"], [-0.02], rtol=1e-12)


@pytest.mark.parametrize(("count", "selection", "words"), [
    (0, "drawn", "count must be an integer >= 1"),
    (2.5, "drawn", "count must be an integer >= 1"),
    (3, "best", "unknown scenario selection 'best'"),
    (18, "worst", "has 16 corners"),
])
def test_bad_arguments(bench: Problem, count: object, selection: str, words: str) -> None:
    with pytest.raises(InputError, match=words) as info:
        scenario_problems(bench, _uncertainty(), count, selection)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
