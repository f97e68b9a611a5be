"""The force models beyond the planning model, against values derived independently here."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from planner.physics import forces as fc
from planner.physics import formation as fm
from planner.physics import hill
from planner.physics.constants import DEFAULT_UNITS, SOLAR_PRESSURE_1AU_NPM2
from planner.physics.sun import mean_anomaly_at_epoch, sun_geometry

E = 0.0167
# Mass ratios from the gravitational parameters (GM_sun 1.32712440018e20, GM_E 3.986004418e14,
# GM_E + GM_Moon 4.035032355e14 m^3/s^2): 3.0035e-6 and 3.0404e-6 as usually quoted.
MU_EARTH = 3.986004418e14 / (1.32712440018e20 + 3.986004418e14)
MU_EMB = 4.035032355e14 / (1.32712440018e20 + 4.035032355e14)


def _np(x: object) -> np.ndarray:
    return np.asarray(ca.DM(x), float)


def test_mass_ratios_are_the_quoted_values() -> None:
    assert fc.ForceModel(gravity="cr3bp").mass_ratio() == pytest.approx(3.0035e-6, rel=1e-4)
    emb = fc.ForceModel(gravity="cr3bp", primary="earth-moon")
    assert emb.mass_ratio() == pytest.approx(3.0404e-6, rel=1e-4)


@pytest.mark.parametrize("f0_deg", [0.0, 30.0, 200.0])
def test_sun_geometry_solves_keplers_problem(f0_deg: float) -> None:
    # Independent route: bisection on Kepler's equation, the true anomaly from tan(f/2), the
    # distance from the conic equation r/a = (1 - e^2) / (1 + e cos f).
    f0 = math.radians(f0_deg)
    E0 = 2.0 * math.atan(math.sqrt((1 - E) / (1 + E)) * math.tan(f0 / 2))
    M0 = E0 - E * math.sin(E0)
    wrapped = (mean_anomaly_at_epoch(E, f0) - M0 + math.pi) % (2 * math.pi) - math.pi
    assert abs(wrapped) < 1e-12
    for t in np.linspace(0.0, 9.0, 13):
        M = M0 + t
        Ek = brentq(lambda x, M=M: x - E * math.sin(x) - M, M - 1.0, M + 1.0, xtol=1e-15)
        f = 2.0 * math.atan2(math.sqrt(1 + E) * math.sin(Ek / 2), math.sqrt(1 - E) * math.cos(Ek / 2))
        rho_ref = (1 - E**2) / (1 + E * math.cos(f))
        s_ref = -np.array([math.cos(f - M), math.sin(f - M), 0.0])
        s_hat, rho = sun_geometry(E, mean_anomaly_at_epoch(E, f0), t)
        np.testing.assert_allclose(_np(s_hat).ravel(), s_ref, atol=1e-13)
        assert float(rho) == pytest.approx(rho_ref, rel=1e-13)


def test_circular_hill_model_is_the_planning_model() -> None:
    model = fc.ForceModel()
    assert model.is_planning_model and not model.time_dependent
    np.testing.assert_array_equal(_np(fc.tidal_matrix(model, None)), np.diag([2.0, -1.0, -1.0]))
    R = ca.DM([0.7, 0.1, -0.05])
    np.testing.assert_allclose(_np(fc.gravity_acceleration(model, DEFAULT_UNITS, None, R)),
                               _np(hill.grad_phi(R)), rtol=0, atol=1e-15)


def test_elliptic_tidal_field_at_perihelion_and_aphelion() -> None:
    # At perihelion (f = M = 0) the Sun is on -x at a (1 - e): Q = diag(2, -1, -1) / (1 - e)^3.
    peri = fc.ForceModel(eccentricity=E)
    np.testing.assert_allclose(_np(fc.tidal_matrix(peri, 0.0)), np.diag([2.0, -1.0, -1.0]) / (1 - E) ** 3,
                               atol=1e-14)
    aph = fc.ForceModel(eccentricity=E, true_anomaly_deg=180.0)
    np.testing.assert_allclose(_np(fc.tidal_matrix(aph, 0.0)), np.diag([2.0, -1.0, -1.0]) / (1 + E) ** 3,
                               atol=1e-14)


def _cr3bp_l2_gamma(mu: float) -> float:
    # Szebehely (1967), section 4.5: the L2 distance from the small primary (units of a) solves
    # g^5 + (3 - mu) g^4 + (3 - 2 mu) g^3 - mu g^2 - 2 mu g - mu = 0.
    return brentq(lambda g: g**5 + (3 - mu) * g**4 + (3 - 2 * mu) * g**3 - mu * g**2 - 2 * mu * g - mu,
                  1e-4, 0.1, xtol=1e-16)


@pytest.mark.parametrize(("primary", "mu"), [("earth", MU_EARTH), ("earth-moon", MU_EMB)])
def test_cr3bp_l2_and_its_eigenvalues(primary: str, mu: float) -> None:
    model = fc.ForceModel(gravity="cr3bp", primary=primary)
    units = DEFAULT_UNITS
    a = model.semi_major_axis_hill(units)
    gamma = _cr3bp_l2_gamma(mu)
    gx = lambda x: float(fc.gravity_acceleration(model, units, None, ca.DM([x, 0.0, 0.0]))[0])  # noqa: E731
    x_l2 = brentq(gx, 0.5, 1.0, xtol=1e-15)
    assert x_l2 == pytest.approx(gamma * a, rel=1e-11)
    if primary == "earth":
        # Hill's L2 is 3^(-1/3); the restricted problem puts it farther by (1/3)(mu/3)^(1/3) to first order.
        assert x_l2 / 3 ** (-1 / 3) - 1 == pytest.approx((mu / 3) ** (1 / 3) / 3, rel=0.02)
    # Richardson (1980): c2 = (mu + (1 - mu) g^3 / (1 + g)^3) / g^3; in-plane lambda^2 and
    # omega^2 = (c2 - 2 +- sqrt(9 c2^2 - 8 c2)) / 2 (signs), vertical omega^2 = c2.
    c2 = (mu + (1 - mu) * gamma**3 / (1 + gamma) ** 3) / gamma**3
    lam = math.sqrt((c2 - 2 + math.sqrt(9 * c2**2 - 8 * c2)) / 2)
    wp = math.sqrt((2 - c2 + math.sqrt(9 * c2**2 - 8 * c2)) / 2)
    s = ca.SX.sym("s", 6)
    f = ca.vertcat(s[3:6], fc.gravity_acceleration(model, units, None, s[0:3]) - hill.coriolis(s[3:6]))
    J = _np(ca.Function("J", [s], [ca.jacobian(f, s)])(ca.DM([x_l2, 0, 0, 0, 0, 0])))
    ev = np.linalg.eigvals(J)
    real = max(ev.real)
    imag = sorted({round(abs(x), 9) for x in ev.imag if abs(x) > 1e-9})
    assert real == pytest.approx(lam, rel=1e-8)
    assert imag[0] == pytest.approx(wp, rel=1e-8) or imag[1] == pytest.approx(wp, rel=1e-8)
    assert min(abs(np.array(imag) - math.sqrt(c2))) < 1e-8 * math.sqrt(c2)


def _triangle(masses=(100.0, 100.0, 100.0), forces: fc.ForceModel | None = None) -> fm.Formation:
    return fm.Formation(masses, fm.TetherGraph.triangle(), DEFAULT_UNITS, forces or fc.ForceModel())


def _r_1km() -> np.ndarray:
    f = _triangle()
    return fm.triangle_positions(f, (1000.0, 1000.0, 1000.0), np.array([0.3, 0.2, 1.0]), 0.4)


def test_cr3bp_relative_motion_agrees_with_hill_to_the_neglected_order() -> None:
    # Hill's expansion drops the Sun's third-order tidal terms, whose gradient is of relative size
    # 3 |R| / a (Legendre P3 against P2), and the factor (1 - mu). The extra relative acceleration
    # e_i of the exact problem must stay below 3 |R| / a of the Sun's tidal gradient |Q0 r_i| <= 2 |r_i|,
    # with a factor 2 for the L2 offset (tidal peak direction), and be of that order.
    model = fc.ForceModel(gravity="cr3bp")
    f = _triangle(forces=model)
    R = ca.DM([3 ** (-1 / 3), 0.0, 0.0])
    r = _r_1km()
    e_rel, _ = fm.environment_accelerations(f, R, ca.DM(r), None)
    e_rel = _np(e_rel)
    ratio = float(R[0]) / model.semi_major_axis_hill(DEFAULT_UNITS)
    bound = 2 * 3 * ratio * 2 * np.linalg.norm(r, axis=0)
    assert np.all(np.linalg.norm(e_rel, axis=0) <= bound)
    assert np.max(np.linalg.norm(e_rel, axis=0) / np.linalg.norm(r, axis=0)) > 0.05 * ratio
    # The mass-weighted sum of the relative terms vanishes (the CM stays the CM).
    np.testing.assert_allclose(e_rel @ np.full(3, 100.0), 0.0, atol=1e-14 * np.abs(e_rel).max() * 300)


def test_elliptic_terms_are_linear_in_the_offsets() -> None:
    model = fc.ForceModel(eccentricity=E, true_anomaly_deg=40.0)
    f = _triangle((80.0, 100.0, 120.0), model)
    r = fm.triangle_positions(f, (900.0, 1000.0, 1100.0), np.array([0.0, 0.3, 1.0]), 0.2)
    R = ca.DM([0.69, 0.01, 0.02])
    t = 1.3
    e_rel, e_cm = fm.environment_accelerations(f, R, ca.DM(r), t)
    dQ = _np(fc.tidal_matrix(model, t)) - np.diag([2.0, -1.0, -1.0])
    np.testing.assert_allclose(_np(e_rel), dQ @ r, rtol=1e-14, atol=0)
    np.testing.assert_allclose(_np(e_cm).ravel(), dQ @ _np(R).ravel(), rtol=1e-14)
    # About +-3e (5 %) of the tidal field over an orbit: |dQ| <= 2 ((1 - e)^-3 - 1) + 3 * 2 e.
    assert np.abs(dQ).max() < 2 * ((1 - E) ** -3 - 1) + 6 * E


def test_solar_pressure_on_identical_satellites_only_moves_the_cm() -> None:
    srp = fc.SolarPressure(area_m2=(1.0, 1.0, 1.0), reflectivity=(1.3, 1.3, 1.3))
    model = fc.ForceModel(srp=srp)
    f = _triangle(forces=model)
    R = ca.DM([3 ** (-1 / 3), 0.0, 0.0])
    e_rel, e_cm = fm.environment_accelerations(f, R, ca.DM(_r_1km()), None)
    assert np.abs(_np(e_rel)).max() == 0.0
    # Sun on -x at a: d = (a + X) L_H, away from the Sun is +x.
    units = DEFAULT_UNITS
    d_m = (model.semi_major_axis_hill(units) + float(R[0])) * units.length_m
    a_mps2 = SOLAR_PRESSURE_1AU_NPM2 * (1.495978707e11 / d_m) ** 2 * 1.3 * 1.0 / 100.0
    np.testing.assert_allclose(_np(e_cm).ravel(), [a_mps2 / units.acceleration_mps2, 0.0, 0.0], rtol=1e-12)


def test_solar_pressure_spread_and_tether_loads() -> None:
    # A 1 % area spread: the differential acceleration is 1 % of P Cr A / m (about 5e-10 m/s^2 at
    # 1 m^2 and 100 kg), with a zero mass-weighted sum.
    srp = fc.SolarPressure(area_m2=(1.01, 1.0, 0.99), reflectivity=(1.0, 1.0, 1.0), tether_diameter_m=1e-3)
    model = fc.ForceModel(srp=srp)
    f = _triangle(forces=model)
    R = ca.DM([3 ** (-1 / 3), 0.0, 0.0])
    r = _r_1km()
    F = _np(fc.srp_forces(model, DEFAULT_UNITS, None, R, ca.DM(r), f.graph.edges))
    units = DEFAULT_UNITS
    d_m = (model.semi_major_axis_hill(units) + float(R[0])) * units.length_m
    p = SOLAR_PRESSURE_1AU_NPM2 * (1.495978707e11 / d_m) ** 2
    u = np.array([1.0, 0.0, 0.0])
    expected_total = p * sum(srp.area_m2) + sum(
        p * 1e-3 * np.linalg.norm(np.cross(r[:, b] - r[:, a], u)) for a, b in f.graph.edges)
    np.testing.assert_allclose(F.sum(axis=1), expected_total * u, rtol=1e-9)
    e_rel, _ = fm.environment_accelerations(f, R, ca.DM(r), None)
    e_rel = _np(e_rel)
    np.testing.assert_allclose(e_rel @ np.full(3, 100.0), 0.0, atol=1e-12 * np.abs(e_rel).max() * 300)
    # Each end carries half of each of its tethers' loads.
    for i in range(3):
        ends = [k for k, (a, b) in enumerate(f.graph.edges) if i in (a, b)]
        load = sum(0.5 * p * 1e-3 * np.linalg.norm(np.cross(r[:, b] - r[:, a], u))
                   for k, (a, b) in enumerate(f.graph.edges) if k in ends)
        np.testing.assert_allclose(F[:, i], (p * srp.area_m2[i] + load) * u, rtol=1e-9)
    # Without the tethers, the differential acceleration of satellites 1 and 3 is
    # P (A_1 - A_3) / m = 2 % of P / m: about 9e-10 m/s^2, against 2e-11 m/s^2 of a 2 nN floor.
    plates = fc.SolarPressure(area_m2=srp.area_m2, reflectivity=srp.reflectivity)
    bare = _triangle(forces=fc.ForceModel(srp=plates))
    e_bare = _np(fm.environment_accelerations(bare, R, ca.DM(r), None)[0])
    diff_mps2 = units.accel_rel_to_mps2(e_bare[0, 0] - e_bare[0, 2])
    assert diff_mps2 == pytest.approx(p * 0.02 / 100.0, rel=1e-9)
