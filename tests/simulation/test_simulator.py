"""Forward simulator: rigid-triangle law, slack threshold, invariants, drift, independent RHS cross-check."""

import time

import numpy as np
import pytest
from scipy.interpolate import PPoly

from planner.physics import formation as fm
from planner.physics import hill
from planner.physics.constants import DEFAULT_UNITS
from planner.problem.initial import InitialState, StationaryPoint, triangle_state
from planner.problem.reels import ConstantRateReel, CosineReel, PiecewisePolynomialReel
from planner.simulation.dense import pack_state
from planner.simulation.rhs import Evaluator
from planner.simulation.simulator import simulate, tension_on_grid

U = DEFAULT_UNITS
M = 100.0
TRI = fm.Formation((M, M, M), fm.TetherGraph.triangle())
L2_STATE = StationaryPoint().state(0.0)
Z = np.array([0.0, 0.0, 1.0])


def _hold(L: float = 1000.0) -> CosineReel:
    return CosineReel(np.full(3, L), np.full(3, L), 1e-9)


def _state(W: float, L: float = 1000.0, normal: np.ndarray = Z, rates=None,
           phase: float = 0.3) -> InitialState:
    return triangle_state(TRI, (L, L, L), normal, phase, W, rates, L2_STATE)


def _law(tr, W: float, L: float = 1000.0) -> np.ndarray:
    # docs/model.md section 6: T = (m L / 3)(W^2 + 2 + 12 cos 2 phi) in kg m n^2, phi the tether angle
    # from +x.
    d = np.stack([tr.r[:, :, b] - tr.r[:, :, a] for a, b in TRI.graph.edges], axis=2)
    phi = np.arctan2(d[:, 1], d[:, 0])
    return U.force_rel_to_n(M * L / 3.0 * (W**2 + 2.0 + 12.0 * np.cos(2.0 * phi)))


def test_rigid_triangle_over_a_rotation() -> None:
    # The spinning equilateral triangle keeps its spin and obeys the tension law at every output time;
    # 2e-6 relative covers the second-order gravity terms (~ L / L_H = 5e-7) the law neglects.
    W = 16.0
    tr = simulate(TRI, _state(W), _hold(), 2 * np.pi / (W - 1.0))
    assert tr.T_N == pytest.approx(_law(tr, W), rel=2e-6)
    assert tr.derived.spin_n == pytest.approx(W, rel=1e-8)
    assert tr.derived.drift.max() < 1e-10
    assert tr.first_slack_time is None
    # The least tension is searched inside every integrator step too, so it finds the law's minimum
    # (m L / 3)(W^2 - 10) to the law's own accuracy even though the output has only ~20 rows.
    assert tr.min_tension_N == pytest.approx(U.force_rel_to_n(M * 1000.0 / 3 * (W**2 - 10)), rel=2e-6)
    assert tr.T_N.size < 100


@pytest.mark.parametrize("factor", [1.01, 0.99])
def test_slack_threshold_sqrt10(factor: float) -> None:
    # docs/model.md section 6: the rigid triangle goes slack below W = sqrt(10). Over half a relative
    # rotation every tether passes phi = 90 deg, where the law's minimum (m L / 3)(W^2 - 10) is reached.
    W = np.sqrt(10.0) * factor
    tr = simulate(TRI, _state(W, phase=0.5), _hold(), 1.1 * np.pi / (W - 1.0))
    fine = tension_on_grid(tr, np.linspace(0.0, tr.t[-1], 2000))
    scale = U.force_rel_to_n(M * 1000.0 / 3.0 * W**2)
    expected_min = U.force_rel_to_n(M * 1000.0 / 3.0 * (W**2 - 10.0))
    assert fine.min() == pytest.approx(expected_min, abs=1e-4 * scale)
    if factor > 1.0:
        assert tr.first_slack_time is None
    else:
        ts = tr.first_slack_time
        assert ts is not None and 0.0 < ts < tr.t[-1]
        # At the event the simulated tension of some tether crosses zero (root found to integrator accuracy).
        assert np.abs(tension_on_grid(tr, np.array([ts]))).min() < 1e-8 * scale


