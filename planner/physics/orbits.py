"""Periodic orbits of Hill's problem around L2: planar Lyapunov, halo and vertical families.

Orbits are found by differential correction of symmetric half orbits on the
state transition matrix (:mod:`planner.physics.orbits_shooting`) and pseudo-arclength
continuation of each family from its origin to its end (:mod:`planner.physics.orbits_continuation`,
:mod:`planner.physics.orbits_families`); the halo family starts at its bifurcation from the planar
Lyapunov family, seeded by Richardson's third-order solution adapted to Hill's problem
(:mod:`planner.physics.orbits_richardson`). Everything is in Hill units (time ``1/n``, length
``L_H``); :func:`find_orbit` accepts kilometres.

Every value a family takes can be asked for. Where the quantity folds along the family (the halo
family's ``Ax``, ``Az`` and Jacobi constant, the vertical family's ``Ax``) a value can belong to
several members: they are told apart by the *segment*, the stretch between two folds numbered
from 1 at the family's origin, and the default is the first segment that has the value, the
member nearest the origin. A value outside the family is refused with its range and why the
family ends there.

Definitions used throughout (and by the ``tetherplan orbit`` command):

* ``Ax`` -- half the x-extent of the orbit, ``(x_max - x_min) / 2``;
* ``Az`` -- the largest out-of-plane excursion, ``max |z|`` over the orbit (halo, vertical);
* ``state0`` -- the initial state, always on ``y = 0`` with ``x > 0``:
  Lyapunov: the crossing farthest from the Earth (``x0 = x_max``, ``vy0 < 0``);
  halo: the crossing farthest from the Earth, which is where ``|z|`` is largest, so
  ``z0 = +Az`` (northern branch) or ``-Az`` (southern branch, the mirror image in ``z``);
  vertical: the node of the figure eight on the ``x`` axis (``y = z = 0``, ``vx = 0``, ``vz0 > 0``).
* ``t = 0`` of :meth:`PeriodicOrbit.state` is at ``state0``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics.constants import DEFAULT_UNITS, EARTH_RADIUS_M, Units
from planner.physics.orbits_continuation import FAMILIES, FAR_AU, Knot
from planner.physics.orbits_families import (
    Segment,
    family,
    halo_bifurcation_member,
    locate,
    segments,
    value_range,
)
from planner.physics.orbits_shooting import CorrectionFailed, propagate

if TYPE_CHECKING:
    from scipy.integrate import OdeSolution

BRANCHES = ("northern", "southern")
_MIRROR_Z = np.array([1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
_NO_MIRROR = np.ones(6)


@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """A periodic orbit of Hill's problem (Hill units throughout).

    Attributes
    ----------
    family
        ``"lyapunov"``, ``"halo"`` or ``"vertical"``.
    branch
        ``"northern"`` or ``"southern"`` for a halo orbit, ``None`` otherwise.
    period
        Period in Hill time units (``2 pi`` is one sidereal year).
    state0
        Initial state ``(x, y, z, vx, vy, vz)`` on ``y = 0`` with ``x > 0`` (module docstring).
    jacobi
        Jacobi constant ``C = 3 x^2 - z^2 + 2/r - v^2``.
    monodromy
        State transition matrix over one period from ``state0``.
    monodromy_eigenvalues
        Its six eigenvalues, by decreasing modulus (reciprocal pairs, one pair at 1).
    closure_error
        ``|s(T) - s(0)|`` of the one-period integration that backs :meth:`state`.
    ax, az
        ``(x_max - x_min) / 2`` and ``max |z|`` over the orbit, Hill lengths.
    r_min
        Closest approach to the Earth's centre over the orbit, Hill lengths.
    segment
        The segment of the family (module docstring) the orbit was selected on.
    segments
        Every segment on which the selecting value lies (more than one past a fold).
    """

    family: str
    branch: str | None
    period: float
    state0: np.ndarray
    jacobi: float
    monodromy: np.ndarray
    monodromy_eigenvalues: np.ndarray
    closure_error: float
    ax: float
    az: float
    r_min: float
    segment: int
    segments: tuple[int, ...]
    _dense: OdeSolution = field(repr=False)
    _sign: np.ndarray = field(repr=False)

    def state(self, t: float | np.ndarray) -> np.ndarray:
        """State at Hill time ``t`` (any real, wrapped modulo the period): (6,) or (N, 6).

        Backed by the DOP853 dense output of a one-period integration at rtol 1e-13, atol 1e-14;
        agrees with a direct integration to about 1e-11 (measured in the tests).
        """
        t_arr = np.asarray(t, dtype=float)
        tau = np.mod(t_arr, self.period)
        out = (self._dense(tau.ravel()).T * self._sign).reshape(t_arr.shape + (6,))
        return out


def _build(family_name: str, member: Knot, branch: str | None, segment: int = 1,
           on: tuple[int, ...] = (1,)) -> PeriodicOrbit:
    """Integrate the corrected member over one period: monodromy, closure, dense interpolant."""
    s0 = member.state0
    period = 2.0 * member.t_half
    s_end, _, dense = propagate(s0, period, dense=True, tight=True)
    _, monodromy, _ = propagate(s0, period, stm=True)
    assert monodromy is not None and dense is not None
    eig = np.linalg.eigvals(monodromy)
    eig = eig[np.lexsort((np.angle(eig), -np.abs(eig)))]
    sign = _MIRROR_Z if branch == "southern" else _NO_MIRROR
    mono = monodromy * np.outer(sign, sign)
    for arr in (eig, mono):
        arr.setflags(write=False)
    state0 = s0 * sign + 0.0  # no negative zeros
    state0.setflags(write=False)
    return PeriodicOrbit(
        family_name, branch, period, state0, member.jacobi, mono, eig, float(np.linalg.norm(s_end - s0)),
        member.ax, member.az, member.r_min, segment, on, dense, sign,
    )


_NAMES = {"ax": "Ax", "az": "Az", "jacobi": "Jacobi constant"}
_SYMBOLS = {"ax": "Ax", "az": "Az", "jacobi": "C"}


def _check_family(family_name: str, quantity: str) -> None:
    if family_name not in FAMILIES:
        raise InputError(f"unknown orbit family {family_name!r}; choose one of lyapunov, halo, vertical")
    if quantity not in FAMILIES[family_name].quantities:
        allowed = ", ".join(FAMILIES[family_name].quantities)
        raise InputError(f"the {family_name} family is selected by {allowed}, not {quantity}")


def family_end(family_name: str, units: Units = DEFAULT_UNITS) -> str:
    """Why the family ends where it does (a clause for messages and help)."""
    run = family(family_name)
    last = run.knots[-1]
    if run.end == "surface":
        why = f"where its orbits reach the Earth's surface (closest approach {EARTH_RADIUS_M / 1e3:,.0f} km)"
    else:
        near = units.hill_to_km(last.r_min)
        why = (f"where its orbits reach {FAR_AU:g} AU from the Earth (closest approach {near:,.0f} km), "
               "beyond which Hill's problem no longer approximates the Sun-Earth system")
    beyond = {
        "lyapunov": "with a point-mass Earth it continues to C -> -inf, towards a collision",
        "halo": "just beyond, the family ends in a collision orbit with the Earth",
        "vertical": "the family itself grows without bound, C -> -inf",
    }[family_name]
    return f"{why}; {beyond}"


def _fmt(quantity: str, value: float, scale: float, unit: str) -> str:
    return f"{_SYMBOLS[quantity]} = {value * scale:.6g}{unit}"


def _range_error(family_name: str, quantity: str, value: float, scale: float, unit: str) -> InputError:
    lo, hi = value_range(family_name, quantity)
    segs = segments(family_name, quantity)
    first, end = segs[0].start, segs[-1].end
    origin = "its bifurcation off the Lyapunov family" if family_name == "halo" else "L2"
    open_lo = "(" if first == lo else "["
    close_hi = ")" if first == hi else "]"
    return InputError(
        f"{_NAMES[quantity]} {value * scale:.6g}{unit} is outside the {family_name} family: it takes "
        f"{open_lo}{lo * scale:.6g}, {hi * scale:.6g}{close_hi}{unit} from {origin} "
        f"({_fmt(quantity, first, scale, unit)}) to its end at {_fmt(quantity, end, scale, unit)}, "
        f"{family_end(family_name)}"
    )


def _select(
    family_name: str, quantity: str, value: float, segment: int | None, scale: float = 1.0, unit: str = ""
) -> tuple[Segment, tuple[int, ...]]:
    """The segment to search (raise :class:`InputError` unless ``value`` lies on the family)."""
    name = _NAMES[quantity]
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number")
    if quantity != "jacobi" and value <= 0.0:
        raise InputError(f"{name} must be positive, got {value * scale:.6g}{unit}")
    segs = segments(family_name, quantity)
    on = tuple(seg.number for seg in segs if seg.contains(value))
    if not on:
        raise _range_error(family_name, quantity, value, scale, unit)
    if segment is None:
        return segs[on[0] - 1], on
    if segment not in on:
        listing = "; ".join(
            f"segment {seg.number}: {seg.start * scale:.6g} to {seg.end * scale:.6g}{unit}"
            for seg in segs if seg.number in on
        )
        raise InputError(
            f"{name} {value * scale:.6g}{unit} is not on segment {segment} of the {family_name} family; "
            f"it lies on {listing}"
        )
    return segs[segment - 1], on


@functools.lru_cache(maxsize=128)
def periodic_orbit(
    family: str, quantity: str, value: float, branch: str | None = "northern", segment: int | None = None
) -> PeriodicOrbit:
    """The member of ``family`` with ``quantity`` equal to ``value`` (Hill units), cached.

    Parameters
    ----------
    family
        ``"lyapunov"``, ``"halo"`` or ``"vertical"``.
    quantity
        ``"ax"`` (``(x_max - x_min) / 2``), ``"az"`` (``max |z|``; halo and vertical) or
        ``"jacobi"``.
    value
        The requested value in Hill units.
    branch
        ``"northern"`` or ``"southern"`` (halo only; ignored for the other families).
    segment
        Where ``quantity`` folds, the segment (counted from 1 at the family's origin) to take the
        member from; ``None`` takes the first that has the value.

    Raises
    ------
    InputError
        Unknown family or branch, a quantity the family is not selected by, a value outside
        the family (the message states its range and why it ends), or a segment without it.
    SolveError
        The differential corrector failed (not expected inside the family).
    """
    return _periodic_orbit(family, quantity, float(value), branch, segment, 1.0, "")


def _periodic_orbit(
    family_name: str, quantity: str, value: float, branch: str | None, segment: int | None,
    scale: float, unit: str,
) -> PeriodicOrbit:
    _check_family(family_name, quantity)
    if family_name != "halo":
        branch = None
    elif branch not in BRANCHES:
        raise InputError(f"unknown halo branch {branch!r}; choose northern or southern")
    seg, on = _select(family_name, quantity, value, segment, scale, unit)
    try:
        return _build(family_name, locate(family_name, quantity, value, seg), branch, seg.number, on)
    except CorrectionFailed as exc:  # not expected inside the family
        what = f"{family_name} orbit with {quantity} = {value:.6g} (Hill units)"
        raise SolveError(f"{what} not found: {exc}") from exc


def find_orbit(
    family: str, parameter: str, value: float, branch: str = "northern", units: Units = DEFAULT_UNITS,
    segment: int | None = None,
) -> PeriodicOrbit:
    """Select an orbit by ``parameter`` in ``("ax_km", "az_km", "jacobi")`` (km or dimensionless).

    ``segment`` as in :func:`periodic_orbit`. The range check is made here so that error
    messages quote kilometres.
    """
    quantity, value_hill = check_selection(family, parameter, value, branch, units, segment)
    return periodic_orbit(family, quantity, value_hill, branch, segment)


def check_selection(
    family: str, parameter: str, value: float, branch: str | None = "northern", units: Units = DEFAULT_UNITS,
    segment: int | None = None,
) -> tuple[str, float]:
    """Every check :func:`find_orbit` makes before it corrects an orbit; ``(quantity, value)`` in Hill units.

    The family, the parameter, the branch and the value's range (from the tabulated family
    skeleton of :mod:`planner.physics.orbits_tables`, no integration) are checked with the same
    messages as :func:`find_orbit`'s. What remains for :func:`find_orbit` is the differential
    correction of the member, which the continuation that tabulated the family found convergent
    along all of it.

    Raises
    ------
    InputError
        As :func:`find_orbit` for a bad family, parameter, branch, value or segment.
    """
    quantity = {"ax_km": "ax", "az_km": "az", "jacobi": "jacobi"}.get(parameter)
    if quantity is None:
        raise InputError(f"unknown orbit parameter {parameter!r}; choose ax_km, az_km or jacobi")
    _check_family(family, quantity)
    if family == "halo" and branch not in BRANCHES:
        raise InputError(f"unknown halo branch {branch!r}; choose northern or southern")
    value_f = float(value)
    if quantity == "jacobi":
        _select(family, quantity, value_f, segment)
        return quantity, value_f
    scale = units.hill_to_km(1.0)
    _select(family, quantity, value_f / scale, segment, scale, " km")
    return quantity, value_f / scale


@functools.cache
def halo_bifurcation() -> PeriodicOrbit:
    """The planar Lyapunov orbit at which the halo family bifurcates (a pair of monodromy
    eigenvalues passes through 1: the vertical stability index crosses 1, trace 2)."""
    return _build("lyapunov", halo_bifurcation_member(), None)
