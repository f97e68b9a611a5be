"""The physically meaningful range of every number in a problem file.

A value outside its range is refused where it is read (:mod:`planner.problem.sections`), so
that everything ``check`` passes is a problem the solver can be given: no subnormal or
astronomically large mass, length or spin (whose nondimensional scales would underflow or
overflow), no integer literal of hundreds of digits. The bounds are generous: they admit
every formation from gram-scale satellites on centimetre tethers to thousand-tonne ones on
10 000 km tethers, and spins up to 1 rad/s (the model is a rigid-spin formation in Hill's
problem, whose mean motion is 2e-7 rad/s). ``docs/problem-files.md`` lists the same table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypedDict


@dataclass(frozen=True)
class Range:
    """A closed interval ``[low, high]``; with ``zero`` the value 0 is allowed too."""

    low: float
    high: float
    zero: bool = False

    def __call__(self, x: float) -> bool:
        return (self.zero and x == 0.0) or self.low <= x <= self.high

    @property
    def what(self) -> str:
        """The accepted values, for an error message."""
        kind = "a positive number" if self.low > 0.0 else "a number"
        text = f"{kind} in [{self.low:g}, {self.high:g}]"
        return f"0 or {text}" if self.zero else text

    def signed(self) -> Range:
        """The same bound on the magnitude: ``[-high, high]``."""
        return Range(-self.high, self.high)


MASS_KG = Range(1e-3, 1e6)
LENGTH_M = Range(1e-2, 1e7)
RATE_MPS = Range(1e-12, 1e3)
ACCEL_MPS2 = Range(1e-15, 10.0)
SPIN_RADPS = Range(1e-12, 1.0, zero=True)
TENSION_N = Range(1e-15, 1e6, zero=True)
USK_MPS2 = Range(1e-20, 1.0)
CM_BOX_KM = Range(1e-6, 1e7)
AMPLITUDE_KM = Range(1e-3, 1e7)
JACOBI = Range(-1e3, 1e3)
MU_M3PS2 = Range(1e9, 1e18)
TIME_REF_S = Range(1.0, 1e10)
DURATION_S = Range(1.0, 20 * 365.256363 * 86400.0)
ANGLE_DEG = Range(-360.0, 360.0)
WEIGHT = Range(0.0, 1e6)
NORMAL_COMPONENT = Range(-1e300, 1e300)

RANGES: dict[str, tuple[Range, str]] = {
    "masses_kg": (MASS_KG, "kg"), "lengths (initial, bounds, final, length_ref_m)": (LENGTH_M, "m"),
    "rate_max_mps": (RATE_MPS, "m/s"), "initial_rates_mps, final.rates_mps": (RATE_MPS.signed(), "m/s"),
    "accel_max_mps2": (ACCEL_MPS2, "m/s^2"), "final.accels_mps2": (ACCEL_MPS2.signed(), "m/s^2"),
    "spin_rate (magnitude, converted to rad/s)": (SPIN_RADPS, "rad/s"),
    "tension_min_N, tension_max_N": (TENSION_N, "N"), "usk_max_mps2, usk_ref_mps2": (USK_MPS2, "m/s^2"),
    "cm_box_km": (CM_BOX_KM, "km"), "ax_km, az_km": (AMPLITUDE_KM, "km"), "jacobi": (JACOBI, ""),
    "mu_E_m3ps2": (MU_M3PS2, "m^3/s^2"), "time_ref_s": (TIME_REF_S, "s"),
    "durations (converted to s)": (DURATION_S, "s"), "normal_azimuth_deg, phase_deg": (ANGLE_DEG, "deg"),
    "objective weights": (WEIGHT, ""),
}
"""Every range, by the keys it applies to (the table of ``docs/problem-files.md``)."""


class Checks(TypedDict):
    """Keyword arguments ``check`` and ``what`` of :meth:`planner.problem.reader.Table.number`."""

    check: Callable[[float], bool]
    what: str


def checker(r: Range) -> Checks:
    """``check`` and ``what`` keyword arguments of :meth:`planner.problem.reader.Table.number`."""
    return {"check": r, "what": r.what}