def test_deployment_drift_and_cm() -> None:
    # Constraint drift below 1e-8 of the tether length over a 1 km -> 2 km cosine deployment
    # (seed regime: 16 n, 2 Hill units). The CM of the relative positions stays at the origin (the
    # equations conserve sum m_i r_i exactly; 1e-9 of the length bounds the integration error).
    W = 16.0
    reel = CosineReel(np.full(3, 1000.0), np.full(3, 2000.0), 2.0)
    tr = simulate(TRI, _state(W, normal=np.array([0.0, np.sin(0.087), np.cos(0.087)])), reel, 2.0)
    assert tr.derived.drift.max() < 1e-8
    cm = np.einsum("nis,s->ni", tr.r, np.array(TRI.masses_kg)) / (3 * M)
    assert np.abs(cm).max() < 1e-9 * 2000.0
    assert tr.l[-1] == pytest.approx([2000.0] * 3, rel=1e-12)
    # Angular momentum is nearly conserved (gravity-gradient torques are small at 16 n): W L^2 within 10 %.
    assert tr.derived.spin_n[-1] * 4.0 == pytest.approx(W, rel=0.1)


def test_free_space_limit_fast_spin() -> None:
    # docs/model.md section 6: for W >> 1 a symmetric deployment keeps W L^2 constant. Here an
    # isosceles triangle (sides 1000, 1300, 1300 m, axis tilted 11 deg) is scaled uniformly by 1.5 over
    # 20/W: its in-plane inertia is anisotropic, so gravity-gradient torques perturb the spin by
    # O(1/W^2) of it (tidal over centrifugal accelerations). Asserted: the deviation stays below
    # 10 / W^2 (measured about 5 / W^2) and shrinks as 1/W^2 between W = 100 and 300 (ratio 9,
    # accepted 6..12).
    sides = np.array([1000.0, 1300.0, 1300.0])
    normal = np.array([0.0, np.sin(0.2), np.cos(0.2)])
    dev = {}
    for W in (100.0, 300.0):
        reel = CosineReel(sides, 1.5 * sides, 20.0 / W)
        tr = simulate(TRI, triangle_state(TRI, sides, normal, 0.3, W, None, L2_STATE), reel, 20.0 / W)
        h = tr.derived.spin_n * tr.l[:, 0] ** 2
        dev[W] = np.abs(h / h[0] - 1.0).max()
        assert dev[W] < 10.0 / W**2
    assert 6.0 < dev[100.0] / dev[300.0] < 12.0


def test_equilateral_deployment_spin_changes_only_at_second_order() -> None:
    # An equilateral triangle of equal masses has isotropic in-plane inertia, so the tidal (first-order)
    # torque about its axis vanishes and W L^2 changes only through the second-order gravity terms c_i,
    # i.e. by O(L / L_H). Measured: 0.99 L_max / L_H at 6 n (1 -> 2 km, 2 Hill units), independent of rtol;
    # asserted below 3 L_max / L_H, and linear in L (doubling the lengths doubles it, within 5 %).
    dev = []
    for L in (1000.0, 2000.0):
        reel = CosineReel(np.full(3, L), np.full(3, 2.0 * L), 2.0)
        tr = simulate(TRI, _state(6.0, L=L), reel, 2.0)
        h = tr.derived.spin_n * tr.l[:, 0] ** 2
        dev.append(np.abs(h / h[0] - 1.0).max())
        assert dev[-1] < 3.0 * 2.0 * L / U.length_m
    assert dev[1] / dev[0] == pytest.approx(2.0, rel=0.05)


