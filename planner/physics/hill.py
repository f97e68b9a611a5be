"""Hill's restricted three-body problem (HRTBP) in nondimensional Hill units.

Frame: origin at the Earth, +x from the Sun to the Earth, +z along the Earth's orbital
angular momentum; the frame rotates at unit rate about +z.

Potential ``Phi(R) = 3/2 X^2 - 1/2 Z^2 + 1/|R|`` and equations of motion
``R'' + 2 z x R' = grad Phi(R) + a``. Each expression builder accepts CasADi ``SX``,
``MX`` or ``DM`` column vectors and returns an expression of the same kind; the
``*_fn`` functions return compiled :class:`casadi.Function` objects for numerical use.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from planner.lazy import lazy_module

if TYPE_CHECKING:
    import casadi as ca
else:
    ca = lazy_module("casadi")

Expr: TypeAlias = "ca.SX | ca.MX | ca.DM"
"""A CasADi expression: every builder here takes and returns ``SX``, ``MX`` or ``DM``."""

L2_X = 3.0 ** (-1.0 / 3.0)
"""Position of L2 on the +x axis (L1 is at ``-L2_X``)."""

JACOBI_L2 = 3.0 ** (4.0 / 3.0)
"""Jacobi constant of the L2 point, ``3^(4/3)``."""


def grad_phi(R: Expr) -> Expr:
    """Gradient of the Hill potential, ``(3X - X/r^3, -Y/r^3, -Z - Z/r^3)``."""
    r3 = ca.norm_2(R) ** 3
    return ca.vertcat(3.0 * R[0] - R[0] / r3, -R[1] / r3, -R[2] - R[2] / r3)


def hessian_phi(R: Expr) -> Expr:
    """Hessian of the Hill potential, ``G(R) = diag(3, 0, -1) + (3 R R^T - r^2 I) / r^5``."""
    r2 = ca.dot(R, R)
    r5 = r2 ** 2.5
    return ca.diag(ca.vertcat(3.0, 0.0, -1.0)) + (3.0 * (R @ R.T) - r2 * ca.DM.eye(3)) / r5


def d3phi(R: Expr, a: Expr, b: Expr) -> Expr:
    """Third derivative of the Hill potential contracted twice, ``D3Phi(R)[a, b]``.

    Only the ``1/r`` term contributes (the rest of the potential is quadratic):
    ``D3Phi[a, b] = 3 ((R.a) b + (R.b) a + (a.b) R) / r^5 - 15 (R.a)(R.b) R / r^7``.
    """
    r2 = ca.dot(R, R)
    r5 = r2 ** 2.5
    ra = ca.dot(R, a)
    rb = ca.dot(R, b)
    return 3.0 * (ra * b + rb * a + ca.dot(a, b) * R) / r5 - 15.0 * ra * rb * R / (r5 * r2)


def coriolis(V: Expr) -> Expr:
    """The Coriolis term ``2 z x V`` of the rotating frame."""
    return ca.vertcat(-2.0 * V[1], 2.0 * V[0], 0.0 * V[2])


def grad_phi_difference(R: Expr, d: Expr) -> Expr:
    """``grad Phi(R + d) - grad Phi(R)`` without cancellation for small ``d``.

    The quadratic part is exactly linear; the Kepler part is :func:`kepler_difference`.
    """
    return ca.vertcat(3.0 * d[0], 0.0 * d[1], -d[2]) + kepler_difference(R, d)


def kepler_difference(x: Expr, d: Expr) -> Expr:
    """``k(x + d) - k(x)`` of the Kepler field ``k(x) = -x / |x|^3``, without cancellation.

    Rewritten as ``-d / r1^3 + x (r1^3 - r0^3) / (r0^3 r1^3)`` with
    ``r1 - r0 = (2 x.d + d.d) / (r1 + r0)`` and ``r1^3 - r0^3 = (r1 - r0)(r1^2 + r1 r0 + r0^2)``,
    so no two O(1) numbers are subtracted when ``|d| << |x|``.
    """
    r0 = ca.norm_2(x)
    r1 = ca.norm_2(x + d)
    dr = (2.0 * ca.dot(x, d) + ca.dot(d, d)) / (r1 + r0)
    dr3 = dr * (r1 * r1 + r1 * r0 + r0 * r0)
    r03 = r0**3
    r13 = r1**3
    return -d / r13 + x * dr3 / (r03 * r13)


def hill_acceleration(R: Expr, V: Expr, a_extra: Expr | float = 0.0) -> Expr:
    """Acceleration ``R'' = grad Phi(R) - 2 z x R' + a_extra``."""
    return grad_phi(R) - coriolis(V) + a_extra


