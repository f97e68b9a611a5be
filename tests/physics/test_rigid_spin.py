"""The all-orientation rigid-spin tension used by the taut-after-stop terminal condition."""

import casadi as ca
import numpy as np
import pytest

from planner.physics import formation as fm
from planner.physics import hill
from planner.physics.rigid_spin import critical_spin_squared, rigid_spin_min_tensions

FORMATION = fm.Formation((100.0, 100.0, 100.0), fm.TetherGraph.triangle())
L2 = np.array([hill.L2_X, 0.0, 0.0])


def _state(side: float, spin: float, tilt_deg: float, azimuth_deg: float) -> tuple[np.ndarray, np.ndarray]:
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    normal = np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)])
    r = fm.triangle_positions(FORMATION, (side, side, side), normal, 0.3)
    return r, fm.consistent_velocities(FORMATION, r, normal, spin)


def _brute_force(r: np.ndarray, v: np.ndarray, R: np.ndarray) -> float:
    """Least tension over a dense grid of in-plane angles and azimuths, solved directly."""
    nvec = np.asarray(fm.triangle_normal(ca.DM(r))).ravel()
    spin = float(fm.inertial_spin_rate(FORMATION, ca.DM(r), ca.DM(v), ca.DM(nvec)))
    best = np.inf
    for psi in np.linspace(0.0, np.pi, 37):
        c, s = np.cos(psi), np.sin(psi)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        n_psi = Rz @ nvec
        omega = spin * n_psi - np.array([0.0, 0.0, 1.0])
        for th in np.linspace(0.0, np.pi, 37):
            ct, st = np.cos(th), np.sin(th)
            rp = Rz @ r
            rt = np.column_stack([ct * rp[:, i] + st * np.cross(n_psi, rp[:, i])
                                  + (1 - ct) * (n_psi @ rp[:, i]) * n_psi for i in range(3)])
            vt = np.column_stack([np.cross(omega, rt[:, i]) for i in range(3)])
            A, b = fm.tension_system(FORMATION, ca.DM(R), ca.DM(rt), ca.DM(vt), ca.DM([np.linalg.norm(
                rt[:, k2] - rt[:, k1]) for k1, k2 in FORMATION.graph.edges]), ca.DM.zeros(3), ca.DM.zeros(3))
            best = min(best, float(np.linalg.solve(np.asarray(A), np.asarray(b).ravel()).min()))
    return best


@pytest.mark.parametrize("spin", [3.0, 4.0, 11.0])
def test_ecliptic_equilateral_reproduces_the_rigid_triangle_law(spin: float) -> None:
    # docs/model.md section 6: T = (m L / 3)(W^2 + 2 + 12 cos 2 phi), least value (m L / 3)(W^2 - 10).
    # Tolerance 1e-5 of m L W^2: the second-order gravity terms (relative size L / L_H ~ 1e-6).
    r, v = _state(2000.0, spin, 0.0, 0.0)
    got = np.asarray(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), [L2]))).ravel()
    expected = 100.0 * 2000.0 / 3.0 * (spin**2 - 10.0)
    assert np.allclose(got.min(), expected, atol=1e-5 * 100.0 * 2000.0 * spin**2)


def test_tilted_plane_minimum_over_azimuth_matches_brute_force() -> None:
    # A tilted spin axis makes the tension depend on the azimuth of the normal, which sweeps
    # every value once a year after the reels stop. The closed form in theta is exact; the
    # azimuth samples and the 5-degree brute-force grid each miss the minimum by a fraction of the
    # (first-order in tilt, here ~0.5 %) azimuthal variation: 2 % of the tension scale m L W^2 / 3.
    r, v = _state(2000.0, 3.5, 8.0, 40.0)
    got = np.asarray(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), [L2]))).ravel()
    brute = _brute_force(r, v, L2)
    scale = 100.0 * 2000.0 * 3.5**2 / 3.0
    assert abs(got.min() - brute) < 0.02 * scale


def test_the_cm_position_along_the_orbit_matters() -> None:
    # The tidal terms G(R) weaken with distance from the Earth (1/r^3): at the far point of the
    # Az = 120,000 km halo (x = 0.774, G_xx about 7.6 instead of 9) a 2 km triangle spinning at
    # 3.0 n is taut, while at L2 it is not ((m L / 3)(W^2 - 10) < 0). A terminal condition
    # checked at the final CM position alone would pass a state that goes slack later on the orbit.
    r, v = _state(2000.0, 3.0, 0.0, 0.0)
    far = np.array([0.774232775791664, 0.0, 0.05559651183431034])  # halo state0, `tetherplan orbit`
    at_far = np.asarray(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), [far]))).ravel()
    both = np.asarray(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), [far, L2]))).ravel()
    assert at_far.min() > 0.0
    assert both.min() < 0.0


