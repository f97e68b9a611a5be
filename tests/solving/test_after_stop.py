"""Taut after the stop over the whole orbit, for any start phase: the terminal rows, the
verification's dense check and its simulation of the stopped formation."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from planner.physics.rigid_spin import rigid_spin_min_tensions
from planner.problem.files import load_problem
from planner.problem.initial import triangle_state
from planner.problem.reels import CosineReel
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate
from planner.simulation.trajectory import Trajectory
from planner.solving.after_stop import after_stop
from planner.solving.verified_solve import solve_verified
from planner.transcription.model import PointModel

PHASES = [round(0.1 * k, 1) for k in range(10)]
TILT = np.radians(5.0)
NORMAL = np.array([np.sin(TILT), 0.0, np.cos(TILT)])
SIDE = 1100.0


def _problem(phase: float) -> Problem:
    p = load_problem("tests/data/taut-phase.toml")
    return dataclasses.replace(p, orbit=dataclasses.replace(p.orbit, start_phase=phase))


def _rigid(p: Problem, spin_n: float, cm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = triangle_state(p.formation.formation(p.units), (SIDE,) * 3, NORMAL, 0.4, spin_n, None, cm)
    return s.r, s.v


@pytest.mark.parametrize("phase", PHASES)
def test_terminal_rows_find_the_least_tension_over_the_orbit(phase: float) -> None:
    # A rigid 1.1 km triangle at 4.05 n: W^2 = 16.4 against the critical 15.3 at the near-Earth
    # crossing and 13.3 a twelfth of a period away from it (where six evenly spaced samples can
    # fall). The rows' least tension must be the orbit's (720 CM positions, 12 azimuths), to
    # 0.1 % of the tension scale m L W^2 / 3 (the azimuth samples); six samples that miss the
    # crossing overestimate it by about 12 % of that scale.
    p = _problem(phase)
    ref = reference_orbit(p.orbit, p.units)
    model = PointModel(p, NORMAL)
    far = np.asarray(ref.orbit.state0)  # final CM at the far crossing: only the orbit rows can bind
    r, v = _rigid(p, 4.05, far)
    lay = model.layout
    x = np.concatenate([r.T.ravel(), v.T.ravel(), np.full(3, SIDE), np.zeros(3), np.zeros(6)])
    rows = np.asarray(ca.evalf(model.taut_after_stop(ca.DM(x / lay.x_scale), ca.DM(far[0:3])))).ravel()
    least_rows = rows.min() * model.scales.tension
    cms = ref.state(ref.period * np.arange(720) / 720)[:, 0:3]
    f = p.formation.formation(p.units)
    rs, Rs = ca.SX.sym("r", 3, 3), ca.SX.sym("R", 3)
    least = ca.Function("least", [rs, Rs], [ca.mmin(rigid_spin_min_tensions(f, rs, ca.DM(v), [Rs], 12))])
    mapped = least.map(cms.shape[0])(ca.repmat(ca.DM(r), 1, cms.shape[0]), ca.DM(cms.T))
    dense = float(np.min(np.asarray(mapped)))
    scale = 100.0 * SIDE * 4.05**2 / 3.0
    assert dense > 0.0
    assert abs(least_rows - dense) < 1e-3 * scale


def _rigid_run(p: Problem, spin_n: float) -> Trajectory:
    ref = reference_orbit(p.orbit, p.units)
    s = triangle_state(p.formation.formation(p.units), (SIDE,) * 3, NORMAL, 0.4, spin_n, None, ref.state(0.0))
    return simulate(p.formation.formation(p.units), s, CosineReel(np.full(3, SIDE), np.full(3, SIDE), 0.01),
                    0.01)


@pytest.mark.parametrize(("spin_n", "taut"), [(3.7, False), (4.6, True)])
def test_the_verification_simulates_the_stopped_formation_over_an_orbit(spin_n: float, taut: bool) -> None:
    # (m L / 3)(W^2 - 15.3) n^2 at the near-Earth crossing: -2.2 nN at 3.7 n (slack there, taut at
    # L2 and the far crossing, W^2 = 13.7 > 10), +8.9 nN at 4.6 n against the 2 nN floor.
    p = _problem(0.3)
    traj = _rigid_run(p, spin_n)
    ref = reference_orbit(p.orbit, p.units)
    got = after_stop(p, ref, traj, 1e-3)
    assert got.passed is taut
    assert got.simulated_duration_s >= p.units.time_to_s(ref.period) * (1.0 - 1e-12)
    if taut:
        assert got.rigid_min_N >= p.bounds.tension_min_N and got.simulated_min_N >= p.bounds.tension_min_N
    else:
        assert got.rigid_min_N < 0.0
        assert got.first_slack_time_s is not None


@pytest.mark.slow
@pytest.mark.parametrize("phase", PHASES)
def test_taut_after_stop_holds_over_the_orbit_for_every_start_phase(phase: float) -> None:
    # The final state of the short deployment ends within 25 % of the floor at the near-Earth
    # crossing only; whatever the start phase, the verified plan stays taut there with the reels
    # stopped, by the dense check and by the simulated orbit after the stop.
    p = _problem(phase)
    c = solve_verified(p)
    assert c.verified, c.note
    assert c.verification is not None and c.verification.after_stop is not None
    a = c.verification.after_stop
    floor = p.bounds.tension_min_N
    assert a.rigid_min_N >= (1.0 - 1e-3) * floor and a.simulated_min_N >= (1.0 - 1e-3) * floor
    assert a.first_slack_time_s is None
    # The dense minimum lies at the near-Earth crossing (half a period after state0).
    ref = reference_orbit(p.orbit, p.units)
    t_min = p.units.time_to_hill(a.rigid_min_time_s) + float(c.solution.breaks_hill[-1])
    assert (t_min / ref.period + phase) % 1.0 == pytest.approx(0.5, abs=0.02)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dense_check_by_turned_configurations_equals_every_azimuth_at_once(seed: int) -> None:
    # The dense check evaluates one azimuth on configurations turned about +z; the direct form
    # builds every azimuth into one graph (rigid_spin_min_tensions with DENSE_AZIMUTHS). Both are
    # the same closed form, so they agree to round-off (1e-12 of the tension scale) at any state:
    # random side lengths, tilt, spin and CM positions on and off the orbit.
    from planner.solving.after_stop import DENSE_AZIMUTHS, _dense_rigid

    rng = np.random.default_rng(seed)
    p = _problem(0.0)
    f = p.formation.formation(p.units)
    ref = reference_orbit(p.orbit, p.units)
    normal = rng.normal(size=3) * np.array([0.2, 0.2, 0.0]) + np.array([0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    sides = tuple(rng.uniform(800.0, 1400.0, 3))
    s = triangle_state(f, sides, normal, rng.uniform(0, np.pi), rng.uniform(3.0, 5.0), None, ref.state(0.0))
    cms = np.vstack([ref.state(ref.period * rng.uniform(0.0, 1.0, 5))[:, 0:3],
                     ref.state(0.0)[0:3] + rng.normal(scale=1e-3, size=(2, 3))])
    rs, Rs = ca.SX.sym("r", 3, 3), ca.SX.sym("R", 3)
    direct = ca.Function("direct", [rs, Rs], [ca.mmin(rigid_spin_min_tensions(f, rs, ca.DM(s.v), [Rs],
                                                                              DENSE_AZIMUTHS))])
    expected = np.array([float(direct(ca.DM(s.r), ca.DM(cm))) for cm in cms])
    got = _dense_rigid(f, s.r, s.v, cms)
    assert got.shape == (cms.shape[0],)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12 * np.max(np.abs(expected)))
