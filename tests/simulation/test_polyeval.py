"""Piecewise polynomials by index: the values of scipy's PPoly, bit for bit, and the clamped input."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from planner.problem.reels import PiecewisePolynomialReel
from planner.simulation.polyeval import ClampedPoly, IndexedPoly
from planner.simulation.rhs import scalar_profile


def _random_ppoly(rng: np.random.Generator, shape: tuple[int, ...]) -> PPoly:
    x = np.sort(np.concatenate([[0.0], rng.random(25) * 5.0]))
    # Coefficients over ten decades, so a different order of summation would show in the last bits.
    c = rng.normal(size=(5, 25, *shape)) * 10.0 ** rng.integers(-5, 5, size=(5, 25, *shape))
    return PPoly(c, x)


def test_indexed_poly_is_ppoly_bit_for_bit() -> None:
    # The reference is scipy's own evaluation; equality is exact because both sum the same terms in
    # the same order (lowest power first, powers by repeated products).
    rng = np.random.default_rng(7)
    for shape in [(3,), (3, 3), (6,)]:
        poly = _random_ppoly(rng, shape)
        fast = IndexedPoly(poly)
        # Inside, on every breakpoint (the right piece), and beyond both ends (extrapolated).
        for t in np.concatenate([rng.random(500) * 6.0 - 0.5, poly.x, [-2.0, 9.0]]):
            got = fast(float(t))
            assert got.shape == shape
            np.testing.assert_array_equal(got, poly(t))


def test_indexed_poly_by_powers_is_ppoly_to_rounding() -> None:
    # Reference: scipy's PPoly. A sum of k = 5 rounded products differs from another order of the
    # same sum by at most k eps sum_m |c_m s^m| (the standard bound for recursive summation).
    rng = np.random.default_rng(10)
    poly = _random_ppoly(rng, (3, 3))
    fast = IndexedPoly(poly, exact=False)
    eps = np.finfo(float).eps
    for t in np.concatenate([rng.random(500) * 6.0 - 0.5, poly.x]):
        i = min(max(int(np.searchsorted(poly.x, t, side="right")) - 1, 0), poly.x.size - 2)
        s = t - poly.x[i]
        bound = 5 * eps * sum(np.abs(poly.c[4 - m, i]) * abs(s) ** m for m in range(5))
        assert np.all(np.abs(fast(float(t)) - poly(t)) <= bound)


def test_clamped_poly_holds_its_end_values_and_samples_many_times_alike() -> None:
    rng = np.random.default_rng(8)
    poly = _random_ppoly(rng, (3,))
    fn = ClampedPoly(poly)
    np.testing.assert_array_equal(fn(-1.0), poly(poly.x[0]))
    np.testing.assert_array_equal(fn(99.0), poly(poly.x[-1]))
    t = np.concatenate([rng.random(200) * 7.0 - 1.0, poly.x])
    np.testing.assert_array_equal(fn.on(t), np.array([fn(float(x)) for x in t]))


def test_scalar_profile_is_the_reel_profile() -> None:
    # Reference: the reel's own profile. Equal to rounding (the powers' product, bound as above, here
    # 1e-12 of the largest value), and exactly the held values from t_end on.
    rng = np.random.default_rng(9)
    reel = PiecewisePolynomialReel(_random_ppoly(rng, (3,)), np.array([100.0, 120.0, 90.0]), np.zeros(3))
    profile = scalar_profile(reel)
    for t in np.concatenate([rng.random(300) * 6.0, reel.polynomial.x, [-1.0]]):
        for got, ref in zip(profile(float(t)), reel.profile(float(t)), strict=True):
            np.testing.assert_allclose(got, ref, rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(ref)))))
    for t in (reel.t_end, 1e3):
        for got, ref in zip(profile(t), reel.profile(t), strict=True):
            np.testing.assert_array_equal(got, ref)