def test_critical_spin_at_l2_is_sqrt10() -> None:
    # docs/model.md section 6: the rigid-triangle law (m L / 3)(W^2 + 2 + 12 cos 2 phi) is slack
    # below W^2 = 10.
    assert critical_spin_squared(L2, np.array([0.0, 0.0, 1.0])) == pytest.approx(10.0, abs=1e-12)


def test_critical_spin_is_where_the_tension_system_goes_slack() -> None:
    # Two derivations of the same threshold: the eigenvalue formula of critical_spin_squared and the
    # root in W of the least rigid-spin tension from the full tension system A T = b. At the
    # near-Earth crossing of the Az = 120,000 km halo (x, z of its half-period state, y = 0) and off
    # the orbit. Tolerance 1e-4 relative: the second-order gravity terms (L / L_H ~ 1e-6) and the
    # bisection (1e-7).
    near = np.array([0.578101998, 0.0, -0.0444421072])
    for R in (near, np.array([0.7, 0.1, 0.05])):
        kappa = critical_spin_squared(R, np.array([0.0, 0.0, 1.0]))
        lo, hi = 1.0, 6.0
        while hi - lo > 1e-7:
            mid = 0.5 * (lo + hi)
            r, v = _state(2000.0, mid, 0.0, 0.0)
            least = float(ca.mmin(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), [R]))))
            lo, hi = (mid, hi) if least < 0.0 else (lo, mid)
        assert lo**2 == pytest.approx(kappa, rel=1e-4)


def test_critical_spin_at_the_near_earth_crossing_by_hand() -> None:
    # At y = 0 the Earth's tide (3 u u^T - I) / r^3 has no xy coupling, so in the ecliptic the
    # eigenvalues are G_xx = 2 + (3 x^2 / r^2 - 1) / r^3 and G_yy = -1 - 1 / r^3, and the threshold
    # is (G_xx - 3 G_yy) / 2: W = 3.91 n at the halo's near-Earth crossing (state from `tetherplan
    # orbit halo --az-km 120000`, half a period after state0).
    x, z = 0.578101998, -0.0444421072
    r = np.hypot(x, z)
    gxx, gyy = 2.0 + (3.0 * x**2 / r**2 - 1.0) / r**3, -1.0 - 1.0 / r**3
    got = critical_spin_squared(np.array([x, 0.0, z]), np.array([0.0, 0.0, 1.0]))
    assert got == pytest.approx(0.5 * (gxx - 3.0 * gyy), rel=1e-12)
    assert np.sqrt(got) == pytest.approx(3.91, abs=0.005)


@pytest.mark.parametrize("seed", [0, 1])
def test_symbolic_configuration_gives_the_numeric_values(seed: int) -> None:
    # With symbolic positions the closed form is built once as a function and called at every
    # azimuth and CM position; with numeric ones it is evaluated directly. The two must give the
    # same tensions at any configuration (same operations: equal to round-off, 1e-12 relative),
    # azimuth by azimuth and CM position by CM position (unequal counts per position).
    rng = np.random.default_rng(seed)
    r, v = _state(rng.uniform(800.0, 1500.0), rng.uniform(3.0, 6.0), rng.uniform(0.0, 10.0),
                  rng.uniform(0.0, 360.0))
    r = r * (1.0 + 0.05 * rng.normal(size=r.shape))  # not equilateral
    cms = [L2, L2 + rng.normal(scale=1e-3, size=3)]
    rs, vs = ca.SX.sym("r", 3, 3), ca.SX.sym("v", 3, 3)
    symbolic = ca.Function("t", [rs, vs], [rigid_spin_min_tensions(FORMATION, rs, vs, cms, [5, 3])])
    got = np.asarray(symbolic(r, v)).ravel()
    want = np.asarray(ca.evalf(rigid_spin_min_tensions(FORMATION, ca.DM(r), ca.DM(v), cms, [5, 3]))).ravel()
    assert got.shape == want.shape == (3 * 8,)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
