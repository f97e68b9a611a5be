"""Tension of a formation left spinning rigidly once the reels stop, over every orientation.

After the reels stop, the formation keeps its shape and (to the first order that the
terminal condition can use) spins rigidly at its inertial rate ``W`` about its normal ``n``,
which stays fixed in inertial space. Seen from the Hill frame two angles then run through
all their values: the in-plane orientation ``theta`` (at rate ``W``) and the azimuth ``psi``
of the whole configuration about +z (at rate -1, because the frame turns once a year); the
CM moreover goes round its reference orbit. A final state "stays taut at every orientation"
when the rigid-spin tension of every tether is above the floor for all of them.

The tension of tether ``k`` follows from ``A T = b`` (:func:`planner.physics.formation.tension_system`
with ``ldot = lddot = 0``): ``A`` does not change under a rigid rotation and ``b`` is
quadratic in the rotated positions, so for fixed ``psi`` and CM position
``T_k(theta) = a_k + b_k cos 2 theta + c_k sin 2 theta`` up to the third-order gravity terms
(relative size ``l / L_H``); ``a, b, c`` follow from ``theta = 0, pi/4, pi/2`` and
``min_theta T_k = a_k - sqrt(b_k^2 + c_k^2)`` exactly. The dependence on ``psi`` (period pi)
and on the orbit phase is sampled: :data:`PSI_SAMPLES` azimuths and the CM positions given.
For an equilateral triangle in the ecliptic plane at L2 the result is the rigid-triangle law
``T = (m L / 3)(W^2 + 2 + 12 cos 2 phi)`` at its minimum over ``phi``, ``(m L / 3)(W^2 - 10)``.

Where along the orbit that minimum is lowest follows from the tidal field alone
(:func:`critical_spin_squared`): the taut-after-stop condition includes the orbit point where it
is largest (:mod:`planner.problem.taut`).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from planner.physics import formation as fm

PSI_SAMPLES = 4
"""Azimuths about +z sampled over ``[0, pi)`` (the tension has period ``pi`` in ``psi``). The
azimuthal variation is first order in the tilt of the spin axis and small (0.5 % of ``m L W^2 / 3``
at 8 degrees, see the tests), far below that along the orbit, so four samples suffice away from
the orbit's tidal peak."""

PEAK_PSI_SAMPLES = 12
"""Azimuths at the orbit's tidal peak, where a plan that ends near the critical spin keeps a least
tension only a few per cent of ``m L W^2 / 3`` above the floor: with four samples the minimum
over the azimuth was missed by 0.3 % of the floor on deploy-min-time (5 degrees of tilt), more
than the verification's 0.1 % margin. Twelve miss at most ``1 - cos(pi / 12) = 3.4 %`` of the
azimuthal amplitude, about 0.04 % of the floor there."""

_Z = np.array([0.0, 0.0, 1.0])