def test_constant_rate_stop_impulses() -> None:
    # Deployment at a constant rate: a positive stop impulse, lengths held afterwards with tiny drift.
    # Retrieval: the stop needs a push, so the tethers go slack at the stop time.
    rate = 200.0  # m per Hill time, stop after 0.5
    for l1, slack in ((1100.0, False), (900.0, True)):
        reel = ConstantRateReel(np.full(3, 1000.0), np.full(3, l1), rate)
        s0 = _state(16.0, rates=np.sign(l1 - 1000.0) * np.full(3, rate))
        tr = simulate(TRI, s0, reel, 0.8)
        assert len(tr.impulses) == 1 and tr.impulses[0].t == pytest.approx(0.5)
        assert np.all(tr.impulses[0].impulse_Ns < 0.0) == slack
        assert tr.derived.drift.max() < 1e-8
        assert (tr.first_slack_time == pytest.approx(0.5)) if slack else tr.first_slack_time is None
        after = tr.t > 0.5
        assert tr.l[after] == pytest.approx(np.full((after.sum(), 3), l1))
        # Two rows at the jump: the left limit (still reeling) then the right limit (held).
        jump = np.flatnonzero(tr.t == 0.5)
        assert jump.size == 2 and np.all(tr.ldot[jump[0]] != 0.0) and np.all(tr.ldot[jump[1]] == 0.0)


def test_start_impulse_when_rates_mismatch() -> None:
    # Starting a constant-rate reel from rest is an impulse at t = 0: a retrieval pulls (positive), a
    # deployment would have to push the satellites apart (negative: slack at t = 0).
    for l1, pulls in ((900.0, True), (1100.0, False)):
        reel = ConstantRateReel(np.full(3, 1000.0), np.full(3, l1), 200.0)
        tr = simulate(TRI, _state(16.0), reel, 0.2)
        assert tr.impulses and tr.impulses[0].t == 0.0
        assert np.all(tr.impulses[0].impulse_Ns > 0) == pulls
        assert (tr.first_slack_time is None) == pulls
        assert tr.derived.drift.max() < 1e-8


