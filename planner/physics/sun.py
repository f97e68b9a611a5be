"""The Sun seen from the primary in the uniformly rotating Hill frame, on a circular or elliptic orbit.

The Hill frame has its origin at the primary (the Earth, or the Earth-Moon barycentre) and rotates
uniformly at the mean motion ``n`` about ``+z``; Hill time ``t`` is ``n`` times seconds. On a
circular orbit the Sun stays on ``-x``. On an elliptic orbit of eccentricity ``e`` the frame's
``+x`` axis keeps pointing along the *mean* anomaly ``M = M0 + t`` (the direction a circular orbit
would have), while the primary is at the true anomaly ``f``; the Sun is then seen at the unit
vector and distance (Kepler's problem, e.g. Murray and Dermott, *Solar System Dynamics*, 1999,
sections 2.4 and 2.6)

    s_hat = -(cos(f - M), sin(f - M), 0),     |s| = a (1 - e cos E),
    E - e sin E = M,    cos f = (cos E - e) / (1 - e cos E),   sin f = sqrt(1 - e^2) sin E / (1 - e cos E).

This is the "time-dependent tidal field" form of the elliptic Hill problem (the frame is not
pulsating: lengths stay in metres and Hill units, and only the Sun's direction and distance vary).
Kepler's equation is solved by :data:`KEPLER_NEWTON_STEPS` Newton steps from
``E = M + e sin M``, which is a fixed expression graph: every function here takes CasADi
``SX``/``MX`` symbols or plain floats alike, so the simulator and the transcription evaluate the same
formulas.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from planner.lazy import lazy_module
from planner.physics.hill import Expr

if TYPE_CHECKING:
    import casadi as ca
else:
    ca = lazy_module("casadi")

KEPLER_NEWTON_STEPS = 4
"""Newton steps on Kepler's equation; from ``E = M + e sin M`` (error below ``e^2``) four steps reach
round-off for every ``e <= 0.1`` (the error squares each step)."""


def mean_anomaly_at_epoch(eccentricity: float, true_anomaly_rad: float) -> float:
    """Mean anomaly ``M0`` of the true anomaly ``f0`` at ``t = 0``.

    ``tan(E/2) = sqrt((1 - e) / (1 + e)) tan(f/2)`` and ``M = E - e sin E``.
    """
    e = float(eccentricity)
    E = 2.0 * math.atan2(math.sqrt(1.0 - e) * math.sin(0.5 * true_anomaly_rad),
                         math.sqrt(1.0 + e) * math.cos(0.5 * true_anomaly_rad))
    return E - e * math.sin(E)


def eccentric_anomaly(eccentricity: float, M: Expr) -> Expr:
    """``E`` solving Kepler's equation ``E - e sin E = M`` (Newton steps, see the module docstring)."""
    e = float(eccentricity)
    E = M + e * ca.sin(M)
    for _ in range(KEPLER_NEWTON_STEPS):
        E = E - (E - e * ca.sin(E) - M) / (1.0 - e * ca.cos(E))
    return E


def sun_geometry(eccentricity: float, mean_anomaly0: float, t: Expr) -> tuple[Expr, Expr]:
    """Unit vector from the primary to the Sun in the Hill frame, and the distance over ``a``.

    ``t`` is Hill time; ``mean_anomaly0`` is ``M`` at ``t = 0``. Returns ``(s_hat, rho)`` with
    ``rho = 1 - e cos E`` (exactly ``(-1, 0, 0)`` and ``1`` for ``e = 0``).
    """
    e = float(eccentricity)
    M = mean_anomaly0 + t
    E = eccentric_anomaly(e, M)
    rho = 1.0 - e * ca.cos(E)
    cos_f = (ca.cos(E) - e) / rho
    sin_f = math.sqrt(1.0 - e * e) * ca.sin(E) / rho
    cos_fm = cos_f * ca.cos(M) + sin_f * ca.sin(M)
    sin_fm = sin_f * ca.cos(M) - cos_f * ca.sin(M)
    return ca.vertcat(-cos_fm, -sin_fm, 0.0 * cos_fm), rho
