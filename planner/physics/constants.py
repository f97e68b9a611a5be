"""Physical constants and the conversion between SI and nondimensional Hill units.

Hill units: time ``1/n``, length ``L_H = (mu_E / n^2)^(1/3)``,
acceleration ``L_H n^2``. Relative satellite positions are kept in metres with time in
Hill units, so the relative acceleration unit is ``m n^2`` and the force unit
``kg m n^2``. This module is the only place where these numbers are written down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

SIDEREAL_YEAR_S = 365.256363 * 86400.0
"""Sidereal year in seconds (IERS conventions)."""

N_EARTH_RADPS = 2.0 * math.pi / SIDEREAL_YEAR_S
"""Mean motion of the Earth about the Sun, rad/s (1.990986e-7)."""

MU_EARTH_M3PS2 = 3.986004418e14
"""Earth's gravitational parameter, m^3/s^2 (IERS 2010)."""

MU_EARTH_MOON_M3PS2 = 4.0350e14
"""Earth + Moon gravitational parameter, m^3/s^2 (a common alternative)."""

SECONDS_PER_DAY = 86400.0

EARTH_RADIUS_M = 6.371e6
"""Mean radius of the Earth, m (IUGG mean radius R1 = 6,371.0 km): the end of an orbit family
whose orbits come down to the Earth's surface."""

AU_M = 1.495978707e11
"""Astronomical unit, m (IAU 2012 Resolution B2)."""

GM_SUN_M3PS2 = 1.32712440018e20
"""Sun's gravitational parameter, m^3/s^2 (JPL DE405 value, as in IERS conventions 2010 table 1.1)."""

GM_EARTH_MOON_M3PS2 = 4.035032355e14
"""Earth + Moon gravitational parameter, m^3/s^2 (JPL DE430: 398600.435436 + 4902.800066 km^3/s^2)."""

EARTH_ECCENTRICITY = 0.0167086
"""Eccentricity of the Earth-Moon barycentre's orbit about the Sun at J2000 (Simon et al. 1994)."""

SOLAR_IRRADIANCE_WPM2 = 1361.0
"""Total solar irradiance at 1 AU, W/m^2 (Kopp and Lean 2011, solar minimum)."""

SPEED_OF_LIGHT_MPS = 299792458.0
"""Speed of light, m/s (exact, SI)."""

SOLAR_PRESSURE_1AU_NPM2 = SOLAR_IRRADIANCE_WPM2 / SPEED_OF_LIGHT_MPS
"""Solar radiation pressure on a perfectly absorbing surface facing the Sun at 1 AU, N/m^2 (4.540e-6)."""


Quantity = TypeVar("Quantity", float, np.ndarray)
"""A scalar or an array of values: every conversion keeps the kind it is given."""


@dataclass(frozen=True)
class Units:
    """Hill-unit system for a given mean motion and primary gravitational parameter.

    Parameters
    ----------
    n_radps
        Mean motion of the rotating frame, rad/s.
    mu_m3ps2
        Gravitational parameter of the small primary, m^3/s^2.
    """

    n_radps: float = N_EARTH_RADPS
    mu_m3ps2: float = MU_EARTH_M3PS2

    def __post_init__(self) -> None:
        for name in ("n_radps", "mu_m3ps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @property
    def length_m(self) -> float:
        """Hill length unit ``L_H = (mu / n^2)^(1/3)`` in metres."""
        return (self.mu_m3ps2 / self.n_radps**2) ** (1.0 / 3.0)

    @property
    def time_s(self) -> float:
        """Hill time unit ``1/n`` in seconds."""
        return 1.0 / self.n_radps

    @property
    def velocity_mps(self) -> float:
        """Hill velocity unit ``L_H n`` in m/s."""
        return self.length_m * self.n_radps

    @property
    def acceleration_mps2(self) -> float:
        """Hill acceleration unit ``L_H n^2`` in m/s^2."""
        return self.length_m * self.n_radps**2

    def time_to_hill(self, t_s: Quantity) -> Quantity:
        """Seconds to Hill time."""
        return t_s * self.n_radps

    def time_to_s(self, t_hill: Quantity) -> Quantity:
        """Hill time to seconds."""
        return t_hill / self.n_radps

    def days_to_hill(self, t_days: Quantity) -> Quantity:
        """Days to Hill time."""
        return t_days * SECONDS_PER_DAY * self.n_radps

    def hill_to_days(self, t_hill: Quantity) -> Quantity:
        """Hill time to days."""
        return t_hill / self.n_radps / SECONDS_PER_DAY

    def length_to_hill(self, x_m: Quantity) -> Quantity:
        """Metres to Hill length."""
        return x_m / self.length_m

    def km_to_hill(self, x_km: Quantity) -> Quantity:
        """Kilometres to Hill length."""
        return x_km * 1.0e3 / self.length_m

    def hill_to_km(self, x_hill: Quantity) -> Quantity:
        """Hill length to kilometres."""
        return x_hill * self.length_m / 1.0e3

    def rate_to_hill(self, w_radps: Quantity) -> Quantity:
        """Angular rate in rad/s to multiples of n."""
        return w_radps / self.n_radps

    def rate_to_radps(self, w_hill: Quantity) -> Quantity:
        """Angular rate in multiples of n to rad/s."""
        return w_hill * self.n_radps

    def speed_mps_to_rel(self, v_mps: Quantity) -> Quantity:
        """Relative speed in m/s to metres per Hill time."""
        return v_mps / self.n_radps

    def speed_rel_to_mps(self, v_rel: Quantity) -> Quantity:
        """Metres per Hill time to m/s."""
        return v_rel * self.n_radps

    def accel_mps2_to_rel(self, a_mps2: Quantity) -> Quantity:
        """Acceleration in m/s^2 to metres per Hill time squared."""
        return a_mps2 / self.n_radps**2

    def accel_rel_to_mps2(self, a_rel: Quantity) -> Quantity:
        """Metres per Hill time squared to m/s^2."""
        return a_rel * self.n_radps**2

    def force_n_to_rel(self, f_n: Quantity) -> Quantity:
        """Force in newtons to the relative force unit ``kg m n^2``."""
        return f_n / self.n_radps**2

    def force_rel_to_n(self, f_rel: Quantity) -> Quantity:
        """Relative force unit ``kg m n^2`` to newtons."""
        return f_rel * self.n_radps**2

    def as_dict(self) -> dict[str, float]:
        """The constants in the keys that exports use."""
        return {"n_radps": self.n_radps, "L_H_m": self.length_m, "mu_E_m3ps2": self.mu_m3ps2}


DEFAULT_UNITS = Units()
"""Sun-Earth Hill units with the Earth-only gravitational parameter."""
