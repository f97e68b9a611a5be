"""The orbit points of the taut-after-stop condition: the tidal peak for every start phase."""

from __future__ import annotations

import numpy as np
import pytest

from planner.physics.constants import DEFAULT_UNITS
from planner.problem.reference import ReferenceOrbit, reference_orbit
from planner.problem.spec import OrbitSpec
from planner.problem.taut import taut_orbit_times, tidal_peak

TILT = np.radians(5.0)
NORMAL = np.array([np.sin(TILT), 0.0, np.cos(TILT)])


def _halo(phase: float) -> ReferenceOrbit:
    return reference_orbit(OrbitSpec("halo", "az_km", 120_000.0, "northern", phase), DEFAULT_UNITS)


def _kappa_by_hand(R: np.ndarray, normal: np.ndarray) -> float:
    """(lambda_1 - 3 lambda_2) / 2 of the Sun's and Earth's tide diag(2, -1, -1) + (3 u u^T - I) / r^3
    in the plane of ``normal`` (Hill's problem without the rotating frame's centrifugal term)."""
    r = np.linalg.norm(R)
    u = R / r
    G = np.diag([2.0, -1.0, -1.0]) + (3.0 * np.outer(u, u) - np.eye(3)) / r**3
    a = np.cross(normal, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    P = np.column_stack([a, np.cross(normal, a)])
    lam = np.linalg.eigvalsh(P.T @ G @ P)
    return 0.5 * (lam[1] - 3.0 * lam[0])


@pytest.mark.parametrize("phase", [round(0.1 * k, 1) for k in range(10)])
def test_the_peak_is_the_near_earth_crossing_for_every_start_phase(phase: float) -> None:
    # The Az = 120,000 km halo is symmetric about y = 0; its state0 is the far crossing, so the
    # crossing nearest the Earth is half a period later, where the tide is strongest (about day
    # 89.5 from state0). Within 1e-3 of a period: with a tilted normal the peak over the azimuth
    # splits symmetrically about the crossing by about 2e-4 periods.
    ref = _halo(phase)
    t, kappa = tidal_peak(ref, NORMAL)
    assert 0.0 <= t < ref.period
    assert (t / ref.period + phase) % 1.0 == pytest.approx(0.5, abs=1e-3)
    # A brute-force grid of the tide written out here (200 phases x 18 azimuths) never beats the
    # maximum found, and comes within its resolution of it.
    ts = ref.period * np.arange(200) / 200
    grid = max(_kappa_by_hand(s[0:3], np.array([np.cos(p) * NORMAL[0], np.sin(p) * NORMAL[0], NORMAL[2]]))
               for s in ref.state(ts) for p in np.pi * np.arange(18) / 18)
    assert grid <= kappa + 1e-12
    assert kappa - grid < 1e-3
    assert np.sqrt(kappa) == pytest.approx(3.91, abs=0.01)


@pytest.mark.parametrize("phase", [0.0, 0.25, 0.7])
def test_orbit_samples_start_at_the_peak(phase: float) -> None:
    ref = _halo(phase)
    times = taut_orbit_times(ref, NORMAL, 6)
    assert times[0] == pytest.approx(tidal_peak(ref, NORMAL)[0], abs=0.0)
    assert np.diff(times) == pytest.approx(np.full(5, ref.period / 6), rel=1e-12)


def test_l2_has_no_orbit_samples() -> None:
    ref = reference_orbit(OrbitSpec(), DEFAULT_UNITS)
    assert taut_orbit_times(ref, NORMAL, 6).size == 0
    assert tidal_peak(ref, np.array([0.0, 0.0, 1.0]))[1] == pytest.approx(10.0, abs=1e-12)
