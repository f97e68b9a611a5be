"""Forces the planning model leaves out: the elliptic orbit, the exact restricted problem, solar pressure.

The planning model is Hill's problem on a circular orbit with no solar radiation pressure (SRP).
A :class:`ForceModel` switches on, each independently:

- ``eccentricity > 0``: the primary on an elliptic orbit. In the uniformly rotating Hill frame
  (:mod:`planner.physics.sun`) the Sun's tidal field becomes time dependent; with Hill's
  (second-order) expansion of the Sun's gravity the acceleration of a point ``R`` (Hill units) is

      g(R, t) = (X, Y, 0) + Q(t) R - R / |R|^3,     Q(t) = rho^-3 (3 s_hat s_hat^T - I),

  where ``(X, Y, 0)`` is the centrifugal term of the frame rotating at ``n``, ``s_hat`` and ``rho``
  the Sun's direction and distance over ``a`` (``Q = diag(2, -1, -1)`` on the circular orbit, and
  ``g`` reduces to ``grad Phi`` of :mod:`planner.physics.hill`). Hill units keep ``GM_sun / a^3 = 1``.
- ``gravity = "cr3bp"``: the circular (or elliptic) restricted three-body problem of the Sun and the
  primary without Hill's expansion, in the same frame and units (origin at the primary):

      g(R, t) = (X, Y, 0) + k_p kepler(R) + k_s (kepler(R - s) - kepler(-s)),    kepler(x) = -x / |x|^3,

  with ``k_p = GM_p / mu``, ``k_s = GM_sun / mu`` (``mu`` the unit system's parameter),
  ``s = a rho s_hat`` and ``a = ((GM_sun + GM_p) / mu)^(1/3)`` (Kepler's third law at the mean motion
  ``n`` of the unit system; Szebehely, *Theory of Orbits*, 1967, chapter 1). The primary is the Earth
  (mass ratio 3.0035e-6) or the Earth-Moon barycentre with the Moon's mass added (3.0404e-6). Every
  difference ``g(R + d) - g(R)`` is formed by :func:`planner.physics.hill.kepler_difference`, never by
  subtracting two O(1) accelerations.
- ``srp``: solar radiation pressure (Montenbruck and Gill, *Satellite Orbits*, 2000, section 3.4)
  on Sun-facing flat plates, ``a_i = P (AU / d)^2 Cr_i A_i / m_i`` directed away from the Sun, with
  ``P = 1361 W/m^2 / c`` at 1 AU and ``d`` the Sun's distance from the centre of mass (the direction
  and distance at the CM serve every satellite: across a formation of kilometres they change by
  ``1e-8`` relative). A tether of diameter ``D`` is a straight cylinder whose projected area is
  ``D |d_k x u|``; its load ``P (AU / d)^2 Cr_t D |d_k x u| u`` is split equally between its two
  ends (the resultant of a uniform load on a straight tether). Eclipses are ignored: near L2 the
  Earth's umbra ends about 1.4e6 km behind the Earth and the orbits considered circle the
  Sun-Earth line at 1e5 km or more, so they are in sunlight throughout.

Every builder takes CasADi ``SX``/``MX``/``DM`` arguments (or floats for the time), so the
simulator and the transcription evaluate the same expressions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from planner.lazy import lazy_module
from planner.physics import hill
from planner.physics.constants import (
    AU_M,
    GM_EARTH_MOON_M3PS2,
    GM_SUN_M3PS2,
    MU_EARTH_M3PS2,
    SOLAR_PRESSURE_1AU_NPM2,
    Units,
)
from planner.physics.hill import Expr
from planner.physics.sun import mean_anomaly_at_epoch, sun_geometry

if TYPE_CHECKING:
    import casadi as ca
else:
    ca = lazy_module("casadi")

GRAVITY_MODELS = ("hill", "cr3bp")
"""Names of the gravity models: Hill's expansion, or the exact restricted three-body problem."""

PRIMARY_GM_M3PS2 = {"earth": MU_EARTH_M3PS2, "earth-moon": GM_EARTH_MOON_M3PS2}
"""Gravitational parameter of each primary of the restricted problem, m^3/s^2."""

