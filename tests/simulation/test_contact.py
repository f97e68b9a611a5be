"""The complementarity problems of unilateral tethers against an independent bound-constrained QP."""

import numpy as np
import pytest
from scipy.interpolate import PPoly
from scipy.optimize import minimize

from planner.physics import formation as fm
from planner.physics import hill
from planner.problem.reels import PiecewisePolynomialReel
from planner.simulation import contact
from planner.simulation.dense import pack_state
from planner.simulation.rhs import Evaluator


def _system(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, b, |d|)`` of a random triangle with random velocities and reel rates."""
    rng = np.random.default_rng(seed)
    masses = rng.uniform(50.0, 200.0, 3)
    F = fm.Formation(tuple(masses), fm.TetherGraph.triangle())
    n = rng.normal(size=3)
    r = fm.triangle_positions(F, tuple(rng.uniform(800.0, 1200.0, 3)), n, rng.uniform(0, 6))
    v = fm.consistent_velocities(F, r, n, rng.uniform(-4.0, 4.0)) + rng.normal(scale=3.0, size=(3, 3))
    lengths = np.array([np.linalg.norm(r[:, b] - r[:, a]) for a, b in F.graph.edges])
    reel = PiecewisePolynomialReel([PPoly(np.array([[x]]), np.array([0.0, 1.0])) for x in rng.normal(size=3)],
                                   lengths, rng.normal(size=3))
    ev = Evaluator(F, reel, None, None, 1e10)
    ev.evaluate(0.0, pack_state(np.array([hill.L2_X, 0.0, 0.0]), np.zeros(3), r, v), 0.0)
    A, b, _ = ev.matrices()
    return A.copy(), b.copy(), ev.lengths_and_rates()[0]


def _qp(N: np.ndarray, q: np.ndarray) -> np.ndarray:
    # An LCP x >= 0, N x + q >= 0, x (N x + q) = 0 with N symmetric positive definite is the optimality
    # condition of min x N x / 2 + q x over x >= 0 (e.g. Cottle, Pang, Stone, The Linear Complementarity
    # Problem, section 1.2); solved here by L-BFGS-B, which shares nothing with the subset enumeration.
    res = minimize(lambda x: 0.5 * x @ N @ x + q @ x, np.zeros(q.size), jac=lambda x: N @ x + q,
                   bounds=[(0.0, None)] * q.size, method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-13})
    return res.x


@pytest.mark.parametrize("seed", range(8))
def test_taut_set_solves_the_acceleration_lcp(seed: int) -> None:
    # A = -D N with D = diag |d| and N the symmetric positive definite Delassus matrix (docs/model.md,
    # section 16): T >= 0 and a = A T - b <= 0 is the LCP with matrix N and q = D^-1 b.
    A, b, dist = _system(seed)
    N = -A / dist[:, None]
    assert N == pytest.approx(N.T, rel=1e-12) and np.all(np.linalg.eigvalsh(0.5 * (N + N.T)) > 0.0)
    scale = np.abs(b / np.diag(A)).max()
    taut, T = contact.taut_set(A, b, np.ones(3, bool), np.ones(3, bool), 1e-12 * scale,
                               1e-12 * scale * np.abs(A).max(), np.linalg.solve)
    ref = _qp(N, b / dist)
    assert T == pytest.approx(ref, abs=1e-6 * scale)
    assert np.array_equal(taut, ref > 1e-6 * scale)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("e", [0.0, 0.6])
def test_impact_impulses_solve_the_velocity_lcp(seed: int, e: float) -> None:
    # u+ = u- + D^-1 A J = u- - N J; J >= 0 and u+ + e u- <= 0 is the LCP with matrix N and q = -(1 + e) u-.
    A, _, dist = _system(seed)
    N = -A / dist[:, None]
    u = np.random.default_rng(100 + seed).normal(scale=10.0, size=3)
    J = contact.impact_impulses(A, dist, u, np.full(3, e), np.ones(3, bool), u > 0.0, 1e-12, 0.0,
                                np.linalg.solve)
    ref = _qp(N, -(1.0 + e) * u)
    assert J == pytest.approx(ref, abs=1e-6 * np.abs(ref).max() + 1e-9)
    u_plus = u - N @ J
    assert np.all(u_plus + e * u <= 1e-9) and np.all(J >= -1e-12)
