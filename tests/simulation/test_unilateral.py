"""Unilateral tethers: rigid limit, slack at the rigid zero crossing, free flight, impacts, invariants."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from planner.errors import InputError
from planner.physics import formation as fm
from planner.physics.constants import DEFAULT_UNITS
from planner.problem.initial import InitialState, StationaryPoint, triangle_state
from planner.problem.reels import ConstantRateReel, CosineReel
from planner.simulation.simulator import simulate, tension_on_grid

U = DEFAULT_UNITS
M = 100.0
TRI = fm.Formation((M, M, M), fm.TetherGraph.triangle())
L2_STATE = StationaryPoint().state(0.0)
Z = np.array([0.0, 0.0, 1.0])
# Hill's tidal matrix at L2 (docs/model.md section 3): G = diag(9, -3, -4) with the frame's centrifugal part.
G_L2 = np.diag([9.0, -3.0, -4.0])


def _hold(L: float) -> CosineReel:
    return CosineReel(np.full(3, L), np.full(3, L), 1e-9)


def _state(W: float, L: float = 1000.0, phase: float = 0.3, rates=None) -> InitialState:
    return triangle_state(TRI, (L, L, L), Z, phase, W, rates, L2_STATE)


def _pair(m_a: float, m_b: float, separation_m: float, radial: float, tangential: float) -> tuple:
    """Two satellites on the x axis about their CM at L2, moving apart at ``radial`` and across at
    ``tangential`` (m per Hill time, relative velocity)."""
    F = fm.Formation((m_a, m_b), fm.TetherGraph(2, ((0, 1),)))
    d = np.array([separation_m, 0.0, 0.0])
    dv = np.array([radial, tangential, 0.0])
    mt = m_a + m_b
    r = np.column_stack([-m_b / mt * d, m_a / mt * d])
    v = np.column_stack([-m_b / mt * dv, m_a / mt * dv])
    return F, InitialState(L2_STATE[:3], L2_STATE[3:], r, v)


def _resting_impulse_bound(s0: InitialState, mass_kg: float) -> float:
    """N s: the largest hold impulse of a recoil slower than the resting speed (docs/model.md section 16:
    10 sqrt(10 rtol) times the speed scale, the larger of the fastest satellite speed and the formation
    size, section 10) on a tether whose two ends together weigh at most ``mass_kg``."""
    size = np.linalg.norm(s0.r, axis=0).max()
    speed = max(np.linalg.norm(s0.v, axis=0).max(), size)
    return U.n_radps * mass_kg * 10.0 * np.sqrt(10.0 * 1e-10) * speed


def _check_impulses(rec, s0: InitialState, mass_kg: float) -> None:
    # Re-tautening impulses pull; the only other impulses here are resting holds (a recoil slower than the
    # resting speed held at the length), which may push a little.
    for imp in rec.impulses:
        bound = _resting_impulse_bound(s0, mass_kg)
        assert imp.impulse_Ns > 0.0 if imp.retaut else abs(imp.impulse_Ns) <= bound


def _inertial_v(tr, i: int) -> np.ndarray:
    # Inertial velocities about the CM: v + z x r (docs/model.md section 7).
    r, v = tr.r[i], tr.v[i]
    return v + np.cross(Z, r.T).T


def _momenta(tr, i: int, masses: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    vi = _inertial_v(tr, i)
    p = vi @ masses
    h = np.sum(masses * np.cross(tr.r[i].T, vi.T).T, axis=1)
    ke = 0.5 * float(np.sum(masses * np.sum(vi**2, axis=0)))
    return p, h, ke


def test_never_slack_equals_rigid() -> None:
    # A deployment at 10 n stays far above the slack threshold: the unilateral run is the rigid run to the
    # integration tolerance (rtol 1e-10 on km-sized states; 1e-7 m and 1e-8 relative tension allow for the
    # events' step splitting).
    reel = CosineReel(np.full(3, 1000.0), np.full(3, 1300.0), 0.5)
    t_eval = np.linspace(0.0, 0.6, 31)
    rigid = simulate(TRI, _state(10.0), reel, 0.6, t_eval=t_eval)
    uni = simulate(TRI, _state(10.0), reel, 0.6, t_eval=t_eval, tethers="unilateral")
    assert np.abs(uni.r - rigid.r).max() < 1e-7
    assert np.abs(uni.v - rigid.v).max() < 1e-7 * np.abs(rigid.v).max()
    assert uni.T_N == pytest.approx(rigid.T_N, rel=1e-8)
    assert uni.unilateral is not None and uni.unilateral.slack_intervals == ((), (), ())
    assert uni.first_slack_time is None and uni.unilateral.impulses == ()
    assert rigid.unilateral is None


def test_goes_slack_at_the_rigid_zero_crossing() -> None:
    # docs/model.md section 6: a rigid equilateral triangle's tether at angle phi from +x carries
    # T = (m L / 3)(W^2 + 2 + 12 cos 2 phi), and phi turns at the relative rate W - 1. Below sqrt(10) the
    # first zero of T is the analytic slack time (the law holds to 2e-6 of T, i.e. ~1e-6 Hill time here).
    W = 0.99 * np.sqrt(10.0)
    s0 = _state(W, phase=0.5)
    duration = 1.1 * np.pi / (W - 1.0)
    d0 = np.column_stack([s0.r[:, b] - s0.r[:, a] for a, b in TRI.graph.edges])
    phi0 = np.arctan2(d0[1], d0[0])

    def law(t: float, k: int) -> float:
        return W**2 + 2.0 + 12.0 * np.cos(2.0 * (phi0[k] + (W - 1.0) * t))

    zeros = []
    for k in range(3):
        grid = np.linspace(0.0, duration, 4001)
        vals = np.array([law(t, k) for t in grid])
        i = int(np.flatnonzero((vals[:-1] > 0) & (vals[1:] <= 0))[0])
        zeros.append(brentq(law, grid[i], grid[i + 1], args=(k,), xtol=1e-14))
    k_first = int(np.argmin(zeros))
    rigid = simulate(TRI, s0, _hold(1000.0), duration)
    uni = simulate(TRI, s0, _hold(1000.0), duration, tethers="unilateral")
    assert uni.first_slack_time == pytest.approx(zeros[k_first], abs=1e-5)
    # The rigid model's own zero crossing, from its dense tensions (the dip below zero lasts 0.09 Hill time,
    # shorter than a step, so the rigid run's step-end event check does not see it); 1e-7 covers the
    # tension band of the unilateral event (1e-9 of the tension scale).
    grid = np.linspace(0.0, duration, 2001)
    Tk = tension_on_grid(rigid, grid)[:, k_first]
    i = int(np.flatnonzero((Tk[:-1] > 0) & (Tk[1:] <= 0))[0])
    t_rigid = brentq(lambda t: tension_on_grid(rigid, np.array([t]))[0, k_first], grid[i], grid[i + 1],
                     xtol=1e-13)
    assert uni.first_slack_time == pytest.approx(t_rigid, abs=1e-7)
    rec = uni.unilateral
    assert rec.first_slack_times[k_first] == uni.first_slack_time
    # While slack the tether carries nothing; the rigid model would have it push.
    start, end = rec.slack_intervals[k_first][0]
    inside = (uni.t > start) & (uni.t < end)
    assert inside.any() and np.all(uni.T_N[inside, k_first] == 0.0)
    assert tension_on_grid(rigid, np.array([0.5 * (start + end)]))[0, k_first] < 0.0


def test_events_are_not_stepped_over() -> None:
    # The slack-threshold run goes slack, re-tautens through impacts and chatters; on a fine grid of the
    # dense output no taut tension is negative and no slack tether is stretched beyond its length (the
    # bands are 10 rtol: 1e-9 of the length, 1e-9 of the initial tension scale; 1e-8 allowed).
    W = 0.99 * np.sqrt(10.0)
    s0 = _state(W, phase=0.5)
    tr = simulate(TRI, s0, _hold(1000.0), 1.1 * np.pi / (W - 1.0), tethers="unilateral")
    rec = tr.unilateral
    assert sum(imp.retaut for imp in rec.impulses) >= 3
    _check_impulses(rec, s0, 2.0 * M)
    grid = np.linspace(0.0, tr.t[-1], 20001)
    T = tension_on_grid(tr, grid)
    scale = U.force_rel_to_n(M * 1000.0 / 3.0 * W**2)
    assert T.min() > -1e-8 * scale
    s = tr.sample(grid)
    dist = np.linalg.norm(np.stack([s.r[:, :, b] - s.r[:, :, a] for a, b in TRI.graph.edges], axis=2), axis=1)
    assert dist.max() < 1000.0 * (1.0 + 1e-8)
    # Every slack interval lies between events: its tether's tension is zero inside.
    for k, intervals in enumerate(rec.slack_intervals):
        for a, b in intervals:
            inside = (grid > a) & (grid < b)
            assert np.all(T[inside, k] == 0.0)


@pytest.mark.parametrize("e", [0.0, 1.0])
def test_impact_conserves_momentum_and_loses_the_derived_energy(e: float) -> None:
    # Two satellites (100 and 50 kg) fly free until their 1000 m tether snaps taut. Newton's impact law along
    # the tether, u+ = -e u-, conserves linear and angular momentum about the CM and changes the kinetic
    # energy by -(1 - e^2) mu u^2 / 2, mu = m_a m_b / (m_a + m_b) (two-body impact, e.g. Goldstein,
    # Classical Mechanics, or any text on central impact). Tolerances: the impulse itself conserves h to
    # rounding, but the impact is found 1e-6 m beyond the length (the event band, 1e-9 of it) and the taut
    # tether is put back at its length by a shift along it, which changes h by about 1e-9 relative: 1e-8.
    masses = np.array([100.0, 50.0])
    F, s0 = _pair(100.0, 50.0, 900.0, 3000.0, 2000.0)
    tr = simulate(F, s0, CosineReel(np.array([1000.0]), np.array([1000.0]), 1e-9), 0.045,
                  tethers="unilateral", restitution=e)
    imp = tr.unilateral.impulses[0]
    assert imp.tether == 0 and imp.retaut and imp.impulse_Ns > 0.0
    pre, post = np.flatnonzero(tr.t == imp.t)
    p0, h0, ke0 = _momenta(tr, pre, masses)
    p1, h1, ke1 = _momenta(tr, post, masses)
    vscale = np.abs(_inertial_v(tr, pre)).max() * masses.sum()
    assert np.abs(p1 - p0).max() < 1e-12 * vscale
    assert h1 == pytest.approx(h0, rel=1e-8, abs=1e-8 * np.abs(h0).max())
    d = tr.r[pre][:, 1] - tr.r[pre][:, 0]
    u_minus = d @ (tr.v[pre][:, 1] - tr.v[pre][:, 0]) / np.linalg.norm(d)
    u_plus = d @ (tr.v[post][:, 1] - tr.v[post][:, 0]) / np.linalg.norm(d)
    mu = 100.0 * 50.0 / 150.0
    assert u_minus > 0.0 and u_plus == pytest.approx(-e * u_minus, abs=1e-9 * u_minus)
    assert ke1 - ke0 == pytest.approx(-0.5 * (1.0 - e**2) * mu * u_minus**2, abs=1e-8 * ke0)
    # The recorded impulse is the momentum change of one satellite: mu (u- - u+) in kg m per Hill time.
    assert imp.impulse_Ns == pytest.approx(U.n_radps * mu * (1.0 + e) * u_minus, rel=1e-9)
    if e == 0.0:
        assert tr.unilateral.slack_intervals[0] == ((0.0, imp.t),)
    else:
        # The elastic bounce leaves the tether slack: one slack interval spans the impact.
        (start, end), = tr.unilateral.slack_intervals[0][:1]
        assert start == 0.0 and end > imp.t


def test_all_slack_is_free_flight() -> None:
    # Tethers 20 % longer than the sides: no tether is taut, so every satellite follows the free relative
    # motion r'' + 2 z x r' = G r (Hill's linearised field at L2), solved exactly by a matrix exponential;
    # the second-order gravity terms the reference leaves out are ~ L / L_H = 5e-7 of the tidal ones.
    s0 = _state(5.0)
    t1 = 0.05
    tr = simulate(TRI, s0, _hold(1200.0), t1, tethers="unilateral", t_eval=np.array([0.0, t1]))
    rec = tr.unilateral
    assert rec.first_slack_times == (0.0, 0.0, 0.0) and rec.impulses == ()
    assert np.all(tr.T_N == 0.0)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = G_L2
    A[3:, 3:] = np.array([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for i in range(3):
        ref = expm(A * t1) @ np.concatenate([s0.r[:, i], s0.v[:, i]])
        assert tr.r[-1][:, i] == pytest.approx(ref[:3], abs=1e-5 * 1000.0)


def test_reel_stop_slackens_every_tether_at_once_and_they_re_tauten() -> None:
    # A retrieval at 200 m per Hill time stops at 900 m: holding the tethers would need a push, so all three
    # go slack at the stop together with no impulse. Then each satellite flies on an inertial straight line
    # (tides are ~9 / W^2 = 6e-4 of the spin terms at 123 n) until it is back at the circumradius rho of the
    # 900 m triangle: t* = 2 v_r rho / (v_r^2 + (W rho)^2) after the stop, with v_r = 200 / sqrt(3) and
    # W = 100 (1000 / 900)^2 (W L^2 conserved, docs/model.md section 6).
    rate = 200.0
    reel = ConstantRateReel(np.full(3, 1000.0), np.full(3, 900.0), rate)
    s0 = _state(100.0, rates=-np.full(3, rate))
    tr = simulate(TRI, s0, reel, 0.5001, tethers="unilateral")
    rec = tr.unilateral
    assert rec.first_slack_times == (0.5, 0.5, 0.5)
    assert tr.impulses == () and all(imp.t > 0.5 for imp in rec.impulses)
    _check_impulses(rec, s0, 2.0 * M)
    rho, v_r, W1 = 900.0 / np.sqrt(3.0), rate / np.sqrt(3.0), 100.0 * (1000.0 / 900.0) ** 2
    t_star = 2.0 * v_r * rho / (v_r**2 + (W1 * rho) ** 2)
    first_back = min(iv[0][1] for iv in rec.slack_intervals)
    assert first_back - 0.5 == pytest.approx(t_star, rel=1e-2)
    assert rec.taut[-1].all() and np.all(tr.T_N[-1] > 0.0)
    # The bilateral model instead pushes at the stop (negative impulses; tests/simulation/test_simulator.py).
    rigid = simulate(TRI, _state(100.0, rates=-np.full(3, rate)), reel, 0.5001)
    assert np.all(rigid.impulses[0].impulse_Ns < 0.0)


def test_bad_options_are_input_errors() -> None:
    with pytest.raises(InputError, match="restitution"):
        simulate(TRI, _state(10.0), _hold(1000.0), 0.1, tethers="unilateral", restitution=1.5)
    with pytest.raises(InputError, match="tethers must be"):
        simulate(TRI, _state(10.0), _hold(1000.0), 0.1, tethers="elastic")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="tether 0 .* beyond its length"):
        simulate(TRI, _state(10.0, L=1000.1), _hold(1000.0), 0.1, tethers="unilateral")


def test_reel_stop_impulses_that_pull_are_the_rigid_ones() -> None:
    # A deployment stop pulls on every tether (tests/simulation/test_simulator.py), so the unilateral impulse
    # law reduces to the rigid one: the same impulses (rtol 1e-10 runs up to the stop; 1e-8 relative), the
    # tethers stay taut, and each impulse is also recorded per tether as a reel impulse (not a re-tautening).
    rate = 200.0
    reel = ConstantRateReel(np.full(3, 1000.0), np.full(3, 1100.0), rate)
    s0 = _state(16.0, rates=np.full(3, rate))
    rigid = simulate(TRI, s0, reel, 0.8)
    uni = simulate(TRI, s0, reel, 0.8, tethers="unilateral")
    assert len(uni.impulses) == 1 and uni.impulses[0].t == rigid.impulses[0].t == pytest.approx(0.5)
    assert uni.impulses[0].impulse_Ns == pytest.approx(rigid.impulses[0].impulse_Ns, rel=1e-8)
    rec = uni.unilateral
    assert [(imp.tether, imp.retaut) for imp in rec.impulses] == [(0, False), (1, False), (2, False)]
    assert rec.slack_intervals == ((), (), ()) and uni.first_slack_time is None
    assert uni.derived.drift.max() < 1e-8


def test_terminal_user_event_and_explicit_rigid() -> None:
    def reach(t: float, y: np.ndarray) -> float:
        return t - 0.1

    reach.terminal = True  # type: ignore[attr-defined]
    tr = simulate(TRI, _state(10.0), _hold(1000.0), 0.5, events=[reach], tethers="unilateral")
    assert tr.t[-1] == pytest.approx(0.1, abs=1e-12)
    assert tr.event_times[0] == pytest.approx([0.1], abs=1e-12)
    # tethers="rigid" is the default model, bit for bit.
    a = simulate(TRI, _state(10.0), _hold(1000.0), 0.2)
    b = simulate(TRI, _state(10.0), _hold(1000.0), 0.2, tethers="rigid")
    assert np.array_equal(a.t, b.t) and np.array_equal(a.r, b.r) and np.array_equal(a.T_N, b.T_N)


def test_inelastic_snap_that_cannot_hold_stays_slack() -> None:
    # Two satellites separating along y (no relative spin) snap their tether taut with e = 0: the impact stops
    # the separation (u+ = 0), and then nothing keeps the tether taut: with the relative velocity nearly zero
    # (the Coriolis deflection over the 0.04 Hill time of flight is small) the gap accelerates as
    # d . G d / |d| = -3 |d| (Hill's field along y, G_yy = -3), so the tether carries no tension and stays
    # slack through the impulse (one slack interval from 0 to the end, zero tensions).
    F = fm.Formation((100.0, 100.0), fm.TetherGraph(2, ((0, 1),)))
    r = np.array([[0.0, 0.0], [-450.0, 450.0], [0.0, 0.0]])
    v = np.array([[0.0, 0.0], [-1000.0, 1000.0], [0.0, 0.0]])
    s0 = InitialState(L2_STATE[:3], L2_STATE[3:], r, v)
    tr = simulate(F, s0, CosineReel(np.array([1000.0]), np.array([1000.0]), 1e-9), 0.08, tethers="unilateral")
    rec = tr.unilateral
    assert len(rec.impulses) == 1 and rec.impulses[0].retaut
    t_hit = rec.impulses[0].t
    assert rec.slack_intervals[0] == ((0.0, tr.t[-1]),)
    assert np.all(tr.T_N == 0.0)
    post = np.flatnonzero(tr.t == t_hit)[1]
    d, dv = tr.r[post][:, 1] - tr.r[post][:, 0], tr.v[post][:, 1] - tr.v[post][:, 0]
    assert abs(d @ dv) / np.linalg.norm(d) < 1e-9 * 2000.0
    assert tr.derived.drift[-1, 0] > 0.0 and np.linalg.norm(tr.r[-1][:, 1] - tr.r[-1][:, 0]) < 1000.0


@pytest.mark.parametrize("name", ["halo-hold", "retrieve"])
def test_committed_plans_replay_unchanged_with_unilateral_tethers(name: str) -> None:
    # A verified plan keeps every tension above its floor (results/<name>/summary.json), so with unilateral
    # tethers it never goes slack and its replay is the rigid one to the integration tolerance (rtol 1e-10;
    # 1e-7 of the largest length in position and 1e-6 relative in tension allow for the drift the unilateral
    # run corrects at every mesh break). These plans hold the formation for several Hill times across
    # hundreds of mesh breaks, where the drift of the rigid constraint must not read as a separation.
    from pathlib import Path

    from planner.problem.files import load_problem
    from planner.solving.solution import Solution
    from planner.solving.verify import initial_node_state, replay_inputs

    root = Path(__file__).resolve().parents[2]
    problem = load_problem(name)
    solution = Solution.load(root / "results" / name / "solution.npz")
    reel, usk = replay_inputs(solution)
    F = problem.formation.formation(problem.units)
    usk_fn = None if usk is None else (lambda t: np.asarray(usk(min(max(t, usk.x[0]), usk.x[-1])), float))
    grid = np.linspace(0.0, float(solution.breaks_hill[-1]), 401)
    runs = [simulate(F, initial_node_state(solution), reel, float(solution.breaks_hill[-1]), usk=usk_fn,
                     breakpoints=tuple(solution.breaks_hill[1:-1]), tethers=model, t_eval=grid)
            for model in ("rigid", "unilateral")]
    rigid, uni = runs
    assert uni.first_slack_time is None and uni.unilateral.impulses == ()
    assert uni.min_tension_N > 0.0
    assert np.abs(uni.r - rigid.r).max() < 1e-7 * rigid.l.max()
    assert uni.T_N == pytest.approx(rigid.T_N, rel=1e-6)


def test_batched_events_are_the_events_point_by_point() -> None:
    # The unilateral events at several points of a spinning triangle with one tether slack and two
    # taut, through the mapped evaluation and one point at a time: the same values to rounding.
    from planner.simulation.dense import pack_state
    from planner.simulation.rhs import Evaluator
    from planner.simulation.unilateral import _Run

    s0 = _state(3.0)
    ev = Evaluator(TRI, _hold(1000.0), None, None, 1e10)
    run = _Run(ev, 0.0, 1e-10, 1.0)
    run.tol_T = 1e-6
    y0 = pack_state(s0.R, s0.V, s0.r, s0.v)
    rng = np.random.default_rng(5)
    ys = y0[:, None] * (1.0 + 1e-3 * rng.standard_normal((y0.size, 8)))
    ts = np.linspace(0.1, 0.2, 8)
    taut = np.array([True, False, True])
    events = run.events(taut, 0.15)
    batched = run.event_batch(taut, 0.15)(ts, ys)
    one_by_one = np.array([[e(float(t), ys[:, j]) for j, t in enumerate(ts)] for e in events])
    assert batched.shape == (3, 8)
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-12, atol=1e-12 * np.max(np.abs(one_by_one)))