TETHER_SRP_SMOOTHING = 1e-9
"""Relative floor under ``|d_k x u| / |d_k|`` that keeps the tether load differentiable when a tether
points at the Sun (a bias of ``1e-9`` of the load at most)."""


@dataclass(frozen=True)
class SolarPressure:
    """Solar radiation pressure parameters: per-satellite flat plates and optional tether loads."""

    area_m2: tuple[float, ...]
    """Sun-facing area of each satellite, m^2."""
    reflectivity: tuple[float, ...]
    """Radiation-pressure coefficient ``Cr`` of each satellite, in [1, 2] (1 absorbs, 2 mirrors)."""
    tether_diameter_m: float = 0.0
    """Tether diameter, m (0: no tether load)."""
    tether_reflectivity: float = 1.0
    """``Cr`` of the tethers."""
    pressure_npm2: float = SOLAR_PRESSURE_1AU_NPM2
    """Pressure on an absorbing surface at 1 AU, N/m^2."""

    def __post_init__(self) -> None:
        if len(self.area_m2) != len(self.reflectivity):
            raise ValueError("solar pressure needs one area and one reflectivity per satellite")
        if any(not (math.isfinite(a) and a >= 0.0) for a in self.area_m2):
            raise ValueError("satellite areas must be finite and non-negative")
        if any(not (1.0 <= c <= 2.0) for c in (*self.reflectivity, self.tether_reflectivity)):
            raise ValueError("radiation-pressure coefficients Cr must lie in [1, 2]")
        if not (math.isfinite(self.tether_diameter_m) and self.tether_diameter_m >= 0.0):
            raise ValueError("the tether diameter must be finite and non-negative")


@dataclass(frozen=True)
class ForceModel:
    """Which forces act beyond the planning model (the default is the planning model itself)."""

    gravity: str = "hill"
    primary: str = "earth"
    eccentricity: float = 0.0
    true_anomaly_deg: float = 0.0
    """True anomaly of the primary at ``t = 0`` (0: perihelion)."""
    srp: SolarPressure | None = field(default=None)

    def __post_init__(self) -> None:
        if self.gravity not in GRAVITY_MODELS:
            raise ValueError(f"gravity must be one of {', '.join(GRAVITY_MODELS)}")
        if self.primary not in PRIMARY_GM_M3PS2:
            raise ValueError(f"primary must be one of {', '.join(PRIMARY_GM_M3PS2)}")
        if self.primary != "earth" and self.gravity != "cr3bp":
            raise ValueError('a primary other than the Earth needs gravity = "cr3bp"')
        if not (0.0 <= self.eccentricity < 0.1):
            raise ValueError("the eccentricity must lie in [0, 0.1)")
        if not math.isfinite(self.true_anomaly_deg):
            raise ValueError("the true anomaly must be finite")

    @property
    def is_planning_model(self) -> bool:
        """Hill's problem, circular orbit, no solar pressure (as in :mod:`planner.physics.formation`)."""
        return self.gravity == "hill" and self.eccentricity == 0.0 and self.srp is None

    @property
    def time_dependent(self) -> bool:
        """Whether the forces depend on time (only through the elliptic orbit)."""
        return self.eccentricity > 0.0

    @property
    def mean_anomaly0(self) -> float:
        """Mean anomaly at ``t = 0``."""
        return mean_anomaly_at_epoch(self.eccentricity, math.radians(self.true_anomaly_deg))

    def mass_ratio(self) -> float:
        """``GM_p / (GM_sun + GM_p)`` of the primary."""
        gm = PRIMARY_GM_M3PS2[self.primary]
        return gm / (GM_SUN_M3PS2 + gm)

    def semi_major_axis_hill(self, units: Units) -> float:
        """The primary's semi-major axis in Hill lengths, from Kepler's third law at the frame's rate."""
        return ((GM_SUN_M3PS2 + PRIMARY_GM_M3PS2[self.primary]) / units.mu_m3ps2) ** (1.0 / 3.0)

    def sun_geometry(self, t: Expr | float | None) -> tuple[Expr, Expr]:
        """Sun direction from the primary and distance over ``a`` at Hill time ``t``."""
        if self.eccentricity == 0.0:
            return ca.DM([-1.0, 0.0, 0.0]), ca.DM(1.0)
        if t is None:
            raise ValueError("an elliptic orbit's forces need the time")
        return sun_geometry(self.eccentricity, self.mean_anomaly0, t)


