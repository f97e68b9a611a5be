"""The whole L2 families of Hill's problem: origins, skeletons, monotonic segments, member search.

A family's *skeleton* is the list of knots of its pseudo-arclength continuation
(:mod:`planner.physics.orbits_continuation`) from its origin -- L2 itself for the Lyapunov and
vertical families, the bifurcation orbit for the halo family -- to its end, with every extremum of
``Ax``, ``Az`` and the Jacobi constant inserted as a knot. Hill's problem has no parameter, so the
skeletons are constants of the problem: :mod:`planner.physics.orbits_tables` holds them as
computed by :func:`build_family` (``benchmarks/orbit_families.py`` regenerates that module; a test
re-runs the continuation and compares), and the requested member is always corrected afresh.

Between two folds a quantity is monotonic along the family: a *segment*. Segments are numbered
from 1 at the family's origin. A value taken on several segments is found on the one asked for,
by default the first (nearest the origin), by Brent's method along the chord between the two
bracketing knots, every trial a pseudo-arclength correction normal to that chord.

How each family ends (found by continuing past the end with the Earth's radius floor lowered):

* ``lyapunov`` -- the orbits grow (mostly along ``y``) while their near-Earth crossing approaches
  the Earth; the family is cut where they reach 0.1 AU (C = -6.09, closest approach 10,800 km,
  before the Earth's surface, which comes at C of about -8.6). With a point-mass Earth it
  continues to ``C -> -inf``, the closest approach shrinking towards a collision (Henon 1969,
  A&A 1, 223, family a; tabulated down to C = -110 by Batkhin's Hill2D data set).
* ``halo`` -- ``Az`` and ``C`` pass extrema and the orbits narrow towards a rectilinear collision
  orbit with the Earth (closest approach -> 0 just past C = 1.692; the Hill limit of the
  Earth-Moon halo families that "extend from each libration point to the nearest primary",
  Howell 1984, Celest. Mech. 32, 53); cut at the Earth's surface just before.
* ``vertical`` -- the figure eights grow without bound (``C -> -inf``, the period tends to ``2 pi``
  from below, the node slowly approaches the Earth: continued to C = -712, Az = 27 L_H); cut at
  0.1 AU from the Earth.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner.lazy import lazy_module
from planner.physics.hill import L2_X, jacobi_fn, l2_characteristic_exponents
from planner.physics.orbits_continuation import (
    FAMILIES,
    FamilyDef,
    FamilyRun,
    Knot,
    between,
    continue_family,
    corrected_at,
    insert_folds,
    measure,
)
from planner.physics.orbits_richardson import richardson_halo
from planner.physics.orbits_shooting import CorrectionFailed, HalfOrbit, correct

if TYPE_CHECKING:
    from scipy import optimize
else:
    optimize = lazy_module("scipy.optimize")

_LYAPUNOV_FIRST_X0 = L2_X + 0.005
_VERTICAL_FIRST_VZ0 = 0.02
_HALO_FIRST_Z0 = 0.01


def linear_seed(name: str) -> np.ndarray:
    """Seed of the first continued member: the linear solution at L2 (planar, vertical) or
    Richardson's third-order halo orbit."""
    if name == "lyapunov":
        lam = l2_characteristic_exponents()["inplane_frequency"]
        k = (lam**2 + 9.0) / (2.0 * lam)
        a = _LYAPUNOV_FIRST_X0 - L2_X
        return np.array([_LYAPUNOV_FIRST_X0, 0.0, 0.0, 0.0, -k * lam * a, 0.0])
    if name == "vertical":
        return np.array([L2_X, 0.0, 0.0, 0.0, 0.0, _VERTICAL_FIRST_VZ0])
    return richardson_halo(_HALO_FIRST_Z0, northern=True)[0]


def first_member(defn: FamilyDef) -> tuple[Knot, np.ndarray]:
    """The seed corrected with its ``start`` component held fixed, and ``dF/du`` there."""
    unk = list(defn.unknowns)
    normal = np.zeros(len(unk))
    normal[unk.index(defn.start)] = 1.0
    knot, jac, _ = corrected_at(defn, linear_seed(defn.name)[unk], normal)
    return knot, jac


def l2_origin() -> Knot:
    """The zero-amplitude limit of the planar and vertical families: L2 at rest (a bracket end)."""
    s = np.array([L2_X, 0.0, 0.0, 0.0, 0.0, 0.0])
    return Knot(s, math.pi / 2.0, 0.0, 0.0, float(jacobi_fn()(s)), L2_X, L2_X)


def vertical_coupling(half: HalfOrbit) -> float:
    """``dvz/dz0`` over the half orbit of a planar orbit (the STM entry ``Phi[5, 2]``).

    For a planar symmetric orbit the out-of-plane block of the half-period STM
    ``W = [[a, b], [c, d]]`` gives the monodromy block ``[[d, b], [c, a]] W`` whose trace is
    ``2 (1 + 2 b c)``: a pair of monodromy eigenvalues passes through 1 (vertical stability
    index 1, trace 2) where ``c = 0``, and there a vertical displacement ``z0`` keeps
    ``vz = 0`` at the half period -- the halo bifurcation (``b = 0`` is the other, axial, one).
    """
    assert half.stm_half is not None
    return float(half.stm_half[5, 2])


