"""The closed loop of planner.simulation.closed_loop: Hill tracker eigenvalues, reel loop limits."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from planner.problem.reels import PiecewisePolynomialReel
from planner.simulation.closed_loop import HillTracker, ReelLoop, closed_loop_reel, hill_gain


def _hill_rhs(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Hill's equations written out (Hill 1878; docs/model.md): x'' - 2y' = 3x - x/r^3,
    y'' + 2x' = -y/r^3, z'' = -z - z/r^3, plus the control acceleration ``u``."""
    R, V = x[0:3], x[3:6]
    r3 = np.linalg.norm(R) ** 3
    acc = np.array([2 * V[1] + 3 * R[0] - R[0] / r3, -2 * V[0] - R[1] / r3, -R[2] - R[2] / r3])
    return np.concatenate([V, acc + u])


def test_hill_tracker_places_six_eigenvalues_at_minus_k() -> None:
    # Linearised about a point of a path (here the CM held off L2), the closed loop must be
    # dR'' + 2k dR' + k^2 dR = 0 per axis: characteristic polynomial (lambda + k)^6. The
    # polynomial's coefficients are compared (the repeated eigenvalues themselves are
    # ill-conditioned); central differences with h = 1e-6 are accurate to ~1e-9 here.
    Rp = np.array([3.0 ** (-1.0 / 3.0) + 0.01, 0.02, 0.03])
    Vp = np.array([0.001, -0.002, 0.0005])
    k = 5.0
    tracker = HillTracker(lambda t: (Rp, Vp), k)

    def closed(x: np.ndarray) -> np.ndarray:
        return _hill_rhs(x, tracker.feedback(0.0, x[0:3], x[3:6]))

    x0, h = np.concatenate([Rp, Vp]), 1e-6
    M = np.column_stack([(closed(x0 + h * e) - closed(x0 - h * e)) / (2 * h) for e in np.eye(6)])
    expected = np.poly(np.full(6, -k))  # (lambda + k)^6
    np.testing.assert_allclose(np.poly(M), expected, rtol=1e-6, atol=1e-6)
    # The written-out feedback is the gain pair of hill_gain.
    KR, KV = hill_gain(Rp, k)
    dR, dV = np.array([1e-3, -2e-3, 5e-4]), np.array([3e-4, 1e-4, -2e-4])
    np.testing.assert_allclose(tracker.feedback(0.0, Rp + dR, Vp + dV), -KR @ dR - KV @ dV, rtol=1e-12,
                               atol=1e-15)


def _plan() -> PiecewisePolynomialReel:
    x = np.linspace(0.0, 10.0, 6)
    c = np.zeros((2, 5, 3))
    c[0] = 1e-3 * np.arange(15).reshape(5, 3)  # linear accelerations, different per tether
    c[1] = 1e-2
    l0, v0 = np.array([1000.0, 1100.0, 1200.0]), np.array([0.1, 0.0, -0.1])
    return PiecewisePolynomialReel(PPoly(c, x), l0, v0)


def test_zero_gain_reel_is_open_loop() -> None:
    # With k_l = k_r = 0 the controller commands the planned acceleration alone: the reel is the
    # plan shifted by the initial length error, whatever the noise (it enters only through the gains).
    plan = _plan()
    e0 = np.array([0.3, -0.2, 0.1])
    loop = ReelLoop(0.0, 0.0, period=0.7)
    J = int(np.ceil(10.0 / 0.7))
    rng = np.random.default_rng(1)
    run = closed_loop_reel(plan, loop, 10.0, e0, rng.normal(size=(J, 3)), rng.normal(size=(J, 3)))
    t = np.linspace(0.0, 9.99, 97)
    lp, vp, ap = plan.profile(t)
    lc, vc, ac = run.reel.profile(t)
    np.testing.assert_allclose(lc, lp + e0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(vc, vp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ac, ap, rtol=0, atol=1e-12)


def test_reel_loop_removes_an_initial_error_and_respects_the_rate_limit() -> None:
    plan = _plan()
    e0 = np.array([0.5, -0.5, 0.2])
    # Continuous limit e'' + k_r e' + k_r k_l e = 0 at k_r = 4 k_l = 4: critically damped at rate 2,
    # e(10) ~ e0 (1 + 20) exp(-20) ~ 4e-8 e0; the tick (0.01) is short against 1 / k_r.
    run = closed_loop_reel(plan, ReelLoop(1.0, 4.0, period=0.01), 10.0, e0)
    l_end = run.reel.profile(9.999)[0]
    np.testing.assert_allclose(l_end, plan.profile(9.999)[0], atol=1e-3 * np.max(np.abs(e0)))
    # A rate limit just above the plan's largest rate clips the corrections.
    vmax = float(np.max(np.abs(plan.profile(np.linspace(0, 10, 1001))[1]))) * 1.01
    limited = closed_loop_reel(plan, ReelLoop(1.0, 4.0, period=0.01, rate_max=vmax), 10.0, 20 * e0)
    assert limited.saturated_ticks > 0
    v = limited.reel.profile(np.linspace(0.0, 9.99, 2001))[1]
    assert np.max(np.abs(v)) <= vmax * (1 + 0.05)


def test_spline_path_evaluates_its_spline() -> None:
    from scipy.interpolate import CubicSpline

    from planner.simulation.closed_loop import SplinePath

    t = np.linspace(0.0, 3.0, 40)
    RV = np.column_stack([np.sin(t * (j + 1)) for j in range(6)])
    path = SplinePath(t, RV)
    ref = CubicSpline(t, RV, axis=0)
    for x in (0.0, 0.37, 1.5, 2.999, 3.0):
        R, V = path(x)
        np.testing.assert_allclose(np.concatenate([R, V]), ref(x), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.concatenate(path(5.0)), ref(3.0), atol=1e-14)  # clamped at the end


def test_reel_loop_follows_the_critically_damped_continuous_limit() -> None:
    # k_l = 1, k_r = 4: e'' + 4 e' + 4 e = 0, e(0) = e0, e'(0) = 0, so e(t) = e0 (1 + 2 t) exp(-2 t).
    # The zero-order hold delays the loop by about Delta / 2 = 5e-4: errors of order k_r Delta = 4e-3
    # of e0 are expected, 1e-2 is asserted.
    plan = _plan()
    e0 = np.array([0.5, -0.5, 0.2])
    run = closed_loop_reel(plan, ReelLoop(1.0, 4.0, period=1e-3), 10.0, e0)
    for t in (0.5, 1.0, 2.0, 3.0):
        e = run.reel.profile(t)[0] - plan.profile(t)[0]
        expected = e0 * (1 + 2 * t) * np.exp(-2 * t)
        np.testing.assert_allclose(e, expected, rtol=0, atol=1e-2 * np.max(np.abs(e0)))
