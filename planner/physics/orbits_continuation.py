"""Pseudo-arclength continuation of the symmetric L2 families of Hill's problem.

A family member is fixed by the *unknowns* ``u`` -- the components of its symmetric initial state
that are not zero by symmetry -- subject to the half-orbit conditions ``F(u) = 0`` (components
``targets`` vanish at the next symmetric crossing, :mod:`planner.physics.orbits_shooting`).
``F`` has one equation fewer than ``u``, so the members form a curve; its tangent ``t`` is the
null vector of ``dF/du`` (the last right singular vector), oriented like the previous one. Each
step predicts ``u + ds t`` and corrects on the hyperplane through the prediction normal to ``t``
(Keller's pseudo-arclength condition), which passes folds of any one component or quantity. The
step grows while the corrector converges in few iterations and is halved when it fails.

Families and their symmetric initial states (Hill units):

* ``lyapunov`` -- planar, ``(x0, 0, 0, 0, vy0, 0)`` at the ``y = 0`` crossing farthest from the Earth;
  unknowns ``x0, vy0``; ``vx = 0`` at the next crossing. Starts at L2 (linear solution).
* ``halo`` -- ``(x0, 0, z0, 0, vy0, 0)`` at the ``y = 0`` crossing farthest from the Earth (northern
  branch: ``z0 > 0``); unknowns ``x0, z0, vy0``; ``vx = vz = 0`` at the next crossing. Starts at its
  bifurcation from the Lyapunov family, seeded by Richardson's third-order solution.
* ``vertical`` -- figure-eight orbits, ``(x0, 0, 0, 0, vy0, vz0)`` at the node on the ``x`` axis with
  ``vz0 > 0``; unknowns ``x0, vy0, vz0``; ``y = vx = 0`` at the next ``z = 0`` crossing. Starts at L2.

Every family is continued until its orbits reach the Earth's surface (closest approach to the
Earth's centre equal to :data:`planner.physics.constants.EARTH_RADIUS_M`) or reach
:data:`FAR_AU` from the Earth, where Hill's problem, which drops terms of relative order
``r / (1 AU)``, stops being a model of the Sun-Earth system. The last member is located on that
boundary exactly (Brent's method along the last step); so is every extremum of ``Ax``, ``Az`` and
the Jacobi constant along the family (the folds), by a bounded scalar search.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner.lazy import lazy_module
from planner.physics.constants import AU_M, DEFAULT_UNITS, EARTH_RADIUS_M
from planner.physics.hill import jacobi_fn
from planner.physics.orbits_shooting import CorrectionFailed, HalfOrbit, correct_on_plane, extrema, propagate

if TYPE_CHECKING:
    from scipy import optimize
else:
    optimize = lazy_module("scipy.optimize")

QUANTITIES = ("ax", "az", "jacobi")

FAR_AU = 0.1
"""Largest distance from the Earth (AU) to which a family is continued."""

R_SURFACE = DEFAULT_UNITS.length_to_hill(EARTH_RADIUS_M)
"""The Earth's radius in Hill lengths (default units: Earth's gravitational parameter)."""

R_FAR = DEFAULT_UNITS.length_to_hill(FAR_AU * AU_M)
"""``FAR_AU`` in Hill lengths."""

DS_FIRST = 0.01
"""First arclength step (in the space of the unknowns, Hill units)."""

DS_MAX = 0.1
"""Largest arclength step: keeps the knots close enough for a corrector started on the chord."""

DS_MIN = 1.0e-6
"""Smallest step before the continuation gives up."""

MAX_STEPS = 400


@dataclass(frozen=True)
class FamilyDef:
    """How one family is corrected and continued (indices into the 6-state).

    ``axis``: coordinate whose zero ends the half orbit; ``unknowns``: components a member is
    fixed by; ``targets``: components zeroed at the half orbit; ``start``: the component that
    increases along the family at its origin; ``quantities``: what a member can be selected by.
    """

    name: str
    axis: int
    unknowns: tuple[int, ...]
    targets: tuple[int, ...]
    start: int
    quantities: tuple[str, ...]


FAMILIES: dict[str, FamilyDef] = {
    "lyapunov": FamilyDef("lyapunov", 1, (0, 4), (3,), 0, ("ax", "jacobi")),
    "halo": FamilyDef("halo", 1, (0, 2, 4), (3, 5), 2, QUANTITIES),
    "vertical": FamilyDef("vertical", 2, (0, 4, 5), (1, 3), 5, QUANTITIES),
}


@dataclass(frozen=True, eq=False)
class Knot:
    """One member of a family: initial state, half period and measured quantities (Hill units).

    ``ax = (x_max - x_min) / 2``, ``az = max |z|``, ``r_min`` and ``r_max`` the closest and farthest
    distance from the Earth over the orbit.
    """

    state0: np.ndarray
    t_half: float
    ax: float
    az: float
    jacobi: float
    r_min: float
    r_max: float

    def value(self, quantity: str) -> float:
        """The knot's ``ax``, ``az``, ``jacobi``, ``r_min`` or ``r_max``."""
        return float(getattr(self, quantity))


