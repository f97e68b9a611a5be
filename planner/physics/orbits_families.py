"""Continuation of the L2 families of Hill's problem and the halo bifurcation.

Each family is continued in a natural parameter, one component of the symmetric initial state
held fixed while the corrector of :mod:`planner.physics.orbits_shooting` adjusts the others; the
predictor is the secant through the two previous members. The members form a *skeleton* (a few
dozen corrected orbits, cached) that brackets any requested orbit; the requested one is then
corrected exactly by a one-dimensional root search in the natural parameter.

Families and their symmetric initial states (Hill units):

* ``lyapunov`` -- planar, ``(x0, 0, 0, 0, vy0, 0)`` at the ``y = 0`` crossing farthest from the Earth
  (``x0 = x_max``); parameter ``x0``; corrector frees ``vy0`` and zeroes ``vx`` at the next crossing.
* ``halo`` -- ``(x0, 0, z0, 0, vy0, 0)`` at the ``y = 0`` crossing farthest from the Earth, which is
  where ``|z|`` is largest (``z0 = +Az`` on the northern branch); parameter ``z0``; frees ``x0, vy0``
  and zeroes ``vx, vz`` at the next crossing. The family starts at the bifurcation orbit of the
  Lyapunov family and is seeded by Richardson's third-order solution
  (:mod:`planner.physics.orbits_richardson`).
* ``vertical`` -- figure-eight orbits, ``(x0, 0, 0, 0, vy0, vz0)`` at the node on the ``x`` axis with
  ``vz0 > 0``; parameter ``vz0``; frees ``x0, vy0`` and zeroes ``y, vx`` at the next ``z = 0``
  crossing (``x``-axis symmetry).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from planner.physics.hill import L2_X, jacobi_fn, l2_characteristic_exponents
from planner.physics.orbits_richardson import richardson_halo
from planner.physics.orbits_shooting import CorrectionFailed, HalfOrbit, correct, extent, propagate

QUANTITIES = ("ax", "az", "jacobi")


@dataclass(frozen=True)
class FamilyDef:
    """How one family is corrected and continued (indices into the 6-state).

    ``axis``: coordinate whose zero ends the half orbit; ``free``: components the corrector
    adjusts; ``targets``: components zeroed at the half orbit; ``param``: the natural parameter
    (held fixed), continued from ``p_first`` to ``p_last`` in steps of about ``p_step``;
    ``zero``: components that vanish on the symmetry set.
    """

    name: str
    axis: int
    free: tuple[int, ...]
    targets: tuple[int, ...]
    param: int
    p_first: float
    p_last: float
    p_step: float
    quantities: tuple[str, ...]
    zero: tuple[int, ...]


FAMILIES: dict[str, FamilyDef] = {
    "lyapunov": FamilyDef(
        "lyapunov", 1, (4,), (3,), 0, L2_X + 0.005, L2_X + 0.20, 0.01, ("ax", "jacobi"), (1, 2, 3, 5)
    ),
    "halo": FamilyDef("halo", 1, (0, 4), (3, 5), 2, 0.01, 0.50, 0.02, QUANTITIES, (1, 3, 5)),
    "vertical": FamilyDef("vertical", 2, (0, 4), (1, 3), 5, 0.02, 1.00, 0.05, QUANTITIES, (1, 2, 3)),
}


@dataclass(frozen=True)
class Member:
    """One corrected member of a family: natural parameter, half orbit and measured quantities."""

    p: float
    half: HalfOrbit
    ax: float
    az: float
    jacobi: float

    def value(self, quantity: str) -> float:
        """The member's ``ax``, ``az`` or ``jacobi``."""
        return float(getattr(self, quantity))


def _measure(p: float, half: HalfOrbit) -> Member:
    """Amplitudes from the dense half orbit (the other half is its mirror image)."""
    _, _, sol = propagate(half.state0, half.t_half, dense=True)
    assert sol is not None
    x_lo, x_hi = extent(sol, half.t_half, 0)
    _, z_hi = extent(sol, half.t_half, 2, absolute=True)
    jac = float(jacobi_fn()(half.state0))
    return Member(p, half, 0.5 * (x_hi - x_lo), z_hi, jac)


