"""Transcription structure: dimensions, ordering, and exactness of the collocation residual."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from planner.errors import InputError
from planner.physics import formation as fm
from planner.physics.rigid_spin import PSI_SAMPLES
from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.transcription import radau as co
from planner.transcription.nlp import Transcription


def _build(n: int = 4, d: int = 3, **kw: object) -> Transcription:
    p = load_problem("bench-planar-deploy")
    ref = reference_orbit(p.orbit, p.units)
    return Transcription(p, initial_state(p, ref), ref, intervals=n, degree=d, **kw)


@pytest.mark.parametrize(("n", "d"), [(3, 2), (4, 3), (2, 5)])
def test_dimensions(n: int, d: int) -> None:
    tr = _build(n, d, check_points=0)
    # Bench: CM held at L2, so a node has 6 S + 2 K = 24 states, 3 controls, 3 tensions; the
    # NLP carries 14 of the states: the CM relation eliminates one satellite's position and
    # velocity (6) and the planar motion the z and vz of the other two (4).
    nx, nu, nz = 24, 3, 3
    assert (tr.layout.nx, tr.layout.nu, tr.layout.nz) == (nx, nu, nz)
    full = _build(n, d, check_points=0, reduce=False)
    assert (tr.nxd, full.nxd) == (14, nx)
    for t, k in ((tr, 14), (full, nx)):
        assert t.nw == k + n * d * (k + nu + nz)
        # Per collocation point: dynamics, A T = b and three triangle inequalities.
        assert t.ng == n * d * (k + 3 + 3)
        assert t.nlp["g"].numel() == t.ng and t.lbg.size == t.ng == len(t.g_family)
    nx = tr.nxd
    explicit = _build(n, d, explicit_starts=True, check_points=0)
    assert explicit.nw == n * nx + n * d * (nx + nu + nz)
    assert explicit.ng == tr.ng + (n - 1) * nx
    # Check points (default: the interval start and one point in each of the d gaps): the
    # tensions as variables (the state there is interpolated); rows: A T = b, reel-rate bound.
    checked = _build(n, d)
    m = 1 + d
    assert [s.size for s in checked.check_sets] == [m] * n
    assert checked.nw == tr.nw + n * m * nz
    assert checked.ng == tr.ng + n * m * (3 + 3)


def test_stage_by_stage_ordering() -> None:
    tr = _build(4, 3)
    firsts = [tr.ix[i, 1].min() for i in range(tr.N)]
    lasts = [max(tr.ix[i, -1].max(), tr.iz[i, -1].max(), tr.izc[i].max()) for i in range(tr.N)]
    assert all(lasts[i] < firsts[i + 1] for i in range(tr.N - 1))
    nodes = [node[0] for node in tr.g_node]
    assert nodes == sorted(nodes)


def test_bounds_fix_initial_state_and_final_lengths() -> None:
    tr = _build(4, 3)
    np.testing.assert_array_equal(tr.lbx[tr.ix[0, 0]], tr.ubx[tr.ix[0, 0]])
    sl = tr.node_slices()
    assert set(sl) == {"l", "ldot"}  # r and v are reduced (planar, CM relation)
    last = tr.ix[-1, -1]
    np.testing.assert_allclose(tr.lbx[last[sl["l"]]] * tr.scales.length_m, [2000.0] * 3)
    np.testing.assert_allclose(tr.ubx[last[sl["ldot"]]], [0.0] * 3)
    # The floor with the tension margin (tests/transcription/test_margins.py), capped on 4 intervals.
    assert tr.tension_margin_N == pytest.approx(0.05 * tr.problem.bounds.tension_min_N, rel=1e-12)
    floor_rel = tr.problem.units.force_n_to_rel(tr.problem.bounds.tension_min_N + tr.tension_margin_N)
    np.testing.assert_allclose(tr.lbx[tr.iz] * tr.scales.tension, floor_rel)


def _residual_function(tr: Transcription) -> ca.Function:
    return ca.Function("g", [tr.nlp["x"]], [tr.nlp["g"]])


@pytest.mark.parametrize("reduce", [True, False])
def test_collocation_residual_is_exact_for_polynomial_states(reduce: bool) -> None:
    """On a degree-d polynomial state trajectory the residual equals h (p'(t_j) - c f) / x_ref
    (on the decision coordinates, the full state being their expansion)."""
    n, d = 3, 3
    tr = _build(n, d, check_points=0, reduce=reduce)
    rng = np.random.default_rng(1)
    nx = tr.layout.nx
    coef = rng.normal(size=(d + 1, nx)) * tr.layout.x_scale
    x0 = tr.x_initial * tr.layout.x_scale
    coef[0] = x0  # p(0) is the fixed initial state
    coef = tr.reduction.expand_array(coef[:, tr.reduction.keep])  # a motion of the reduced state
    tau_f = tr.tau_nominal
    t_nodes = tr.node_fractions() * tau_f  # tau units; t_ref is 1/n here, so tau = Hill time
    poly = lambda t: sum(coef[k] * t**k for k in range(d + 1))  # noqa: E731
    dpoly = lambda t: sum(k * coef[k] * t ** (k - 1) for k in range(1, d + 1))  # noqa: E731
    X = np.stack([[poly(t) for t in row] for row in t_nodes])
    U = rng.normal(size=(n, d, tr.layout.nu)) * tr.layout.u_scale
    Z = rng.normal(size=(n, d, tr.layout.nz)) * tr.layout.z_scale
    w = tr.pack(X, U, Z)
    g = np.asarray(_residual_function(tr)(w)).ravel()
    q_sym = [ca.SX.sym(s, k) for s, k in (("x", nx), ("u", tr.layout.nu), ("z", tr.layout.nz), ("R", 3))]
    q = tr.model.unpack(q_sym[0], q_sym[1], q_sym[2], q_sym[3])
    rhs = ca.Function("f", q_sym, [tr.model.rhs(q, q_sym[3], 0.0)])
    R_l2 = tr.reference.state(0.0)[0:3]
    h = tau_f / n
    keep, nxd = tr.reduction.keep, tr.nxd
    np.testing.assert_allclose(tr.unpack(w)[0], X, rtol=1e-14, atol=1e-12)
    rows_per_point = nxd + 3 + 3
    for i in range(n):
        for j in range(1, d + 1):
            start = (i * d + (j - 1)) * rows_per_point
            xs = tr.reduction.expand_array(w[tr.ix[i, j]])
            f = np.asarray(rhs(xs, w[tr.iu[i, j - 1]], w[tr.iz[i, j - 1]], R_l2)).ravel()
            expected = (h * (dpoly(t_nodes[i, j]) - tr.scales.t_ref_hill * f) / tr.layout.x_scale)[keep]
            # Differentiation of a degree-d polynomial is exact up to round-off of O(1e3) values.
            np.testing.assert_allclose(g[start:start + nxd], expected, atol=1e-9 * np.abs(expected).max())


def test_residual_vanishes_on_exact_reel_kinematics() -> None:
    """Quadratic lengths with constant reel acceleration satisfy the l, ldot rows exactly."""
    n, d = 4, 3
    tr = _build(n, d, check_points=0)
    sl = tr.layout.slices()
    a = 37.0  # m per Hill time^2, any constant
    t = tr.node_fractions() * tr.tau_nominal
    X = np.tile(tr.x_initial * tr.layout.x_scale, (n, d + 1, 1))
    X[..., sl["l"]] = (1000.0 + 0.5 * a * t**2)[..., None]
    X[..., sl["ldot"]] = (a * t)[..., None]
    U = np.full((n, d, tr.layout.nu), a)
    Z = np.ones((n, d, tr.layout.nz))
    g = np.asarray(_residual_function(tr)(tr.pack(X, U, Z))).ravel()
    rows_per_point = tr.nxd + 6
    dec = tr.node_slices()
    for p in range(n * d):
        block = g[p * rows_per_point:p * rows_per_point + tr.nxd]
        np.testing.assert_allclose(block[dec["l"]], [0.0] * 3, atol=1e-12)
        np.testing.assert_allclose(block[dec["ldot"]], [0.0] * 3, atol=1e-12)


def test_quadrature_weights_in_objective() -> None:
    """Reel-effort term alone on constant controls: J = w_reel K (a / a_ref)^2 tau_f."""
    tr = _build(4, 3)
    p = dataclasses.replace(tr.problem, objective=dataclasses.replace(tr.problem.objective, libration=0.0))
    ref = reference_orbit(p.orbit, p.units)
    tr2 = Transcription(p, initial_state(p, ref), ref, intervals=4, degree=3)
    a = 2.5 * tr2.scales.accel
    X = np.tile(tr2.x_initial * tr2.layout.x_scale, (4, 4, 1))
    U = np.full((4, 3, 3), a)
    J = float(ca.Function("J", [tr2.nlp["x"]], [tr2.nlp["f"]])(tr2.pack(X, U, np.ones((4, 3, 3)))))
    assert J == pytest.approx(0.01 * 3 * 2.5**2 * 2.0, rel=1e-12)
    assert co.quadrature_weights(3).sum() == pytest.approx(1.0)


@pytest.mark.parametrize("spin_n", [11.0, 4.0])
def test_taut_after_stop_matches_rigid_triangle_law(spin_n: float) -> None:
    """Equilateral triangle at L2 in the ecliptic, inertial spin W, reels stopped.

    docs/model.md section 6: T = (m L / 3)(W^2 + 2 + 12 cos 2 phi) n^2, so the minimum over the
    orientation is (m L / 3)(W^2 - 10); negative below W = sqrt(10) (slack at some orientation).
    """
    p = load_problem("bench-planar-deploy")
    spin = dataclasses.replace(p.formation, spin_rate_radps=spin_n * p.units.n_radps)
    p = dataclasses.replace(p, final=dataclasses.replace(p.final, taut_after_stop=True), formation=spin)
    ref = reference_orbit(p.orbit, p.units)
    ini = initial_state(p, ref)
    tr = Transcription(p, ini, ref, intervals=2, degree=2)
    names = tr.model.taut_after_stop_names()
    # CM fixed at L2 (no orbit to sample): one CM position, PSI_SAMPLES azimuths, three tethers.
    assert names == [f"taut after stop on tether {k}" for k in (1, 2, 3)] * PSI_SAMPLES
    assert tr.g_family[-len(names):] == names
    xs = ca.SX.sym("xs", tr.layout.nx)
    fn = ca.Function("taut", [xs], [tr.model.taut_after_stop(xs, ca.DM(ref.state(0.0)[0:3]))])
    got = np.asarray(fn(tr.x_initial)).ravel() * tr.scales.tension
    expected = 100.0 * 1000.0 / 3.0 * (spin_n**2 - 10.0)
    # The law neglects the third-order gravity terms (relative size l / L_H ~ 5e-7).
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6 * 100.0 * 1000.0 * spin_n**2)


def test_check_points_hold_the_tensions_of_the_polynomials() -> None:
    """pack() fills the check-point tensions so that their rows vanish, and the
    check tensions are A^-1 b of the interpolated state and control (planner.physics.formation)."""
    n, d = 3, 3
    tr = _build(n, d)
    rng = np.random.default_rng(2)
    X = np.tile(tr.x_initial * tr.layout.x_scale, (n, d + 1, 1))
    X = X * (1.0 + 1e-3 * rng.normal(size=X.shape))
    U = rng.normal(size=(n, d, tr.layout.nu)) * tr.layout.u_scale
    w = tr.pack(X, U, np.ones((n, d, tr.layout.nz)))
    g = np.asarray(_residual_function(tr)(w)).ravel()
    rows = [k for k, fam in enumerate(tr.g_family)
            if fam.endswith("between nodes") and fam.startswith("tether constraint")]
    assert len(rows) == n * (1 + d) * 3
    assert not any(fam.startswith("state polynomial") for fam in tr.g_family)
    # Residuals of O(1) scaled quantities: round-off only.
    np.testing.assert_allclose(g[rows], 0.0, atol=1e-9)
    # The first check point of an interval is its start: the state there is X[i, 0] itself.
    np.testing.assert_allclose(tr.check_states[1][0], np.eye(d + 1)[0], atol=1e-13)
    assert set(tr.x_family[k] for k in np.concatenate(tr.izc).ravel()) == {
        f"tension floor on tether {k} between nodes" for k in (1, 2, 3)}
    np.testing.assert_array_equal(tr.lbx[np.asarray(tr.izc)], tr.lbx[tr.iz[:, :1]].repeat(1 + d, axis=1))


def test_no_check_points_with_a_tracked_cm() -> None:
    """check_points=0 on a problem whose CM is a decision variable (no reference samples needed)."""
    p = load_problem("deploy")
    ref = reference_orbit(p.orbit, p.units)
    tr = Transcription(p, initial_state(p, ref), ref, intervals=2, degree=3, check_points=0)
    assert tr.checked.size == 0 and tr.izc == []
    assert not any(f.endswith("between nodes") for f in tr.g_family)


def test_per_interval_extra_and_hull_check_points() -> None:
    """Check-point counts per interval, extra positions and the hull points: each adds its state
    copy and tensions, pack() satisfies their rows, and the hull point bounds the control's
    middle Bernstein coefficient, not its value."""
    n, d = 3, 3
    base = _build(n, d, check_points=0)
    nz = base.layout.nz
    tr = _build(n, d, check_points=[0, 1, 2], extra_checks=[[0.3], [], [0.5, 0.9]], hull_checks=True)
    sizes = [s.size for s in tr.check_sets]
    # Interval 0: the extra point and the hull point; 1: 1 + d and the hull; 2: 1 + 2 d, 2 extra, hull.
    assert sizes == [2, 1 + d + 1, 1 + 2 * d + 2 + 1]
    assert tr.nw == base.nw + sum(sizes) * nz
    np.testing.assert_array_equal(tr.check_counts, [0, 1, 2])
    rng = np.random.default_rng(3)
    X = np.tile(tr.x_initial * tr.layout.x_scale, (n, d + 1, 1))
    X = X * (1.0 + 1e-3 * rng.normal(size=X.shape))
    U = rng.normal(size=(n, d, tr.layout.nu)) * tr.layout.u_scale
    w = tr.pack(X, U, np.ones((n, d, nz)))
    g = np.asarray(_residual_function(tr)(w)).ravel()
    rows = [k for k, fam in enumerate(tr.g_family)
            if fam.startswith("tether constraint") and fam.endswith("between nodes")]
    np.testing.assert_allclose(g[rows], 0.0, atol=1e-9)
    # The last check point of each interval is the hull point at s = 1/2, whose control is the
    # Bernstein coefficient 2 p(1/2) - (p(0) + p(1)) / 2 of the quadratic control polynomial.
    assert all(s[-1] == 0.5 for s in tr.check_sets)
    ui = w[tr.iu[2]]
    p0, ph, p1 = co.control_interpolation_matrix(d, np.array([0.0, 0.5, 1.0])) @ ui
    np.testing.assert_allclose(tr.check_controls[-1][-1] @ ui, 2 * ph - 0.5 * (p0 + p1), rtol=1e-12)


@pytest.mark.parametrize("bad", [{"check_points": [1, 1]}, {"check_points": -1},
                                 {"extra_checks": [[0.5], [], []]}, {"extra_checks": [[], [1.0], [], []]}])
def test_bad_check_point_layouts_are_input_errors(bad: dict) -> None:
    with pytest.raises(InputError, match="check_points|extra_checks"):
        _build(4, 3, **bad)


def test_free_time_with_a_tracked_cm_carries_check_state_copies() -> None:
    """Free final time with a tracked CM keeps a state copy per check point, tied by
    interpolation rows that pack() satisfies (a pure SX graph: the reference is an SX series);
    the other problems substitute the interpolated state."""
    p = load_problem("deploy-min-time")
    ref = reference_orbit(p.orbit, p.units)
    n, d = 2, 3
    # Without the problem's hull points: m = 1 + d check points per interval.
    tr = Transcription(p, initial_state(p, ref), ref, intervals=n, degree=d, hull_checks=False)
    plain = Transcription(p, initial_state(p, ref), ref, intervals=n, degree=d, check_points=0,
                          hull_checks=False)
    assert isinstance(tr.nlp["x"], ca.SX) and not tr.mx_graph
    assert tr.check_copies and not _build(2, 3).check_copies
    m, nx, nz = 1 + d, tr.nxd, tr.layout.nz
    assert tr.nw == plain.nw + n * m * (nx + nz)
    X = np.tile(tr.x_initial * tr.layout.x_scale, (n, d + 1, 1))
    X = X * (1.0 + 1e-3 * np.random.default_rng(4).normal(size=X.shape))
    w = tr.pack(X, np.zeros((n, d, tr.layout.nu)), np.ones((n, d, nz)))
    g = np.asarray(_residual_function(tr)(w)).ravel()
    rows = [k for k, fam in enumerate(tr.g_family) if fam.startswith("state polynomial at a check point")
            or (fam.startswith("tether constraint") and fam.endswith("between nodes"))]
    assert len(rows) == n * m * (nx + 3)
    np.testing.assert_allclose(g[rows], 0.0, atol=1e-9)
    np.testing.assert_allclose(w[tr.ixc[1][0]], w[tr.ix[1, 0]], rtol=1e-13)


@pytest.mark.parametrize(("side_m", "spin_n", "expected"), [
    (2000.0, 11.0 / 4.0, 0.0),          # reeled out to twice the side at the torque-free spin
    (2000.0, 11.0, (11.0 - 2.75)**2 / 11.0**2),  # the same lengths still at the initial spin
    (1000.0, 11.0, 0.0),                # the initial state
])
def test_spin_deviation_is_measured_from_the_torque_free_spin(side_m: float, spin_n: float,
                                                              expected: float) -> None:
    """``((W - W_0 I_0 / I) / W_0)^2`` (docs/model.md section 11.5): for an equilateral triangle of
    equal masses ``I = m L^2`` about its normal (``3 m (L / sqrt 3)^2``), so doubling the side
    leaves the torque-free spin at a quarter of the initial 11 n, and costs nothing there."""
    p = load_problem("bench-planar-deploy")
    p = dataclasses.replace(p, objective=dataclasses.replace(p.objective, libration=0.0, reel_effort=0.0,
                                                             spin_deviation=1.0))
    ref = reference_orbit(p.orbit, p.units)
    tr = Transcription(p, initial_state(p, ref), ref, intervals=2, degree=2)
    assert tr.model.spin_inertia0 == pytest.approx(100.0 * 1000.0**2, rel=1e-12)
    f = p.formation.formation(p.units)
    r = fm.triangle_positions(f, (side_m,) * 3, np.array([0.0, 0.0, 1.0]), 0.3)
    v = fm.consistent_velocities(f, r, np.array([0.0, 0.0, 1.0]), spin_n)
    lay = tr.layout
    x = np.concatenate([r.T.ravel(), v.T.ravel(), np.full(3, side_m), np.zeros(3)])
    q = tr.model.unpack(ca.DM(x / lay.x_scale), ca.DM.zeros(lay.nu), ca.DM.zeros(lay.nz),
                        ca.DM(ref.state(0.0)[0:3]))
    got = float(ca.evalf(tr.model.integrand(q, ca.DM(0.0))))
    assert got == pytest.approx(expected, abs=1e-12)