def measure(half: HalfOrbit) -> Knot:
    """Quantities of a corrected half orbit (the other half is its mirror image)."""
    _, _, sol = propagate(half.state0, half.t_half, dense=True)
    assert sol is not None
    x_lo, x_hi = extrema(sol, half.t_half, lambda y: y[0])
    _, z_hi = extrema(sol, half.t_half, lambda y: np.abs(y[2]))
    r_lo, r_hi = extrema(sol, half.t_half, lambda y: np.linalg.norm(y[:3], axis=0))
    jac = float(jacobi_fn()(half.state0))
    return Knot(half.state0.copy(), half.t_half, 0.5 * (x_hi - x_lo), z_hi, jac, r_lo, r_hi)


def corrected_at(defn: FamilyDef, point: np.ndarray, normal: np.ndarray) -> tuple[Knot, np.ndarray, int]:
    """The member on the hyperplane through ``point`` (unknowns) normal to ``normal``.

    Returns the measured member, ``dF/du`` there and the corrector's iteration count.
    """
    s = np.zeros(6)
    s[list(defn.unknowns)] = point
    half, jac, its = correct_on_plane(s, defn.unknowns, defn.targets, defn.axis, normal)
    return measure(half), jac, its


def between(defn: FamilyDef, a: Knot, b: Knot, sigma: float, near: tuple[float, Knot] | None = None) -> Knot:
    """The member at fraction ``sigma`` of the chord from ``a`` to ``b`` (corrected normal to it).

    ``near = (sigma_k, k)``, a member already corrected at another fraction, starts Newton from
    ``k`` moved along the chord to the hyperplane at ``sigma`` (a point of that hyperplane
    nearer the family than the chord itself: fewer iterations).
    """
    unk = list(defn.unknowns)
    ua, ub = a.state0[unk], b.state0[unk]
    chord = ub - ua
    start = ua + sigma * chord if near is None else near[1].state0[unk] + (sigma - near[0]) * chord
    return corrected_at(defn, start, chord / np.linalg.norm(chord))[0]