def linear_seed(defn: FamilyDef, p: float) -> np.ndarray:
    """First-order seed from the linearisation at L2 (planar and vertical families)."""
    if defn.name == "lyapunov":
        lam = l2_characteristic_exponents()["inplane_frequency"]
        k = (lam**2 + 9.0) / (2.0 * lam)
        a = p - L2_X
        return np.array([p, 0.0, 0.0, 0.0, -k * lam * a, 0.0])
    if defn.name == "vertical":
        return np.array([L2_X, 0.0, 0.0, 0.0, 0.0, p])
    return richardson_halo(p, northern=True)[0]


def corrected_member(defn: FamilyDef, p: float, guess: np.ndarray) -> Member:
    """Correct the family member with natural parameter ``p`` starting from ``guess``."""
    s = np.array(guess, dtype=float)
    s[defn.param] = p
    s[list(defn.zero)] = 0.0
    return _measure(p, correct(s, defn.free, defn.targets, defn.axis))


def _continue(defn: FamilyDef, first: list[Member]) -> tuple[Member, ...]:
    """Natural-parameter continuation with a secant predictor from ``first`` to ``p_last``."""
    members = list(first)
    n_steps = int(round((defn.p_last - members[-1].p) / defn.p_step))
    for p in np.linspace(members[-1].p, defn.p_last, n_steps + 1)[1:]:
        a, b = members[-2], members[-1]
        w = (p - b.p) / (b.p - a.p)
        guess = b.half.state0 + w * (b.half.state0 - a.half.state0)
        members.append(corrected_member(defn, float(p), guess))
    return tuple(members)


@functools.cache
def skeleton(name: str) -> tuple[Member, ...]:
    """The cached skeleton of a family, ordered by its natural parameter."""
    defn = FAMILIES[name]
    if name == "halo":
        bif = halo_bifurcation_member()
        first = corrected_member(defn, defn.p_first, linear_seed(defn, defn.p_first))
        second = corrected_member(defn, defn.p_first + defn.p_step, first.half.state0)
        return (bif,) + _continue(defn, [first, second])
    first = corrected_member(defn, defn.p_first, linear_seed(defn, defn.p_first))
    p2 = defn.p_first + defn.p_step
    second = corrected_member(defn, p2, linear_seed(defn, p2))
    return _continue(defn, [first, second])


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


@functools.cache
def halo_bifurcation_member() -> Member:
    """The Lyapunov orbit where the halo family branches off, located by Brent's method on ``c``."""
    lyap = FAMILIES["lyapunov"]
    members = skeleton("lyapunov")
    cs = [vertical_coupling(m.half) for m in members]
    i = next((j for j in range(len(cs) - 1) if cs[j] < 0.0 <= cs[j + 1]), None)
    if i is None:
        raise CorrectionFailed("no halo bifurcation on the continued Lyapunov family")

    def c_of(p: float) -> float:
        w = (p - members[i].p) / (members[i + 1].p - members[i].p)
        guess = (1 - w) * members[i].half.state0 + w * members[i + 1].half.state0
        s = guess.copy()
        s[lyap.param] = p
        return vertical_coupling(correct(s, lyap.free, lyap.targets, lyap.axis))

    p_bif = brentq(c_of, members[i].p, members[i + 1].p, xtol=1.0e-15, rtol=4.0 * np.finfo(float).eps)
    w = (p_bif - members[i].p) / (members[i + 1].p - members[i].p)
    guess = (1 - w) * members[i].half.state0 + w * members[i + 1].half.state0
    bif = corrected_member(lyap, p_bif, guess)
    return Member(0.0, bif.half, bif.ax, bif.az, bif.jacobi)


