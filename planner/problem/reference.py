"""The CM reference orbit of a problem: L2 itself or a periodic orbit of Hill's problem.

:func:`reference_orbit` turns an :class:`~planner.problem.spec.OrbitSpec` (km or Jacobi
constant, branch, start phase) into a :class:`ReferenceOrbit` that the simulator samples with
:meth:`ReferenceOrbit.state` and the transcription tracks through the smooth CasADi function
of :meth:`ReferenceOrbit.casadi_interpolant`. Time is Hill time measured from
the start of the maneuver; the orbit's own time origin (its ``state0`` on ``y = 0``) lies
``start_phase`` periods before it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from planner.errors import InputError
from planner.physics.constants import Units
from planner.physics.hill import L2_X
from planner.problem.spec import OrbitSpec

if TYPE_CHECKING:
    from planner.physics.orbits import PeriodicOrbit

SERIES_TOL = 1e-12
"""Target state error (Hill units) of the trigonometric interpolant at the midpoints between its
samples (see :func:`_series_coefficients`)."""

SERIES_MIN_SAMPLES = 32
"""Samples per period of the first trial."""

SERIES_MAX_SAMPLES = 8192
"""Samples per period beyond which the doubling stops."""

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

        The trigonometric interpolant of :meth:`state` (its discrete Fourier series through
        ``M`` equally spaced samples of one period, ``M`` doubled while the error at the
        midpoints between the samples falls, :func:`_series_coefficients`), evaluated at
        ``w (t + start_phase T)`` with the harmonics by the angle-addition recurrence. An SX
        expression of ``t`` (so a free final time keeps the NLP pure SX), periodic and
        infinitely differentiable, with no seam. Measured largest state error against
        :meth:`state` over several periods (tests/problem/test_reference.py): 1.5e-12 with 64
        samples for the halo orbit of Az = 120,000 km, 1.2e-11 with 32 for the vertical orbit of
        Az = 500,000 km (the error of the orbit's own dense output), 8e-13 with 256 for the
        Lyapunov orbit of Ax = 700,000 km (against 1e-11, 1e-11 and 3e-10 for the cubic B-spline
        through 2048 samples used before); its time derivative matches the velocity within
        1e-10. For L2 the function is constant.
        """
        if self.orbit is None:
            t = ca.SX.sym("t")
            return ca.Function("reference", [t], [ca.DM(_L2_STATE) + 0 * t], ["t"], ["s"])
        return _series(self.orbit, float(self.start_phase))


def _series_coefficients(orbit: PeriodicOrbit) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)``, each ``(K + 1, 6)``: ``s(t) = sum_k A_k cos(k w t) + B_k sin(k w t)``.

    The samples per period double from :data:`SERIES_MIN_SAMPLES` while the midpoint error is
    above :data:`SERIES_TOL` and still falls (by at least half per doubling: below that it is the
    orbit's own interpolation error, about 1e-11, that remains), up to :data:`SERIES_MAX_SAMPLES`.
    """
    period = orbit.period
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    m = SERIES_MIN_SAMPLES
    while m <= SERIES_MAX_SAMPLES:
        c = np.fft.rfft(orbit.state(period * np.arange(m) / m), axis=0) / m
        weight = np.full(c.shape[0], 2.0)
        weight[[0, -1]] = 1.0  # m even: the mean and the Nyquist term appear once
        A, B = weight[:, None] * c.real, -weight[:, None] * c.imag
        B[-1] = 0.0  # the Nyquist sine vanishes at the samples
        mid = period * (np.arange(m) + 0.5) / m
        phase = 2.0 * np.pi / period * np.outer(mid, np.arange(c.shape[0]))
        err = float(np.max(np.abs(np.cos(phase) @ A + np.sin(phase) @ B - orbit.state(mid))))
        if best is not None and err > 0.5 * best[0]:
            break
        best = (err, A, B)
        if err <= SERIES_TOL:
            break
        m *= 2
    assert best is not None
    return best[1], best[2]


@functools.lru_cache(maxsize=32)
def _series(orbit: PeriodicOrbit, start_phase: float) -> ca.Function:
    """Build (once per orbit and phase) the series of :meth:`ReferenceOrbit.casadi_interpolant`."""
    A, B = _series_coefficients(orbit)
    t = ca.SX.sym("t")
    theta = 2.0 * np.pi / orbit.period * (t + start_phase * orbit.period)
    c1, s1 = ca.cos(theta), ca.sin(theta)
    ck, sk = c1, s1
    out = ca.DM(A[0])
    for k in range(1, A.shape[0]):
        out = out + ca.DM(A[k]) * ck + ca.DM(B[k]) * sk
        ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
    return ca.Function("reference", [t], [out], ["t"], ["s"])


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
    from planner.physics.orbits import find_orbit  # the orbit solver, for periodic reference orbits

    orbit = find_orbit(spec.family, spec.parameter, spec.value, spec.branch, units)
    phase = spec.start_phase - math.floor(spec.start_phase)
    return ReferenceOrbit(spec.family, orbit.period, orbit, phase)