def tangent(jac: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Unit null vector of ``jac`` (the family's tangent), oriented along ``previous``."""
    t = np.linalg.svd(jac)[2][-1]
    return t if float(t @ previous) >= 0.0 else -t


@dataclass(frozen=True)
class FamilyRun:
    """A continued family: its knots from the origin to the end, and why it ends there.

    ``end`` is ``"surface"`` (the last orbit grazes the Earth's surface) or ``"far"`` (it reaches
    :data:`FAR_AU`); ``folds`` maps each quantity to the knot indices where it has an extremum.
    """

    name: str
    knots: tuple[Knot, ...]
    end: str
    folds: dict[str, tuple[int, ...]]


def _end_cause(k: Knot) -> str | None:
    if k.r_min <= R_SURFACE:
        return "surface"
    if k.r_max >= R_FAR:
        return "far"
    return None


def _boundary(defn: FamilyDef, a: Knot, b: Knot, cause: str) -> Knot:
    """The member between ``a`` and ``b`` exactly on the end boundary (Brent on the chord)."""
    key, level = ("r_min", R_SURFACE) if cause == "surface" else ("r_max", R_FAR)
    trials: dict[float, Knot] = {0.0: a, 1.0: b}

    def g(sigma: float) -> float:
        if sigma not in trials:
            trials[sigma] = between(defn, a, b, sigma)
        return trials[sigma].value(key) - level

    root = optimize.brentq(g, 0.0, 1.0, xtol=1.0e-13, rtol=4.0 * np.finfo(float).eps)
    g(root)
    return trials[root]


def continue_family(defn: FamilyDef, first: Knot, jac: np.ndarray) -> tuple[list[Knot], str]:
    """Pseudo-arclength continuation from the corrected member ``first`` to the family's end.

    ``jac`` is ``dF/du`` at ``first``; the initial tangent points towards increasing
    ``defn.start``. Returns the knots (``first`` included) and the end cause.
    """
    unk = list(defn.unknowns)
    start = np.zeros(len(unk))
    start[unk.index(defn.start)] = 1.0
    t = tangent(jac, start)
    knots, ds = [first], DS_FIRST
    for _ in range(MAX_STEPS):
        u = knots[-1].state0[unk]
        while True:
            try:
                knot, jac_new, its = corrected_at(defn, u + ds * t, t)
                if its <= 6:
                    break
            except (CorrectionFailed, np.linalg.LinAlgError):
                pass
            ds *= 0.5
            if ds < DS_MIN:
                raise CorrectionFailed(f"{defn.name} continuation stalled after {len(knots)} members")
        cause = _end_cause(knot)
        if cause is not None:
            knots.append(_boundary(defn, knots[-1], knot, cause))
            return knots, cause
        knots.append(knot)
        t = tangent(jac_new, t)
        ds = min(1.5 * ds, DS_MAX) if its <= 3 else ds / 1.5 if its >= 5 else ds
    raise CorrectionFailed(f"{defn.name} continuation did not end within {MAX_STEPS} steps")


def refine_extremum(defn: FamilyDef, a: Knot, b: Knot, quantity: str, sign: float) -> Knot:
    """The member between ``a`` and ``b`` where ``sign * quantity`` is largest (bounded search)."""
    trials: dict[float, Knot] = {}

    def f(sigma: float) -> float:
        if sigma not in trials:
            trials[sigma] = between(defn, a, b, sigma)
        return -sign * trials[sigma].value(quantity)

    res = optimize.minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1.0e-9})
    f(float(res.x))
    return trials[float(res.x)]


def insert_folds(defn: FamilyDef, knots: list[Knot]) -> dict[str, tuple[int, ...]]:
    """Insert the refined extremum of every quantity that folds; return their knot indices.

    A fold of ``q`` is a knot whose neighbours both lie on the same side of it in ``q``; the
    extremum is searched on the chord between those neighbours and inserted in arclength order.
    """
    folds: list[tuple[str, Knot]] = []
    for quantity in defn.quantities:
        v = [k.value(quantity) for k in knots]
        found = [
            (knots[i - 1], knots[i], knots[i + 1], math.copysign(1.0, v[i] - v[i - 1]))
            for i in range(1, len(knots) - 1)
            if (v[i] - v[i - 1]) * (v[i + 1] - v[i]) < 0.0
        ]
        for a, mid, b, sign in found:
            ext = refine_extremum(defn, a, b, quantity, sign)
            at = _chord_position(defn, a, b)
            folds.append((quantity, ext))
            j = knots.index(mid)
            knots.insert(j if at(ext) < at(mid) else j + 1, ext)
    return {q: tuple(sorted(knots.index(k) for name, k in folds if name == q)) for q in defn.quantities}


def _chord_position(defn: FamilyDef, a: Knot, b: Knot) -> Callable[[Knot], float]:
    unk = list(defn.unknowns)
    chord = b.state0[unk] - a.state0[unk]
    return lambda k: float((k.state0[unk] - a.state0[unk]) @ chord / (chord @ chord))
