"""The CM reference orbit of a problem: L2 itself or a periodic orbit of Hill's problem.

:func:`reference_orbit` turns an :class:`~planner.planning.spec.OrbitSpec` (km or Jacobi
constant, branch, start phase) into a :class:`ReferenceOrbit` that the simulator samples with
:meth:`ReferenceOrbit.state` and the transcription tracks through the smooth CasADi function
of :meth:`ReferenceOrbit.casadi_interpolant` (DESIGN section 4). Time is Hill time measured from
the start of the maneuver; the orbit's own time origin (its ``state0`` on ``y = 0``) lies
``start_phase`` periods before it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.errors import InputError
from planner.physics.constants import Units
from planner.physics.hill import L2_X
from planner.physics.orbits import PeriodicOrbit, find_orbit
from planner.planning.spec import OrbitSpec

INTERPOLANT_SAMPLES = 2048
"""Samples per period of the B-spline interpolant (cubic, error ~ h^4 |R''''| / 384)."""

_PAD = 8
"""Samples added beyond each end of the period so the spline has no end effects at the seam."""

_L2_STATE = np.array([L2_X, 0.0, 0.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class ReferenceOrbit:
    """Reference trajectory of the CM in Hill units.

    Attributes
    ----------
    family
        ``"l2"``, ``"lyapunov"``, ``"halo"`` or ``"vertical"``.
    period
        Period in Hill time (``inf`` for L2).
    orbit
        The periodic orbit (``None`` for L2).
    start_phase
        Fraction of a period between the orbit's ``state0`` and the maneuver's ``t = 0``.
    """

    family: str
    period: float
    orbit: PeriodicOrbit | None
    start_phase: float = 0.0

    def state(self, t_hill: float | np.ndarray) -> np.ndarray:
        """Reference state at maneuver time ``t_hill``: (6,) for a scalar, (N, 6) for N times."""
        t_arr = np.asarray(t_hill, dtype=float)
        if self.orbit is None:
            return np.broadcast_to(_L2_STATE, t_arr.shape + (6,)).copy()
        return self.orbit.state(t_arr + self.start_phase * self.period)

    def casadi_interpolant(self) -> ca.Function:
        """``casadi.Function('reference', [t], [s])``: Hill time (scalar) -> 6-state (column).

        A cubic B-spline (CasADi ``interpolant``, ``bspline``) through
        :data:`INTERPOLANT_SAMPLES` samples of :meth:`state` over one period, padded by a few
        samples beyond both ends, evaluated at ``fmod(t + start_phase T, T)`` (wrapped into
        ``[0, T)``). It is twice continuously differentiable inside a period and continuous with
        a derivative jump of the order of the interpolation error across the wrap. Measured
        largest state error against :meth:`state` over several periods
        (tests/planning/test_reference.py): about 1e-11 for the halo orbit of Az = 120,000 km and
        the vertical orbit of Az = 500,000 km, 3e-10 (velocity; 2e-11 position) for the
        Lyapunov orbit of Ax = 700,000 km; its time
        derivative matches the velocity to ~1e-10. For L2 the function is constant.
        """
        if self.orbit is None:
            t = ca.MX.sym("t")
            return ca.Function("reference", [t], [ca.DM(_L2_STATE) + 0 * t], ["t"], ["s"])
        return _bspline(self.orbit, float(self.start_phase))


@functools.lru_cache(maxsize=32)
def _bspline(orbit: PeriodicOrbit, start_phase: float) -> ca.Function:
    """Build (once per orbit and phase) the B-spline of :meth:`ReferenceOrbit.casadi_interpolant`."""
    period = orbit.period
    h = period / INTERPOLANT_SAMPLES
    grid = h * np.arange(-_PAD, INTERPOLANT_SAMPLES + _PAD + 1)
    values = orbit.state(grid)
    spline = ca.interpolant("reference_spline", "bspline", [grid.tolist()], values.ravel(order="C").tolist())
    t = ca.MX.sym("t")
    tau = ca.fmod(t + start_phase * period, period)
    tau = ca.if_else(tau < 0, tau + period, tau)
    return ca.Function("reference", [t], [spline(tau)], ["t"], ["s"])


def reference_orbit(spec: OrbitSpec, units: Units) -> ReferenceOrbit:
    """The reference orbit that ``spec`` names, with amplitudes converted by ``units``.

    ``family = "l2"`` gives the CM fixed at L2 (``parameter`` and ``value`` are ignored);
    otherwise ``parameter`` is ``"ax_km"`` (``(x_max - x_min) / 2``), ``"az_km"`` (``max |z|``) or
    ``"jacobi"`` and selects the family member (:func:`planner.physics.orbits.find_orbit`).

    Raises
    ------
    InputError
        Missing parameter or value, a non-finite start phase, or an orbit outside its family's
        range (the message states the range).
    """
    if not math.isfinite(spec.start_phase):
        raise InputError(f"orbit start_phase must be a finite fraction of a period, not {spec.start_phase!r}")
    if spec.family == "l2":
        return ReferenceOrbit("l2", math.inf, None, 0.0)
    if spec.parameter is None or spec.value is None:
        raise InputError(
            f"the {spec.family} reference orbit needs a parameter (ax_km, az_km or jacobi) and a value"
        )
    orbit = find_orbit(spec.family, spec.parameter, spec.value, spec.branch, units)
    phase = spec.start_phase - math.floor(spec.start_phase)
    return ReferenceOrbit(spec.family, orbit.period, orbit, phase)