def jacobi_constant(R: Expr, V: Expr) -> Expr:
    """Jacobi constant ``C = 3 x^2 - z^2 + 2/r - v^2`` (equals ``2 Phi - v^2``)."""
    return 3.0 * R[0] ** 2 - R[2] ** 2 + 2.0 / ca.norm_2(R) - ca.dot(V, V)


def state_rhs(s: Expr) -> Expr:
    """Right-hand side of the first-order ballistic system, ``s = (R, V)``."""
    R, V = s[0:3], s[3:6]
    return ca.vertcat(V, hill_acceleration(R, V))


def variational_rhs(s: Expr, phi: Expr) -> tuple[Expr, Expr]:
    """State and state-transition-matrix derivatives, ``Phi' = A(s) Phi``.

    ``A = [[0, I], [G(R), Omega]]`` with ``Omega = [[0, 2, 0], [-2, 0, 0], [0, 0, 0]]``.
    """
    R = s[0:3]
    A = ca.blockcat(
        [[ca.DM.zeros(3, 3), ca.DM.eye(3)], [hessian_phi(R), ca.DM([[0, 2, 0], [-2, 0, 0], [0, 0, 0]])]]
    )
    return state_rhs(s), A @ phi


@functools.cache
def state_rhs_fn() -> ca.Function:
    """Compiled ``f(s) -> s'`` for the ballistic Hill problem."""
    s = ca.SX.sym("s", 6)
    return ca.Function("hill_rhs", [s], [state_rhs(s)], ["s"], ["sdot"])


@functools.cache
def variational_rhs_fn() -> ca.Function:
    """Compiled ``f(y) -> y'`` with ``y = (s, vec(Phi))`` (42 entries, column-major Phi)."""
    y = ca.SX.sym("y", 42)
    s = y[0:6]
    phi = ca.reshape(y[6:42], 6, 6)
    sdot, phidot = variational_rhs(s, phi)
    return ca.Function("hill_var_rhs", [y], [ca.vertcat(sdot, ca.vec(phidot))], ["y"], ["ydot"])


@functools.cache
def jacobi_fn() -> ca.Function:
    """Compiled Jacobi constant of a state ``s = (R, V)``."""
    s = ca.SX.sym("s", 6)
    return ca.Function("jacobi", [s], [jacobi_constant(s[0:3], s[3:6])], ["s"], ["C"])


def collinear_points() -> tuple[np.ndarray, np.ndarray]:
    """L1 and L2 positions, ``(-/+ 3^(-1/3), 0, 0)``."""
    return np.array([-L2_X, 0.0, 0.0]), np.array([L2_X, 0.0, 0.0])


def linearisation_l2() -> np.ndarray:
    """The 6x6 matrix of the equations linearised at L2."""
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    A[3:6, 0:3] = np.asarray(hessian_phi(ca.DM(collinear_points()[1])))
    A[3:6, 3:6] = np.array([[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    return A


def l2_characteristic_exponents() -> dict[str, float]:
    """Closed-form exponents at L2: ``lambda^4 - 2 lambda^2 - 27 = 0`` in plane, ``omega_z = 2``.

    With ``G = diag(9, -3, -4)`` the in-plane characteristic polynomial is
    ``lambda^4 + (4 - 9 + 3) lambda^2 - 27`` whose roots are ``lambda^2 = 1 +- sqrt(28)``.
    """
    root = math.sqrt(28.0)
    return {
        "real": math.sqrt(1.0 + root),
        "inplane_frequency": math.sqrt(root - 1.0),
        "vertical_frequency": 2.0,
    }