def test_degenerate_geometry_raises() -> None:
    r = np.array([[-1000.0, 0.0, 1000.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    s0 = InitialState(L2_STATE[:3], L2_STATE[3:], r, np.zeros((3, 3)))
    reel = CosineReel(np.array([1000.0, 2000.0, 1000.0]), np.array([1000.0, 2000.0, 1000.0]), 1.0)
    with pytest.raises(fm.DegenerateFormationError, match=r"t = 0 "):
        simulate(TRI, s0, reel, 0.1)


def test_fast_engineering_regime() -> None:
    # 1e-2 rad/s (about 5e4 n), 100 m -> 1 km in one hour: runs quickly with a tight drift.
    W = U.rate_to_hill(1e-2)
    T = U.time_to_hill(3600.0)
    reel = CosineReel(np.full(3, 100.0), np.full(3, 1000.0), T)
    start = time.perf_counter()
    tr = simulate(TRI, _state(W, L=100.0), reel, T)
    assert time.perf_counter() - start < 20.0
    assert tr.derived.drift.max() < 1e-8
    assert tr.first_slack_time is None
    h = tr.derived.spin_n * tr.l[:, 0] ** 2
    assert np.abs(h / h[0] - 1.0).max() < 1e-6


def test_dense_sample_and_grid_tensions() -> None:
    W = 10.0
    reel = CosineReel(np.full(3, 1000.0), np.full(3, 1300.0), 0.5)
    t_eval = np.linspace(0.0, 0.6, 31)
    tr = simulate(TRI, _state(W), reel, 0.6, t_eval=t_eval)
    assert tr.t == pytest.approx(t_eval)
    s = tr.sample(t_eval)
    assert s.r == pytest.approx(tr.r, rel=1e-14, abs=1e-9)
    assert tension_on_grid(tr, t_eval) == pytest.approx(tr.T_N, rel=1e-12)
    one = tr.sample(0.25)
    assert one.R.shape == (3,) and one.r.shape == (3, 3)


def test_piecewise_replay_of_a_mesh() -> None:
    # A collocation-like replay: piecewise constant lddot on 40 intervals (lengths and rates exact
    # antiderivatives); breakpoints split the integration, so the drift stays below 1e-8.
    cos = CosineReel(np.full(3, 1000.0), np.full(3, 1500.0), 1.0)
    breaks = np.linspace(0.0, 1.0, 41)
    mid = 0.5 * (breaks[1:] + breaks[:-1])
    acc = PPoly(cos.profile(mid)[2].T[None, :, :].transpose(0, 2, 1), breaks)
    reel = PiecewisePolynomialReel(acc, np.full(3, 1000.0), np.zeros(3))
    tr = simulate(TRI, _state(12.0), reel, 1.0)
    assert tr.derived.drift.max() < 1e-8
    # Each of the 39 inner mesh points, where lddot jumps, appears twice (left limit first).
    twice = np.flatnonzero(np.diff(tr.t) == 0.0)
    assert tr.t[twice] == pytest.approx(breaks[1:-1])
    assert np.all(tr.lddot[twice] == acc(np.nextafter(breaks[1:-1], 0.0)))
    assert tr.l[-1] == pytest.approx(cos.profile(1.0)[0], rel=1e-3)


def test_station_keeping_moves_only_the_cm() -> None:
    # A constant u_sk displaces the CM from L2 by the linearised response
    # delta(t) = int_0^t exp(A (t - s)) [0; u] ds (A the L2 linearisation of docs/model.md section 3,
    # exact via the exponential of the augmented matrix); |delta| ~ 1e-7 keeps the nonlinear terms
    # ~1e-14. Relative 1e-3 is the CM integration error (~1e-11) against delta. The relative motion
    # changes only through G(R), by a fraction of order |delta| of the formation size.
    from scipy.linalg import expm

    u = np.array([1e-4, -2e-4, 3e-4])
    t1 = 0.05
    s0 = _state(16.0)
    base = simulate(TRI, s0, _hold(), t1, t_eval=np.array([0.0, t1]))
    push = simulate(TRI, s0, _hold(), t1, usk=lambda t: u, t_eval=np.array([0.0, t1]))
    aug = np.zeros((7, 7))
    aug[:6, :6] = hill.linearisation_l2()
    aug[3:6, 6] = u
    delta = (expm(aug * t1) @ np.eye(7)[:, 6])[:3]
    assert push.R[-1] - base.R[-1] == pytest.approx(delta, rel=1e-3)
    assert np.abs(push.r[-1] - base.r[-1]).max() < 10.0 * np.abs(delta).max() * 1000.0
    assert push.usk[-1] == pytest.approx(u)


# ----- independent re-implementation of docs/model.md sections 3 to 5 (cross-check only, plain NumPy) -----

def _ref_rhs(y: np.ndarray, masses: np.ndarray, edges, l, ld, ldd, usk, w) -> np.ndarray:
    S = masses.size
    L = U.length_m
    R, V = y[0:3], y[3:6]
    r = y[6:6 + 3 * S].reshape(S, 3).T
    v = y[6 + 3 * S:].reshape(S, 3).T
    rn = np.linalg.norm(R)
    grad = np.array([3 * R[0] - R[0] / rn**3, -R[1] / rn**3, -R[2] - R[2] / rn**3])
    G = np.diag([3.0, 0.0, -1.0]) + (3.0 * np.outer(R, R) - rn**2 * np.eye(3)) / rn**5
    # Third derivative of 1/r:
    #   d_ijk = -15 x_i x_j x_k / r^7 + 3 (delta_ij x_k + delta_ik x_j + delta_jk x_i) / r^5.
    eye = np.eye(3)
    D3 = (-15.0 * np.einsum("i,j,k->ijk", R, R, R) / rn**7
          + 3.0 * (np.einsum("ij,k->ijk", eye, R) + np.einsum("ik,j->ijk", eye, R)
                   + np.einsum("jk,i->ijk", eye, R)) / rn**5)
    rho = r / L
    q = np.einsum("ijk,js,ks->is", D3, rho, rho)
    qbar = q @ masses / masses.sum()
    c = 0.5 * L * (q - qbar[:, None])
    cor = lambda x: np.array([-2 * x[1], 2 * x[0], 0.0])  # noqa: E731
    f = np.column_stack([G @ r[:, i] - cor(v[:, i]) + c[:, i] + w[:, i] for i in range(S)])
    K = len(edges)
    e = np.column_stack([(r[:, b] - r[:, a]) / np.linalg.norm(r[:, b] - r[:, a]) for a, b in edges])
    A, bb = np.zeros((K, K)), np.zeros(K)
    for k, (a, b) in enumerate(edges):
        d = r[:, b] - r[:, a]
        for j, (aj, bj) in enumerate(edges):
            # acceleration of satellite i from tether j: T_j s_ij e_j / m_i with s = +1 at a_j, -1 at b_j.
            s_b = (b == aj) - (b == bj)
            s_a = (a == aj) - (a == bj)
            A[k, j] = d @ e[:, j] * (s_b / masses[b] - s_a / masses[a])
        dv = v[:, b] - v[:, a]
        bb[k] = l[k] * ldd[k] + ld[k] ** 2 - dv @ dv - d @ (f[:, b] - f[:, a])
    T = np.linalg.solve(A, bb)
    acc = f.copy()
    for j, (aj, bj) in enumerate(edges):
        acc[:, aj] += T[j] * e[:, j] / masses[aj]
        acc[:, bj] -= T[j] * e[:, j] / masses[bj]
    Racc = grad - cor(V) + 0.5 * qbar + usk
    return np.concatenate([V, Racc, v.T.ravel(), acc.T.ravel()])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rhs_matches_independent_implementation(seed: int) -> None:
    # Agreement to 1e-12 relative per block (rounding of a few hundred operations on O(1) terms).
    rng = np.random.default_rng(seed)
    masses = rng.uniform(50.0, 200.0, 3)
    F = fm.Formation(tuple(masses), fm.TetherGraph.triangle())
    n = rng.normal(size=3)
    r = fm.triangle_positions(F, tuple(rng.uniform(800.0, 1200.0, 3)), n, rng.uniform(0, 6))
    v = fm.consistent_velocities(F, r, n, 10.0, rng.normal(size=3)) + rng.normal(scale=5.0, size=(3, 3))
    R = np.array([hill.L2_X, 0, 0]) + rng.normal(scale=0.05, size=3)
    V = rng.normal(scale=0.05, size=3)
    l, ld, ldd = rng.uniform(800, 1200, 3), rng.normal(size=3), rng.normal(size=3)
    usk = rng.normal(scale=1e-5, size=3)
    w = rng.normal(scale=1e-2, size=(3, 3))
    w -= (w @ masses / masses.sum())[:, None]
    reel = PiecewisePolynomialReel([PPoly(np.array([[x]]), np.array([0.0, 1.0])) for x in ldd], l, ld)
    ev = Evaluator(F, reel, lambda t: usk, lambda t: w, 1e10)
    y = pack_state(R, V, r, v)
    got = ev.rhs(0.0, y, 0.0)
    ref = _ref_rhs(y, masses, F.graph.edges, l, ld, ldd, usk, w)
    for sl in (slice(0, 3), slice(3, 6), slice(6, 15), slice(15, 24)):
        assert np.abs(got[sl] - ref[sl]).max() <= 1e-12 * np.abs(ref[sl]).max()


def test_initial_state_from_problem() -> None:
    # bench-planar-deploy (problems/bench-planar-deploy.toml): CM at L2, side 1000 m, vertices at the
    # circumradius, inertial 11 n.
    from planner.problem.files import load_problem
    from planner.problem.initial import initial_state

    problem = load_problem("bench-planar-deploy")
    s0 = initial_state(problem, StationaryPoint())
    F = problem.formation.formation(problem.units)
    assert s0.R == pytest.approx([hill.L2_X, 0.0, 0.0]) and s0.V == pytest.approx([0.0, 0.0, 0.0])
    d = np.column_stack([s0.r[:, b] - s0.r[:, a] for a, b in F.graph.edges])
    assert np.linalg.norm(d, axis=0) == pytest.approx(problem.formation.initial_lengths_m, rel=1e-14)
    assert np.linalg.norm(s0.r, axis=0) == pytest.approx([1000.0 / np.sqrt(3.0)] * 3, rel=1e-14)
    tr = simulate(F, s0, _hold(), 0.01, t_eval=np.array([0.0]))
    assert tr.derived.spin_n[0] == pytest.approx(U.rate_to_hill(problem.formation.spin_rate_radps), rel=1e-12)


def test_piecewise_station_keeping_with_breakpoints() -> None:
    # u_sk jumps at t = 0.05; with the jump declared as a breakpoint both sides are integrated exactly:
    # the CM displacement matches the linearised L2 response (augmented matrix exponentials), rel 1e-3.
    from scipy.linalg import expm

    u1, u2 = np.array([1e-4, 0.0, -1e-4]), np.array([-2e-4, 1e-4, 0.0])
    usk = lambda t: u1 if t < 0.05 else u2  # noqa: E731
    s0 = _state(16.0)
    t_out = np.array([0.0, 0.1])
    base = simulate(TRI, s0, _hold(), 0.1, t_eval=t_out)
    push = simulate(TRI, s0, _hold(), 0.1, usk=usk, t_eval=t_out, breakpoints=(0.05,))

    def step(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        aug = np.zeros((7, 7))
        aug[:6, :6] = hill.linearisation_l2()
        aug[3:6, 6] = u
        return (expm(aug * dt) @ np.append(x, 1.0))[:6]

    delta = step(step(np.zeros(6), u1, 0.05), u2, 0.05)[:3]
    assert push.R[-1] - base.R[-1] == pytest.approx(delta, rel=1e-3)


def test_any_tether_graph() -> None:
    # Four satellites joined by six tethers (a flattened tetrahedron, rigid in 3D) spinning fast about
    # its axis of largest inertia: the simulator handles K = 6, keeps the constraints and sum m_i r_i = 0,
    # and conserves the magnitude of the angular momentum up to the O(1/W^2) tidal torques.
    masses = (100.0, 80.0, 120.0, 90.0)
    edges = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    F = fm.Formation(masses, fm.TetherGraph(4, edges))
    r = np.array([[600.0, -300.0, -300.0, 0.0], [0.0, 520.0, -520.0, 0.0], [-50.0, -50.0, -50.0, 150.0]])
    m = np.array(masses)
    r -= (r @ m / m.sum())[:, None]
    inertia = sum(mi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for mi, ri in zip(m, r.T, strict=True))
    axis = np.linalg.eigh(inertia)[1][:, -1]
    W = 100.0
    v = fm.consistent_velocities(F, r, axis, W)
    lengths = np.array([np.linalg.norm(r[:, b] - r[:, a]) for a, b in edges])
    s0 = InitialState(L2_STATE[:3], L2_STATE[3:], r, v)
    tr = simulate(F, s0, CosineReel(lengths, lengths, 1e-9), 0.1)
    assert tr.T_N.shape[1] == 6  # some of these tethers are in compression (allowed in the model, flagged)
    assert tr.first_slack_time == 0.0 and np.any(tr.T_N[0] < 0.0)
    assert tr.derived.drift.max() < 1e-9
    assert np.abs(np.einsum("nis,s->ni", tr.r, m)).max() < 1e-9 * m.sum() * 600.0
    # |h| (the Hill-frame components of the inertial vector turn with the frame, its magnitude does not).
    h = np.linalg.norm(tr.derived.angular_momentum, axis=1)
    assert np.abs(h / h[0] - 1.0).max() < 2.0 / W**2  # measured 0.4 / W^2


def test_overbraced_planar_graph_is_degenerate() -> None:
    # A planar square with both diagonals has six length constraints but only five independent in-plane
    # ones: the tension system is singular, which must be an error naming the time, not a NaN.
    F = fm.Formation((100.0,) * 4, fm.TetherGraph(4, ((0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3))))
    r = 500.0 * np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0], [0.0, 0.0, 0.0, 0.0]])
    v = fm.consistent_velocities(F, r, Z, 10.0)
    lengths = np.array([np.linalg.norm(r[:, b] - r[:, a]) for a, b in F.graph.edges])
    with pytest.raises(fm.DegenerateFormationError, match="degenerate at t = 0"):
        simulate(F, InitialState(L2_STATE[:3], L2_STATE[3:], r, v), CosineReel(lengths, lengths, 1.0), 0.1)


def test_terminal_user_event_ends_the_run() -> None:
    def reach(t: float, y: np.ndarray) -> float:
        return t - 0.1

    reach.terminal = True  # type: ignore[attr-defined]
    tr = simulate(TRI, _state(10.0), _hold(), 0.5, events=[reach])
    assert tr.t[-1] == pytest.approx(0.1, abs=1e-12)
    assert tr.event_times[0] == pytest.approx([0.1], abs=1e-12)
