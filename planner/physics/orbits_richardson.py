"""Third-order Richardson approximation of halo orbits, adapted to Hill's problem.

Richardson (1980), *Analytic construction of periodic orbits about the collinear points*,
Celest. Mech. 22, 241-253, writes the motion near a collinear point in coordinates centred on
the point and scaled by its distance ``gamma`` from the small primary, with the potential
expanded in Legendre polynomials:

    x'' - 2 y' - (1 + 2 c2) x = d/dx sum_{n>=3} c_n rho^n P_n(x / rho)
    y'' + 2 x' + (c2 - 1) y   = d/dy sum_{n>=3} c_n rho^n P_n(x / rho)
    z'' + c2 z                = d/dz sum_{n>=3} c_n rho^n P_n(x / rho)

**Hill's problem.** Put ``X = g (1 + x)``, ``Y = g y``, ``Z = g z`` with ``g = 3^(-1/3)`` (L2,
``x`` pointing away from the Earth) and keep the time unit ``1/n``. With ``e = (1, 0, 0)``,
``1/|R| = (1/g) sum_n (-1)^n rho^n P_n(x / rho)``, and since ``1/g^3 = 3`` the scaled potential of
``Phi = 3/2 X^2 - 1/2 Z^2 + 1/|R|`` is

    U = 3/2 (1 + x)^2 - 1/2 z^2 + 3 sum_{n>=0} (-1)^n rho^n P_n(x / rho).

The ``n = 1`` term cancels the linear part of ``3/2 (1 + x)^2``; the quadratic part is
``9/2 x^2 - 3/2 y^2 - 2 z^2`` (``G = diag(9, -3, -4)`` at L2), i.e. ``c2 = 4``; and the
higher terms give ``c_n = 3 (-1)^n`` for ``n >= 3``. These are the ``mu -> 0`` limits of
Richardson's L2 coefficients.

The third-order solution (Richardson 1980, eqs. for ``x, y, z`` with the amplitude constraint
``l1 Ax^2 + l2 Az^2 + Delta = 0`` and frequency ``lambda nu``, ``nu = 1 + s1 Ax^2 + s2 Az^2``) is
evaluated with these coefficients. Amplitudes here are Richardson's coefficients (in units
of ``g``), not the measured extents of :class:`planner.physics.orbits.PeriodicOrbit`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from planner.physics.hill import L2_X

C2 = 4.0
"""Quadratic Legendre coefficient of Hill's problem at L2."""


def legendre_coefficient(n: int) -> float:
    """``c_n`` of Hill's problem at L2: 4 for ``n = 2``, ``3 (-1)^n`` for ``n >= 3``."""
    if n < 2:
        raise ValueError("c_n is defined for n >= 2")
    return C2 if n == 2 else 3.0 * (-1.0) ** n


@functools.cache
def richardson_coefficients() -> dict[str, float]:
    """The coefficients of Richardson's third-order solution for Hill's problem at L2."""
    c2, c3, c4 = C2, legendre_coefficient(3), legendre_coefficient(4)
    lam = math.sqrt((2.0 - c2 + math.sqrt((c2 - 2.0) ** 2 + 4.0 * (c2 - 1.0) * (1.0 + 2.0 * c2))) / 2.0)
    k = (lam**2 + 1.0 + 2.0 * c2) / (2.0 * lam)
    delta = lam**2 - c2
    d1 = 3.0 * lam**2 / k * (k * (6.0 * lam**2 - 1.0) - 2.0 * lam)
    d2 = 8.0 * lam**2 / k * (k * (11.0 * lam**2 - 1.0) - 2.0 * lam)
    a21 = 3.0 * c3 * (k**2 - 2.0) / (4.0 * (1.0 + 2.0 * c2))
    a22 = 3.0 * c3 / (4.0 * (1.0 + 2.0 * c2))
    a23 = -3.0 * c3 * lam / (4.0 * k * d1) * (3.0 * k**3 * lam - 6.0 * k * (k - lam) + 4.0)
    a24 = -3.0 * c3 * lam / (4.0 * k * d1) * (2.0 + 3.0 * k * lam)
    b21 = -3.0 * c3 * lam / (2.0 * d1) * (3.0 * k * lam - 4.0)
    b22 = 3.0 * c3 * lam / d1
    d21 = -c3 / (2.0 * lam**2)
    p9 = 9.0 * lam**2 + 1.0 - c2
    q9 = 9.0 * lam**2 + 1.0 + 2.0 * c2
    a31 = -9.0 * lam / (4.0 * d2) * (4.0 * c3 * (k * a23 - b21) + k * c4 * (4.0 + k**2)) + p9 / (
        2.0 * d2
    ) * (3.0 * c3 * (2.0 * a23 - k * b21) + c4 * (2.0 + 3.0 * k**2))
    a32 = -1.0 / d2 * (
        9.0 * lam / 4.0 * (4.0 * c3 * (k * a24 - b22) + k * c4)
        + 1.5 * p9 * (c3 * (k * b22 + d21 - 2.0 * a24) - c4)
    )
    b31 = 3.0 / (8.0 * d2) * (
        8.0 * lam * (3.0 * c3 * (k * b21 - 2.0 * a23) - c4 * (2.0 + 3.0 * k**2))
        + q9 * (4.0 * c3 * (k * a23 - b21) + k * c4 * (4.0 + k**2))
    )
    b32 = 1.0 / d2 * (
        9.0 * lam * (c3 * (k * b22 + d21 - 2.0 * a24) - c4)
        + 3.0 / 8.0 * q9 * (4.0 * c3 * (k * a24 - b22) + k * c4)
    )
    d31 = 3.0 / (64.0 * lam**2) * (4.0 * c3 * a24 + c4)
    d32 = 3.0 / (64.0 * lam**2) * (4.0 * c3 * (a23 - d21) + c4 * (4.0 + k**2))
    den = 2.0 * lam * (lam * (1.0 + k**2) - 2.0 * k)
    s1 = (
        1.5 * c3 * (2.0 * a21 * (k**2 - 2.0) - a23 * (k**2 + 2.0) - 2.0 * k * b21)
        - 3.0 / 8.0 * c4 * (3.0 * k**4 - 8.0 * k**2 + 8.0)
    ) / den
    s2 = (
        1.5 * c3 * (2.0 * a22 * (k**2 - 2.0) + a24 * (k**2 + 2.0) + 2.0 * k * b22 + 5.0 * d21)
        + 3.0 / 8.0 * c4 * (12.0 - k**2)
    ) / den
    l1 = -1.5 * c3 * (2.0 * a21 + a23 + 5.0 * d21) - 3.0 / 8.0 * c4 * (12.0 - k**2) + 2.0 * lam**2 * s1
    l2 = 1.5 * c3 * (a24 - 2.0 * a22) + 9.0 / 8.0 * c4 + 2.0 * lam**2 * s2
    names = "lam k delta a21 a22 a23 a24 b21 b22 d21 a31 a32 b31 b32 d31 d32 s1 s2 l1 l2".split()
    values = (lam, k, delta, a21, a22, a23, a24, b21, b22, d21, a31, a32, b31, b32, d31, d32, s1, s2, l1, l2)
    return dict(zip(names, values, strict=True))