def _rotate_about(axis: ca.SX | np.ndarray, angle: float, r: ca.SX) -> ca.SX:
    """Rotate each column of ``r`` by ``angle`` about the unit ``axis`` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    cols = [c * r[:, i] + s * ca.cross(axis, r[:, i]) + (1 - c) * ca.dot(axis, r[:, i]) * axis
            for i in range(r.shape[1])]
    return ca.horzcat(*cols)


def _min_over_theta(formation: fm.Formation, R: ca.DM | ca.SX | ca.MX, r: ca.SX, nvec: ca.SX,
                    spin: ca.SX) -> ca.SX:
    """``min_theta T_k`` of the rigid spin about ``nvec`` at rate ``spin`` (closed form)."""
    omega = spin * nvec - ca.DM(_Z)
    zero = ca.DM.zeros(formation.n_tethers)
    tens = []
    for theta in (0.0, np.pi / 4, np.pi / 2):
        rt = _rotate_about(nvec, theta, r)
        vt = ca.horzcat(*[ca.cross(omega, rt[:, i]) for i in range(formation.n_satellites)])
        A, b = fm.tension_system(formation, R, rt, vt, fm.tether_lengths(formation, rt), zero, zero)
        tens.append(ca.solve(A, b))
    a = 0.5 * (tens[0] + tens[2])
    bb = 0.5 * (tens[0] - tens[2])
    cc = tens[1] - a
    return a - ca.sqrt(bb**2 + cc**2 + 1e-30 * a**2)


def rigid_spin_min_tensions(formation: fm.Formation, r: ca.SX, v: ca.SX,
                            cm_positions: Sequence[np.ndarray | ca.SX | ca.MX],
                            psi_samples: int | Sequence[int] = PSI_SAMPLES) -> ca.SX:
    """Least rigid-spin tension per tether, azimuth sample and CM position.

    Parameters
    ----------
    formation
        Masses and tether graph (a triangle: the normal is that of the triangle).
    r, v
        Final positions and velocities relative to the CM (``3 x S``, metres, metres per
        Hill time); ``W`` is their inertial spin rate about the normal.
    cm_positions
        CM positions (Hill units) at which the condition must hold, e.g. samples of the
        reference orbit.
    psi_samples
        Number of azimuths about +z, one for all CM positions or one per position.

    Returns
    -------
    casadi.SX
        ``K * sum of the azimuth counts`` tensions in ``kg m n^2`` (tether fastest, then
        azimuth, then CM position).
    """
    nvec = fm.triangle_normal(r)
    spin = fm.inertial_spin_rate(formation, r, v, nvec)
    counts = [psi_samples] * len(cm_positions) if isinstance(psi_samples, int) else list(psi_samples)
    least = _min_over_theta_function(formation, r.shape[1]) if isinstance(r, ca.SX) else None
    out = []
    for R, count in zip(cm_positions, counts, strict=True):
        for j in range(count):
            psi = np.pi * j / count
            c, s = np.cos(psi), np.sin(psi)
            Rz = ca.DM([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            R_ = R if isinstance(R, ca.SX | ca.MX) else ca.DM(R)
            out.append(_min_over_theta(formation, R_, Rz @ r, Rz @ nvec, spin) if least is None
                       else least(R_, Rz @ r, Rz @ nvec, spin))
    return ca.vertcat(*out)


def _min_over_theta_function(formation: fm.Formation, n_sat: int) -> ca.Function:
    """:func:`_min_over_theta` as a function of ``(R, r, nvec, spin)``.

    Called on SX arguments it expands to the expression :func:`_min_over_theta` builds (the same
    operations: the same graph and values), built once instead of at every azimuth and CM
    position (deploy's terminal rows: 36 of them, 0.06 s instead of 1.0 s).
    """
    R, r, n, w = ca.SX.sym("R", 3), ca.SX.sym("r", 3, n_sat), ca.SX.sym("n", 3), ca.SX.sym("w")
    return ca.Function("min_over_theta", [R, r, n, w], [_min_over_theta(formation, R, r, n, w)])


def inertial_tidal_tensor(R: np.ndarray) -> np.ndarray:
    """Gravity-gradient tensor of the Sun and the Earth at the CM position ``R`` (Hill units, ``n^2``).

    Hill's potential ``Phi = (3/2) x^2 - (1/2) z^2 + 1/|R|`` holds the centrifugal term
    ``(x^2 + y^2) / 2`` of the rotating frame; without it the Sun's tide is ``x^2 - (y^2 + z^2) / 2``
    and the Earth's (at the origin) ``(3 u u^T - I) / |R|^3`` with ``u = R / |R|``, so

        G(R) = diag(2, -1, -1) + (3 u u^T - I) / |R|^3,

    ``diag(8, -4, -4)`` at L2 (``|R|^3 = 1/3``). A body spinning about an inertially fixed axis
    feels this field (the Hill frame's own turn at rate 1 is then no fictitious force).
    """
    R = np.asarray(R, dtype=float).reshape(3)
    r = float(np.linalg.norm(R))
    u = R / r
    return np.diag([2.0, -1.0, -1.0]) + (3.0 * np.outer(u, u) - np.eye(3)) / r**3


def critical_spin_squared(R: np.ndarray, normal: np.ndarray) -> float:
    """Least squared spin (``n^2``) at which a rigid equilateral triangle of equal masses stays taut.

    With ``lambda_1 >= lambda_2`` the eigenvalues of the tidal tensor
    (:func:`inertial_tidal_tensor`) restricted to the spin plane (normal ``normal``), the
    tidal force on a satellite at in-plane angle ``phi`` from the first eigenvector has the
    radial part ``m r (g0 + a cos 2 phi)`` with ``g0 = (lambda_1 + lambda_2) / 2`` and
    ``a = (lambda_1 - lambda_2) / 2``. Two tethers at 30 degrees from the radius carry the
    centripetal force: the isotropic part adds ``(m L / 3) g0`` to every tension and the
    anisotropic part ``(m L / 3) 2 a cos 2 phi`` (the rigid-triangle law of the module
    docstring: ``g0 = 2``, ``a = 6`` at L2), so

        min_phi T = (m L / 3) (W^2 - kappa),   kappa = 2 a - g0 = (lambda_1 - 3 lambda_2) / 2,

    to first order in ``L / |R|``. ``kappa = 10`` in the ecliptic at L2 (``W = sqrt(10)``).
    """
    n = np.asarray(normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    e1, e2, _ = fm.plane_basis(n)
    P = np.column_stack([e1, e2])
    lam = np.linalg.eigvalsh(P.T @ inertial_tidal_tensor(R) @ P)
    return float(0.5 * (lam[1] - 3.0 * lam[0]))
