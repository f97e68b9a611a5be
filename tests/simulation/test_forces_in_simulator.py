"""The simulator with the force models on, against equations integrated independently here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from planner.physics import forces as fc
from planner.physics import formation as fm
from planner.physics.constants import DEFAULT_UNITS
from planner.problem.initial import InitialState
from planner.problem.reels import ConstantRateReel
from planner.simulation.rhs import mapped_tensions
from planner.simulation.simulator import simulate

U = DEFAULT_UNITS
L2 = 3 ** (-1 / 3)


def _formation(forces: fc.ForceModel | None = None, masses=(100.0, 100.0, 100.0)) -> fm.Formation:
    return fm.Formation(masses, fm.TetherGraph.triangle(), U, forces or fc.ForceModel())


def _state(f: fm.Formation, R=(L2, 0.0, 0.0), V=(0.0, 0.0, 0.0), spin=40.0) -> InitialState:
    r = fm.triangle_positions(f, (500.0, 500.0, 500.0), np.array([0.1, 0.2, 1.0]), 0.3)
    v = fm.consistent_velocities(f, r, np.array([0.1, 0.2, 1.0]), spin)
    return InitialState(R=np.array(R, float), V=np.array(V, float), r=r, v=v)


def _reel() -> ConstantRateReel:
    return ConstantRateReel(np.full(3, 500.0), np.full(3, 500.0), np.ones(3))


def _run(f: fm.Formation, duration: float, state: InitialState | None = None, **kw):
    return simulate(f, state or _state(f), _reel(), duration, rtol=1e-12, **kw)


def test_switched_off_terms_give_the_planning_trajectory() -> None:
    # Zero areas: the solar-pressure code path runs and adds exact zeros.
    base = _run(_formation(), 0.3)
    zero = fc.ForceModel(srp=fc.SolarPressure(area_m2=(0.0, 0.0, 0.0), reflectivity=(1.0, 1.0, 1.0)))
    off = _run(_formation(zero), 0.3, t_eval=base.t)
    np.testing.assert_allclose(off.r, base.r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(off.T_N, base.T_N, rtol=1e-9)
    np.testing.assert_allclose(off.R, base.R, rtol=0, atol=1e-13)


def test_identical_satellites_under_solar_pressure_keep_their_tensions_and_the_cm_drifts() -> None:
    srp = fc.SolarPressure(area_m2=(2.0, 2.0, 2.0), reflectivity=(1.5, 1.5, 1.5))
    # The tension system of the same state is unchanged (the pressure moves every satellite alike) ...
    f_srp = _formation(fc.ForceModel(srp=srp))
    s0 = _state(f_srp)
    y = np.concatenate([s0.R, s0.V, s0.r.T.ravel(), s0.v.T.ravel()])[None, :]
    zeros = np.zeros((1, 3))
    args = (y, np.full((1, 3), 500.0), zeros, zeros, zeros, np.zeros((1, 9)))
    planning = mapped_tensions(_formation(), *args)
    np.testing.assert_allclose(mapped_tensions(f_srp, *args), planning, rtol=1e-12)
    # ... and along a short run the tensions differ only through the CM's drift in the tidal field
    # (relative 4 |dR| / |R| ~ 1e-10 after 0.005 / n).
    short = _run(_formation(), 0.005)
    np.testing.assert_allclose(_run(f_srp, 0.005, t_eval=short.t).T_N, short.T_N, rtol=1e-9)
    tau = 0.02
    base = _run(_formation(), tau)
    with_srp = _run(f_srp, tau, t_eval=base.t)
    # The CM offset d obeys d'' + 2 z x d' = G d + a, d(0) = d'(0) = 0 (a constant away from the Sun,
    # +x here): d = a t^2 / 2 - (2 z x a) t^3 / 6 + O(t^4).
    d_m = (fc.ForceModel().semi_major_axis_hill(U) + L2) * U.length_m
    a = fc.SOLAR_PRESSURE_1AU_NPM2 * (1.495978707e11 / d_m) ** 2 * 1.5 * 2.0 / 100.0
    a_hill = np.array([a / U.acceleration_mps2, 0.0, 0.0])
    expected = a_hill * tau**2 / 2 - np.cross([0.0, 0.0, 2.0], a_hill) * tau**3 / 6
    dR = with_srp.R[-1] - base.R[-1]
    np.testing.assert_allclose(dR, expected, rtol=0, atol=2e-3 * np.linalg.norm(expected))


def _kepler(e: float, M: float) -> tuple[float, float]:
    E = brentq(lambda x: x - e * math.sin(x) - M, M - 1.0, M + 1.0, xtol=1e-15)
    f = 2.0 * math.atan2(math.sqrt(1 + e) * math.sin(E / 2), math.sqrt(1 - e) * math.cos(E / 2))
    return f, (1 - e * e) / (1 + e * math.cos(f))


def test_elliptic_hill_cm_motion_matches_an_independent_integration() -> None:
    # Elliptic Hill problem in the frame rotating uniformly at n (e.g. Szebehely 1967, chapter 10, with
    # the Sun's tide to second order): R'' = -2 z x R' + (X, Y, 0) + rho^-3 (3 s s^T - I) R - R / |R|^3,
    # s = -(cos(f - M), sin(f - M), 0), rho = r / a, M = t (perihelion at t = 0). Formation of one
    # 1 m triangle: the CM is ballistic to 1e-14.
    e = 0.0167

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        f, rho = _kepler(e, t)
        s = -np.array([math.cos(f - t), math.sin(f - t), 0.0])
        R, V = y[:3], y[3:]
        acc = (-2.0 * np.cross([0, 0, 1.0], V) + np.array([R[0], R[1], 0.0])
               + (3 * s * (s @ R) - R) / rho**3 - R / np.linalg.norm(R) ** 3)
        return np.concatenate([V, acc])

    R0, V0 = np.array([L2 + 0.01, 0.0, 0.02]), np.array([0.0, 0.05, 0.0])
    ref = solve_ivp(rhs, (0.0, 1.0), np.concatenate([R0, V0]), rtol=1e-12, atol=1e-14, method="DOP853")
    f = _formation(fc.ForceModel(eccentricity=e))
    sim = _run(f, 1.0, _state(f, R0, V0))
    np.testing.assert_allclose(sim.R[-1], ref.y[:3, -1], rtol=0, atol=1e-9)


def test_cr3bp_cm_motion_matches_the_barycentric_restricted_problem() -> None:
    # Szebehely (1967), chapter 1: in the barycentric frame rotating at n, lengths in a, time in 1/n,
    # x'' - 2 y' = x - (1 - mu)(x + mu)/r1^3 - mu (x - 1 + mu)/r2^3,  y'' + 2 x' = y (1 - (1 - mu)/r1^3
    # - mu/r2^3),  z'' = -((1 - mu)/r1^3 + mu/r2^3) z;  Sun at -mu, primary at 1 - mu. The Hill frame
    # has its origin at the primary and Hill lengths: x = 1 - mu + X / a_H, velocities / a_H.
    model = fc.ForceModel(gravity="cr3bp", primary="earth-moon")
    mu = model.mass_ratio()
    aH = model.semi_major_axis_hill(U)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x, yy, z, vx, vy, vz = y
        r1 = math.sqrt((x + mu) ** 2 + yy**2 + z**2)
        r2 = math.sqrt((x - 1 + mu) ** 2 + yy**2 + z**2)
        k = (1 - mu) / r1**3 + mu / r2**3
        ax = 2 * vy + x - (1 - mu) * (x + mu) / r1**3 - mu * (x - 1 + mu) / r2**3
        ay = -2 * vx + yy * (1 - k)
        return np.array([vx, vy, vz, ax, ay, -k * z])

    R0, V0 = np.array([L2 + 0.02, 0.0, 0.01]), np.array([0.0, 0.03, 0.0])
    y0 = np.concatenate([[1 - mu + R0[0] / aH, R0[1] / aH, R0[2] / aH], V0 / aH])
    ref = solve_ivp(rhs, (0.0, 1.0), y0, rtol=1e-13, atol=1e-16, method="DOP853")
    f = _formation(model)
    sim = _run(f, 1.0, _state(f, R0, V0))
    R_ref = (ref.y[:3, -1] - np.array([1 - mu, 0.0, 0.0])) * aH
    np.testing.assert_allclose(sim.R[-1], R_ref, rtol=0, atol=1e-8)


@pytest.mark.parametrize("model", [fc.ForceModel(eccentricity=0.0167, true_anomaly_deg=70.0),
                                   fc.ForceModel(gravity="cr3bp"),
                                   fc.ForceModel(srp=fc.SolarPressure((1.0, 1.2, 0.8), (1.3,) * 3, 1e-3))])
def test_cm_stays_the_cm_and_lengths_are_held(model: fc.ForceModel) -> None:
    f = _formation(model, masses=(80.0, 100.0, 120.0))
    sim = _run(f, 0.5)
    m = np.array(f.masses_kg)
    np.testing.assert_allclose(np.einsum("nis,s->ni", sim.r, m) / m.sum(), 0.0, atol=1e-6)
    assert np.max(sim.derived.drift) < 1e-9


def test_the_elliptic_model_tends_to_the_circular_one() -> None:
    # e = 1e-12 runs the elliptic code path (Kepler's equation, the time-dependent tide); its
    # trajectory differs from the circular one by O(e).
    base = _run(_formation(), 0.5)
    tiny = _run(_formation(fc.ForceModel(eccentricity=1e-12, true_anomaly_deg=123.0)), 0.5, t_eval=base.t)
    np.testing.assert_allclose(tiny.R, base.R, rtol=0, atol=1e-11)
    np.testing.assert_allclose(tiny.r, base.r, rtol=0, atol=1e-6)
    np.testing.assert_allclose(tiny.T_N, base.T_N, rtol=1e-8)