KNOWN_RANGES: dict[tuple[str, str], tuple[float, float]] = {
    ("lyapunov", "ax"): (0.0, 0.36791851226370675),
    ("lyapunov", "jacobi"): (4.326748710922225, 1.8796425781418393),
    ("halo", "ax"): (0.09669639189631818, 0.17240006069664068),
    ("halo", "az"): (0.0, 0.5),
    ("halo", "jacobi"): (4.0053126531395, 2.7118372698733473),
    ("vertical", "ax"): (0.0, 0.04291654174396403),
    ("vertical", "az"): (0.0, 0.5018460396241108),
    ("vertical", "jacobi"): (4.326748710922225, 3.336893827743033),
}
"""Ranges of :func:`computed_value_range` (Hill units). Hill's problem has no parameter, so these
are constants of the problem; they are tabulated so that a request outside a family is refused
without continuing the family first (tests check the table against the continuation)."""


def value_range(name: str, quantity: str) -> tuple[float, float]:
    """``(start, end)`` of ``quantity`` over the monotonic leading part of a family (Hill units).

    From :data:`KNOWN_RANGES` where tabulated, else from :func:`computed_value_range`.
    """
    known = KNOWN_RANGES.get((name, quantity))
    return known if known is not None else computed_value_range(name, quantity)


def computed_value_range(name: str, quantity: str) -> tuple[float, float]:
    """``(start, end)`` of ``quantity`` over the monotonic leading part of a family (Hill units).

    ``start`` belongs to the zero-amplitude limit (L2: amplitude 0, Jacobi constant ``3^(4/3)``)
    or, for the halo family, to the bifurcation orbit, and is excluded; ``end`` is the last
    continued member and is included. Jacobi constants decrease along every family, so for them
    ``start > end``.
    """
    members = list(_monotonic(name, quantity))
    if name != "halo":
        members.insert(0, _origin_member(FAMILIES[name]))
    return members[0].value(quantity), members[-1].value(quantity)


@functools.cache
def _monotonic(name: str, quantity: str) -> tuple[Member, ...]:
    """The leading run of the skeleton on which ``quantity`` is strictly monotonic."""
    members = skeleton(name)
    values = np.array([m.value(quantity) for m in members])
    steps = np.sign(np.diff(values))
    run = 1
    while run < steps.size and steps[run] == steps[0] and steps[0] != 0:
        run += 1
    return members[: run + 1]


def locate(name: str, quantity: str, target: float) -> Member:
    """The member whose ``quantity`` equals ``target`` (the caller checks the range).

    Brent's method on the natural parameter between the bracketing skeleton members (the first
    bracket end is the zero-amplitude limit, L2 itself, or for the halo family the bifurcation
    orbit). Each trial is a full differential correction started from the linear interpolation
    of the bracket ends, so the result is a corrected orbit, not an interpolation.
    """
    defn = FAMILIES[name]
    members = list(_monotonic(name, quantity))
    if name != "halo":
        members.insert(0, _origin_member(defn))
    values = [m.value(quantity) - target for m in members]
    i = next(j for j in range(len(values) - 1) if values[j] * values[j + 1] <= 0.0)
    a, b = members[i], members[i + 1]
    if values[i + 1] == 0.0:
        return b
    trials: dict[float, Member] = {}

    def f(p: float) -> float:
        if p == a.p:
            return values[i]
        if p == b.p:
            return values[i + 1]
        if p not in trials:
            w = (p - a.p) / (b.p - a.p)
            trials[p] = corrected_member(defn, p, (1.0 - w) * a.half.state0 + w * b.half.state0)
        return trials[p].value(quantity) - target

    p_star = brentq(f, a.p, b.p, xtol=1.0e-15, rtol=4.0 * np.finfo(float).eps, maxiter=80)
    f(p_star)
    return trials[p_star]


def _origin_member(defn: FamilyDef) -> Member:
    """The zero-amplitude limit of a planar or vertical family: L2 at rest (a bracket end only)."""
    s = np.array([L2_X, 0.0, 0.0, 0.0, 0.0, 0.0])
    p0 = float(s[defn.param])
    return Member(p0, HalfOrbit(s, math.pi / 2.0, s, None), 0.0, 0.0, float(jacobi_fn()(s)))