def _planar_at(x0: float, guess: np.ndarray) -> HalfOrbit:
    s = np.array(guess, dtype=float)
    s[0] = x0
    return correct(s, (4,), (3,), 1)


@functools.cache
def halo_bifurcation_member() -> Knot:
    """The Lyapunov orbit where the halo family branches off, located by Brent's method on ``c``
    in ``x0`` (which increases along the Lyapunov family) between two skeleton knots."""
    knots = skeleton("lyapunov")
    prev = None
    for k in knots[1:]:
        c = vertical_coupling(_planar_at(float(k.state0[0]), k.state0))
        if prev is not None and prev[1] < 0.0 <= c:
            break
        prev = (k, c)
    else:
        raise CorrectionFailed("no halo bifurcation on the Lyapunov family")
    a = prev[0]

    def guess(x0: float) -> np.ndarray:
        w = (x0 - a.state0[0]) / (k.state0[0] - a.state0[0])
        return (1.0 - w) * a.state0 + w * k.state0

    def c_of(x0: float) -> float:
        return vertical_coupling(_planar_at(x0, guess(x0)))

    x_bif = optimize.brentq(c_of, float(a.state0[0]), float(k.state0[0]), xtol=1e-15,
                            rtol=4 * np.finfo(float).eps)
    return measure(_planar_at(x_bif, guess(x_bif)))


def build_family(name: str) -> FamilyRun:
    """Continue ``name`` from its origin to its end (seconds to a minute; see the module docs)."""
    defn = FAMILIES[name]
    origin = halo_bifurcation_member() if name == "halo" else l2_origin()
    first, jac = first_member(defn)
    knots, end = continue_family(defn, first, jac)
    knots.insert(0, origin)
    folds = insert_folds(defn, knots)
    return FamilyRun(name, tuple(knots), end, folds)


@functools.cache
def family(name: str) -> FamilyRun:
    """The family's skeleton: the tabulated one, or (without a table) :func:`build_family`."""
    from planner.physics import orbits_tables

    table = orbits_tables.TABLES.get(name)
    if table is None:
        return build_family(name)
    defn = FAMILIES[name]
    knots = [l2_origin()] if name != "halo" else []
    n = len(defn.unknowns)
    for row in table.rows:
        s = np.zeros(6)
        s[list(defn.unknowns)] = row[:n]
        t_half, ax, az, jac, r_min, r_max = (float(v) for v in row[n:])
        knots.append(Knot(s, t_half, ax, az, jac, r_min, r_max))
    return FamilyRun(name, tuple(knots), table.end, dict(table.folds))


def skeleton(name: str) -> tuple[Knot, ...]:
    """The knots of a family from its origin to its end."""
    return family(name).knots


@dataclass(frozen=True)
class Segment:
    """A stretch of a family between folds of one quantity, on which the quantity is monotonic.

    ``number`` counts from 1 at the family's origin; ``first`` and ``last`` are knot indices;
    ``start`` and ``end`` the quantity there (Hill units, in arclength order).
    """

    number: int
    first: int
    last: int
    start: float
    end: float

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies on the segment (the family's origin itself excluded)."""
        lo, hi = sorted((self.start, self.end))
        if self.first == 0 and value == self.start:
            return False
        return lo <= value <= hi


@functools.cache
def segments(name: str, quantity: str) -> tuple[Segment, ...]:
    """The monotonic segments of ``quantity`` along a family, from its origin to its end."""
    run = family(name)
    cuts = [0, *run.folds.get(quantity, ()), len(run.knots) - 1]
    return tuple(
        Segment(i + 1, a, b, run.knots[a].value(quantity), run.knots[b].value(quantity))
        for i, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True))
    )


def value_range(name: str, quantity: str) -> tuple[float, float]:
    """Smallest and largest value of ``quantity`` over the whole family (Hill units)."""
    values = [v for seg in segments(name, quantity) for v in (seg.start, seg.end)]
    return min(values), max(values)


def locate(name: str, quantity: str, target: float, segment: Segment) -> Knot:
    """The member of ``segment`` whose ``quantity`` equals ``target`` (the caller checks it lies on
    the segment): Brent's method along the chord between the bracketing knots (each trial a
    pseudo-arclength correction normal to the chord), so the result is a corrected orbit."""
    defn = FAMILIES[name]
    knots = skeleton(name)[segment.first : segment.last + 1]
    values = [k.value(quantity) - target for k in knots]
    i = next(j for j in range(len(values) - 1) if values[j] * values[j + 1] <= 0.0)
    a, b = knots[i], knots[i + 1]
    if values[i + 1] == 0.0 and (i + 1 > 0 or segment.first > 0):
        return b
    trials: dict[float, Knot] = {0.0: a, 1.0: b}
    last: list[tuple[float, Knot]] = []

    def f(sigma: float) -> float:
        if sigma not in trials:
            trials[sigma] = between(defn, a, b, sigma, last[-1] if last else None)
            last.append((sigma, trials[sigma]))
        return trials[sigma].value(quantity) - target

    sigma = optimize.brentq(f, 0.0, 1.0, xtol=1.0e-14, rtol=4.0 * np.finfo(float).eps, maxiter=80)
    f(sigma)
    return trials[sigma]