def richardson_ax(az: float) -> float:
    """In-plane amplitude (units of ``g``) from the constraint ``l1 Ax^2 + l2 Az^2 + Delta = 0``."""
    c = richardson_coefficients()
    ax2 = -(c["delta"] + c["l2"] * az**2) / c["l1"]
    if ax2 <= 0.0:
        raise ValueError("no real in-plane amplitude for this Az")
    return math.sqrt(ax2)


def richardson_state(ax: float, az: float, tau1: float, delta_n: float) -> tuple[np.ndarray, float]:
    """Hill-frame state (6,) at phase ``tau1`` and the period (Hill time) of the third-order solution.

    ``ax`` and ``az`` are Richardson's amplitudes in units of ``g = 3^(-1/3)``; ``delta_n = +1``
    is Richardson's class I (``z = +Az cos tau1`` to first order), ``-1`` class II. ``az = 0``
    with any ``ax`` gives the third-order planar Lyapunov orbit.
    """
    c = richardson_coefficients()
    lam, k = c["lam"], c["k"]
    w = lam * (1.0 + c["s1"] * ax**2 + c["s2"] * az**2)
    cx = (c["a23"] * ax**2 - c["a24"] * az**2, c["a31"] * ax**3 - c["a32"] * ax * az**2)
    cy = (c["b21"] * ax**2 - c["b22"] * az**2, c["b31"] * ax**3 - c["b32"] * ax * az**2)
    cz = delta_n * c["d21"] * ax * az, delta_n * (c["d32"] * az * ax**2 - c["d31"] * az**3)
    t = tau1
    x0 = c["a21"] * ax**2 + c["a22"] * az**2
    x = x0 - ax * math.cos(t) + cx[0] * math.cos(2 * t) + cx[1] * math.cos(3 * t)
    y = k * ax * math.sin(t) + cy[0] * math.sin(2 * t) + cy[1] * math.sin(3 * t)
    z = delta_n * az * math.cos(t) + cz[0] * (math.cos(2 * t) - 3.0) + cz[1] * math.cos(3 * t)
    vx = ax * math.sin(t) - 2 * cx[0] * math.sin(2 * t) - 3 * cx[1] * math.sin(3 * t)
    vy = k * ax * math.cos(t) + 2 * cy[0] * math.cos(2 * t) + 3 * cy[1] * math.cos(3 * t)
    vz = -delta_n * az * math.sin(t) - 2 * cz[0] * math.sin(2 * t) - 3 * cz[1] * math.sin(3 * t)
    g = L2_X
    state = np.array([g * (1.0 + x), g * y, g * z, g * w * vx, g * w * vy, g * w * vz])
    return state, 2.0 * math.pi / w


def richardson_halo(az: float, northern: bool) -> tuple[np.ndarray, float]:
    """Third-order seed of the halo orbit with Richardson amplitude ``az`` (Hill lengths).

    Returns the state at the ``y = 0`` crossing farther from the Earth (``tau1 = pi``), where
    ``|z|`` is largest, and the period. The northern branch (that crossing above the ecliptic)
    is Richardson's class II, ``delta_n = -1``, since at ``tau1 = pi`` ``z = -delta_n Az (1 + 2 d21 Ax)``
    to second order with ``d21 > 0``.
    """
    az_g = az / L2_X
    return richardson_state(richardson_ax(az_g), az_g, math.pi, -1.0 if northern else 1.0)


def richardson_bifurcation_ax() -> float:
    """Richardson's estimate of the halo bifurcation amplitude, ``sqrt(-Delta / l1) g`` (Hill lengths)."""
    return richardson_ax(0.0) * L2_X
