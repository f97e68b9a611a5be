"""Where on its reference orbit a formation left spinning rigidly comes closest to going slack.

After the reels stop, a rigid formation spinning at ``W`` about an inertially fixed normal stays
taut while ``W^2`` exceeds the critical value ``kappa`` of the tidal field in its spin plane
(:func:`planner.physics.rigid_spin.critical_spin_squared`; ``kappa = 10`` at L2). Along a halo
orbit ``kappa`` peaks at the crossing nearest the Earth (15.3, i.e. 3.91 n, on the
Az = 120,000 km orbit, against 7.8 at the far crossing), so a condition sampled at a few
evenly spaced orbit points holds over the whole orbit only if one of them is that peak.
:func:`tidal_peak_time` finds it once per orbit (the largest ``kappa`` over the orbit phase and
the azimuth of the normal, which the Hill frame's turn sweeps through every value), and
:func:`taut_orbit_times` anchors the evenly spaced samples there, whatever the start phase.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import minimize

from planner.physics.rigid_spin import critical_spin_squared, inertial_tidal_tensor
from planner.problem.reference import ReferenceOrbit

PEAK_GRID = 256
"""Orbit-phase samples of the search grid of :func:`tidal_peak_time` (per period)."""

AZIMUTH_GRID = 24
"""Azimuths of the normal over ``[0, pi)`` on the search grid (``kappa`` has period ``pi``)."""


def _rotated(normal: np.ndarray, psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([c * normal[0] - s * normal[1], s * normal[0] + c * normal[1], normal[2]])


def _kappa_grid(R: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """:func:`critical_spin_squared` for every CM position ``(N, 3)`` and unit normal ``(M, 3)``.

    With ``g`` the tide in the plane (2 x 2, entries ``a, b, d``), ``kappa = (lambda_1 - 3 lambda_2) / 2
    = 2 rho - mu`` with ``mu = (a + d) / 2`` and ``rho = sqrt(((a - d) / 2)^2 + b^2)``.
    """
    G = np.array([inertial_tidal_tensor(Ri) for Ri in R])
    ref = np.where(np.abs(normals[:, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = ref - np.sum(ref * normals, axis=1, keepdims=True) * normals
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(normals, e1)
    a = np.einsum("mi,nij,mj->nm", e1, G, e1)
    b = np.einsum("mi,nij,mj->nm", e1, G, e2)
    d = np.einsum("mi,nij,mj->nm", e2, G, e2)
    return 2.0 * np.hypot(0.5 * (a - d), b) - 0.5 * (a + d)


def _kappa(reference: ReferenceOrbit, normal: np.ndarray, t: float, psi: float) -> float:
    R = np.asarray(reference.state(t), float)[0:3]
    return critical_spin_squared(R, _rotated(normal, psi))


def tidal_peak(reference: ReferenceOrbit, normal: np.ndarray) -> tuple[float, float]:
    """``(t, kappa)``: maneuver time in ``[0, period)`` (Hill units) of the largest critical
    squared spin on the orbit, over every azimuth of ``normal`` about +z, and that value.

    A grid of :data:`PEAK_GRID` phases and :data:`AZIMUTH_GRID` azimuths, then Nelder-Mead
    from its best point to ``1e-10`` in phase (``kappa`` is smooth in both). For L2 (no period)
    ``(0, kappa at L2)``.
    """
    return _peak(reference, tuple(float(c) for c in np.asarray(normal, float).reshape(3)))


@functools.lru_cache(maxsize=32)
def _peak(reference: ReferenceOrbit, normal: tuple[float, float, float]) -> tuple[float, float]:
    n = np.array(normal)
    if not np.isfinite(reference.period):
        return 0.0, _kappa(reference, n, 0.0, 0.0)
    T = reference.period
    ts = T * np.arange(PEAK_GRID) / PEAK_GRID
    psis = np.pi * np.arange(AZIMUTH_GRID) / AZIMUTH_GRID
    normals = np.array([_rotated(n, p) for p in psis])
    grid = _kappa_grid(np.asarray(reference.state(ts), float)[:, 0:3], normals)
    i, j = np.unravel_index(int(np.argmax(grid)), grid.shape)
    res = minimize(lambda z: -_kappa(reference, n, z[0] * T, z[1]), np.array([ts[i] / T, psis[j]]),
                   method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 2000})
    best = float(-res.fun)
    if best < grid[i, j]:  # never worse than the grid
        return float(ts[i]), float(grid[i, j])
    return float(res.x[0] * T) % T, best


def tidal_peak_time(reference: ReferenceOrbit, normal: np.ndarray) -> float:
    """Maneuver time (Hill units, in ``[0, period)``) of the tidal peak of :func:`tidal_peak`."""
    return tidal_peak(reference, normal)[0]


def taut_orbit_times(reference: ReferenceOrbit, normal: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` maneuver times one period apart / ``samples``, the first at the tidal peak.

    Empty for L2 (the CM does not move). The samples cover one period, so the set is the same
    for every start phase up to the shift of the orbit's own time origin.
    """
    if not np.isfinite(reference.period):
        return np.zeros(0)
    t0 = tidal_peak_time(reference, normal)
    return t0 + reference.period * np.arange(samples) / samples