def tidal_matrix(model: ForceModel, t: Expr | float | None) -> Expr:
    """Hill's tidal matrix ``Q(t) = rho^-3 (3 s_hat s_hat^T - I)`` of the Sun (Hill units)."""
    s_hat, rho = model.sun_geometry(t)
    return (3.0 * (s_hat @ s_hat.T) - ca.DM.eye(3)) / rho**3


def _centrifugal(R: Expr) -> Expr:
    """Centrifugal acceleration ``(X, Y, 0)`` of the frame rotating at unit rate."""
    return ca.vertcat(R[0], R[1], 0.0 * R[2])


def sun_position(model: ForceModel, units: Units, t: Expr | float | None) -> Expr:
    """Position of the Sun relative to the primary (Hill lengths)."""
    s_hat, rho = model.sun_geometry(t)
    return model.semi_major_axis_hill(units) * rho * s_hat


def gravity_acceleration(model: ForceModel, units: Units, t: Expr | float | None, R: Expr) -> Expr:
    """Gravity plus centrifugal acceleration ``g(R, t)`` at ``R`` (Hill units; Coriolis not included)."""
    if model.gravity == "hill":
        return _centrifugal(R) + tidal_matrix(model, t) @ R - R / ca.norm_2(R) ** 3
    k_p = PRIMARY_GM_M3PS2[model.primary] / units.mu_m3ps2
    k_s = GM_SUN_M3PS2 / units.mu_m3ps2
    s = sun_position(model, units, t)
    kepler_p = -R / ca.norm_2(R) ** 3
    return _centrifugal(R) + k_p * kepler_p + k_s * hill.kepler_difference(-s, R)


def gravity_difference(model: ForceModel, units: Units, t: Expr | float | None, R: Expr, d: Expr) -> Expr:
    """``g(R + d, t) - g(R, t)`` without cancellation (Hill units)."""
    if model.gravity == "hill":
        return _centrifugal(d) + tidal_matrix(model, t) @ d + hill.kepler_difference(R, d)
    k_p = PRIMARY_GM_M3PS2[model.primary] / units.mu_m3ps2
    k_s = GM_SUN_M3PS2 / units.mu_m3ps2
    s = sun_position(model, units, t)
    return _centrifugal(d) + k_p * hill.kepler_difference(R, d) + k_s * hill.kepler_difference(R - s, d)


def solar_flux_direction(model: ForceModel, units: Units, t: Expr | float | None,
                         R: Expr) -> tuple[Expr, Expr]:
    """Unit vector away from the Sun at the CM ``R`` and the pressure factor ``(AU / d)^2``."""
    x = R - sun_position(model, units, t)
    dist = ca.norm_2(x)
    return x / dist, (AU_M / (dist * units.length_m)) ** 2


def srp_forces(model: ForceModel, units: Units, t: Expr | float | None, R: Expr, r: Expr,
               edges: tuple[tuple[int, int], ...]) -> Expr:
    """Solar-pressure force on each satellite (``3 x S``, newtons), tether loads split to their ends.

    ``r`` holds the satellite positions relative to the CM in metres.
    """
    srp = model.srp
    if srp is None:
        raise ValueError("this force model has no solar pressure")
    S = len(srp.area_m2)
    u, flux = solar_flux_direction(model, units, t, R)
    p = srp.pressure_npm2 * flux
    cols = [p * srp.reflectivity[i] * srp.area_m2[i] * u for i in range(S)]
    if srp.tether_diameter_m > 0.0:
        for a, b in edges:
            dk = r[:, b] - r[:, a]
            c = ca.cross(dk, u)
            proj = ca.sqrt(ca.dot(c, c) + TETHER_SRP_SMOOTHING**2 * ca.dot(dk, dk))
            half = 0.5 * p * srp.tether_reflectivity * srp.tether_diameter_m * proj * u
            cols[a] = cols[a] + half
            cols[b] = cols[b] + half
    return ca.horzcat(*cols)
