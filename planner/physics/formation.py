"""Tethered formation model: tether graph, relative dynamics, tensions and coupling.

Satellite positions ``r_i`` are relative to the centre of mass (CM) in metres, Hill-frame
axes; time is in Hill units, so velocities are metres per Hill time and tensions are in
``kg m n^2`` (see :mod:`planner.physics.constants`). The CM position ``R`` and velocity
``V`` are in Hill units. The equations of motion (Hill's problem, second-order expansion of the
gravity about the CM, tethers as rheonomic constraints):

    r_i'' + 2 z x r_i' = G(R) r_i + c_i + (1/m_i) sum_k T_k s_ik e_k + w_i + e_i
    R''   + 2 z x R'   = grad Phi(R) + a_couple + u_sk + e_cm

``e_i`` and ``e_cm`` are zero in the planning model; a formation whose :class:`ForceModel` adds
forces (:mod:`planner.physics.forces`) gets them from :func:`environment_accelerations`.

Every expression builder takes CasADi ``SX``/``MX``/``DM`` arguments; ``r`` and ``v`` are
``3 x S`` matrices, tensions and lengths are ``K``-vectors. ``docs/model.md`` (sections 4 to
7) derives the equations and the tension system.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner.lazy import lazy_module
from planner.physics import forces as fc
from planner.physics import hill
from planner.physics.constants import DEFAULT_UNITS, Units
from planner.physics.forces import ForceModel
from planner.physics.hill import Expr

if TYPE_CHECKING:
    import casadi as ca
else:
    ca = lazy_module("casadi")


class DegenerateFormationError(ValueError):
    """The tether geometry admits no unique tension solution (collinear or degenerate)."""


@dataclass(frozen=True)
class TetherGraph:
    """Tethers as edges between satellites (0-based indices ``(a_k, b_k)``).

    Tether ``k`` pulls satellite ``a_k`` towards ``b_k`` and ``b_k`` towards ``a_k``.
    """

    n_satellites: int
    edges: tuple[tuple[int, int], ...]

    def __post_init__(self) -> None:
        if self.n_satellites < 2:
            raise ValueError("a formation needs at least two satellites")
        seen: set[frozenset[int]] = set()
        for a, b in self.edges:
            if not (0 <= a < self.n_satellites and 0 <= b < self.n_satellites) or a == b:
                raise ValueError(f"tether ({a}, {b}) does not join two distinct satellites")
            key = frozenset((a, b))
            if key in seen:
                raise ValueError(f"tether ({a}, {b}) appears twice")
            seen.add(key)

    @classmethod
    def triangle(cls) -> TetherGraph:
        """Closed triangle, tether ``k`` opposite satellite ``k``: (1,2), (2,0), (0,1)."""
        return cls(3, ((1, 2), (2, 0), (0, 1)))

    @property
    def n_tethers(self) -> int:
        """Number of tethers ``K``."""
        return len(self.edges)

    def incidence(self) -> np.ndarray:
        """``S x K`` matrix of signs ``s_ik``: +1 at ``a_k``, -1 at ``b_k``."""
        s = np.zeros((self.n_satellites, self.n_tethers))
        for k, (a, b) in enumerate(self.edges):
            s[a, k] = 1.0
            s[b, k] = -1.0
        return s

    def is_triangle(self) -> bool:
        """Three satellites joined pairwise by three tethers."""
        return self.n_satellites == 3 and self.n_tethers == 3


@dataclass(frozen=True)
class Formation:
    """Masses, tether graph, unit system and the forces acting (the planning model by default)."""

    masses_kg: tuple[float, ...]
    graph: TetherGraph
    units: Units = DEFAULT_UNITS
    forces: ForceModel = ForceModel()

    def __post_init__(self) -> None:
        if len(self.masses_kg) != self.graph.n_satellites:
            raise ValueError("one mass per satellite is required")
        if any(not np.isfinite(m) or m <= 0.0 for m in self.masses_kg):
            raise ValueError("masses must be positive and finite")
        if self.forces.srp is not None and len(self.forces.srp.area_m2) != self.graph.n_satellites:
            raise ValueError("solar pressure needs one area per satellite")

    @property
    def n_satellites(self) -> int:
        """Number of satellites ``S``."""
        return self.graph.n_satellites

    @property
    def n_tethers(self) -> int:
        """Number of tethers ``K``."""
        return self.graph.n_tethers

    @property
    def total_mass_kg(self) -> float:
        """Total mass ``M``."""
        return float(sum(self.masses_kg))


def tether_vectors(formation: Formation, r: Expr) -> Expr:
    """``d_k = r_b - r_a`` as a ``3 x K`` matrix."""
    return ca.horzcat(*[r[:, b] - r[:, a] for a, b in formation.graph.edges])


def tether_lengths(formation: Formation, r: Expr) -> Expr:
    """Current distances ``|r_b - r_a|`` (a ``K``-vector)."""
    d = tether_vectors(formation, r)
    return ca.vertcat(*[ca.norm_2(d[:, k]) for k in range(formation.n_tethers)])


def second_order_terms(formation: Formation, R: Expr, r: Expr) -> tuple[Expr, Expr]:
    """Second-order gravity terms: ``(c, a_couple)``.

    ``q_i = D3Phi(R)[rho_i, rho_i]`` with ``rho_i = r_i / L_H``;
    ``a_couple = (1 / 2M) sum m_i q_i`` (Hill acceleration, acts on the CM) and
    ``c_i = L_H / 2 (q_i - (1/M) sum m_j q_j)`` (metres per Hill time squared).
    """
    L = formation.units.length_m
    m = formation.masses_kg
    M = formation.total_mass_kg
    q = [hill.d3phi(R, r[:, i], r[:, i]) / L**2 for i in range(formation.n_satellites)]
    mean_q = sum(m[i] * q[i] for i in range(formation.n_satellites)) / M
    c = ca.horzcat(*[0.5 * L * (q[i] - mean_q) for i in range(formation.n_satellites)])
    return c, 0.5 * mean_q


def environment_accelerations(formation: Formation, R: Expr, r: Expr,
                             t: Expr | float | None) -> tuple[Expr, Expr]:
    """What the formation's :class:`ForceModel` adds to the planning model: ``(e, e_cm)``.

    ``e`` (``3 x S``, metres per Hill time squared) adds to the relative accelerations and ``e_cm``
    (Hill units) to the CM's; both are zero for the planning model. With ``rho_i = r_i / L_H``:

    - gravity: ``delta_i = g(R + rho_i, t) - g(R, t)`` (exact:
      :func:`planner.physics.forces.gravity_difference`)
      replaces Hill's ``G r_i + c_i`` by ``L_H (delta_i - sum_j m_j delta_j / M)``, and the CM gets
      ``g(R, t) - grad Phi(R) + sum_j m_j delta_j / M - a_couple``. For the elliptic Hill problem this is
      exactly ``(Q(t) - Q_0) r_i`` and ``(Q(t) - Q_0) R`` (the tidal field is linear and the Earth's
      terms are unchanged), which is what is evaluated.
    - solar pressure: forces ``F_i`` (:func:`planner.physics.forces.srp_forces`) give
      ``e_i += (F_i / m_i - sum_j F_j / M) / n^2`` and ``e_cm += sum_j F_j / (M L_H n^2)``.

    Both parts have a zero mass-weighted sum over the satellites, so the CM stays the CM.
    """
    model = formation.forces
    S = formation.n_satellites
    zeros = ca.horzcat(*[0.0 * r[:, i] for i in range(S)])
    rel, cm = zeros, 0.0 * R
    units = formation.units
    m = formation.masses_kg
    M = formation.total_mass_kg
    if model.gravity == "hill" and model.eccentricity > 0.0:
        dQ = fc.tidal_matrix(model, t) - ca.DM(np.diag([2.0, -1.0, -1.0]))
        rel = ca.horzcat(*[dQ @ r[:, i] for i in range(S)])
        cm = dQ @ R
    elif model.gravity == "cr3bp":
        L = units.length_m
        delta = [fc.gravity_difference(model, units, t, R, r[:, i] / L) for i in range(S)]
        mean = sum(m[i] * delta[i] for i in range(S)) / M
        G = hill.hessian_phi(R)
        c, a_couple = second_order_terms(formation, R, r)
        rel = ca.horzcat(*[L * (delta[i] - mean) - (G @ r[:, i] + c[:, i]) for i in range(S)])
        cm = fc.gravity_acceleration(model, units, t, R) - hill.grad_phi(R) + mean - a_couple
    if model.srp is not None:
        F = fc.srp_forces(model, units, t, R, r, formation.graph.edges)
        mean_a = sum(F[:, i] for i in range(S)) / M
        n2 = units.n_radps**2
        rel = rel + ca.horzcat(*[(F[:, i] / m[i] - mean_a) / n2 for i in range(S)])
        cm = cm + mean_a / units.acceleration_mps2
    return rel, cm


def free_accelerations(formation: Formation, R: Expr, r: Expr, v: Expr, w: Expr | None = None,
                       t: Expr | float | None = None) -> Expr:
    """Relative accelerations without tether forces: ``G r_i - 2 z x v_i + c_i + w_i + e_i``.

    ``t`` (Hill time) is needed only when the formation's forces depend on time.
    """
    G = hill.hessian_phi(R)
    c, _ = second_order_terms(formation, R, r)
    cols = [G @ r[:, i] - hill.coriolis(v[:, i]) + c[:, i] for i in range(formation.n_satellites)]
    acc = ca.horzcat(*cols)
    if not formation.forces.is_planning_model:
        acc = acc + environment_accelerations(formation, R, r, t)[0]
    return acc if w is None else acc + w


def tether_accelerations(formation: Formation, r: Expr, T: Expr) -> Expr:
    """Acceleration of each satellite from the tensions, ``(1/m_i) sum_k T_k s_ik e_k``."""
    d = tether_vectors(formation, r)
    s = formation.graph.incidence()
    cols = []
    for i in range(formation.n_satellites):
        f = 0.0 * r[:, i]  # a satellite without tethers gets a zero 3-vector, not a scalar
        for k in range(formation.n_tethers):
            if s[i, k] != 0.0:
                f = f + s[i, k] * T[k] * d[:, k] / ca.norm_2(d[:, k])
        cols.append(f / formation.masses_kg[i])
    return ca.horzcat(*cols)


def relative_accelerations(
    formation: Formation, R: Expr, r: Expr, v: Expr, T: Expr, w: Expr | None = None,
    t: Expr | float | None = None,
) -> Expr:
    """Relative accelerations ``r_i''`` of all satellites (``3 x S``)."""
    return free_accelerations(formation, R, r, v, w, t) + tether_accelerations(formation, r, T)


def cm_acceleration(formation: Formation, R: Expr, V: Expr, r: Expr, u_sk: Expr | float = 0.0,
                    t: Expr | float | None = None) -> Expr:
    """CM acceleration ``grad Phi(R) - 2 z x V + a_couple + u_sk + e_cm`` (Hill units)."""
    _, a_couple = second_order_terms(formation, R, r)
    if not formation.forces.is_planning_model:
        a_couple = a_couple + environment_accelerations(formation, R, r, t)[1]
    return hill.hill_acceleration(R, V, a_couple + u_sk)


def tension_system(
    formation: Formation,
    R: Expr,
    r: Expr,
    v: Expr,
    length: Expr,
    ldot: Expr,
    lddot: Expr,
    w: Expr | None = None,
    t: Expr | float | None = None,
) -> tuple[Expr, Expr]:
    """Acceleration-level tether constraints as the linear system ``A T = b``.

    Differentiating ``|r_b - r_a| = l_k`` twice gives
    ``d_k . (r_b'' - r_a'') + |v_b - v_a|^2 = l_k l_k'' + l_k'^2``, linear in ``T``:
    ``A_kj = d_k . e_j (s_bj / m_b - s_aj / m_a)`` and
    ``b_k = l_k l_k'' + l_k'^2 - |v_b - v_a|^2 - d_k . (f_b - f_a)`` with ``f`` the free
    accelerations.
    """
    d = tether_vectors(formation, r)
    f = free_accelerations(formation, R, r, v, w, t)
    s = formation.graph.incidence()
    m = formation.masses_kg
    K = formation.n_tethers
    rows_A = []
    rows_b = []
    for k, (a, b) in enumerate(formation.graph.edges):
        dk = d[:, k]
        row = []
        for j in range(K):
            coef = s[b, j] / m[b] - s[a, j] / m[a]
            row.append(coef * ca.dot(dk, d[:, j]) / ca.norm_2(d[:, j]) if coef != 0.0 else 0.0 * dk[0])
        rows_A.append(ca.horzcat(*row))
        dv = v[:, b] - v[:, a]
        rows_b.append(length[k] * lddot[k] + ldot[k] ** 2 - ca.dot(dv, dv) - ca.dot(dk, f[:, b] - f[:, a]))
    return ca.vertcat(*rows_A), ca.vertcat(*rows_b)


def triangle_normal(r: Expr) -> Expr:
    """Unit normal ``(r2 - r1) x (r3 - r1) / |...|`` of a three-satellite formation."""
    nvec = ca.cross(r[:, 1] - r[:, 0], r[:, 2] - r[:, 0])
    return nvec / ca.norm_2(nvec)


def reference_normal(n_ref0: Expr, t: Expr) -> Expr:
    """An inertially fixed axis seen from the rotating frame, ``Rz(-t) n_ref(0)``."""
    c, s = ca.cos(t), ca.sin(t)
    return ca.vertcat(c * n_ref0[0] + s * n_ref0[1], -s * n_ref0[0] + c * n_ref0[1], n_ref0[2])


def sin2_libration(nvec: Expr, nref: Expr) -> Expr:
    """``sin^2 alpha = |n x n_ref|^2`` for unit vectors (smooth at alpha = 0)."""
    x = ca.cross(nvec, nref)
    return ca.dot(x, x)


def inertia_tensor(formation: Formation, r: Expr) -> Expr:
    """Inertia tensor about the CM, ``sum m_i (|r_i|^2 I - r_i r_i^T)`` (kg m^2)."""
    out = 0
    for i, m in enumerate(formation.masses_kg):
        ri = r[:, i]
        out = out + m * (ca.dot(ri, ri) * ca.DM.eye(3) - ri @ ri.T)
    return out


def inertial_angular_momentum(formation: Formation, r: Expr, v: Expr) -> Expr:
    """Angular momentum about the CM with inertial velocities ``v_i + z x r_i`` (kg m^2 n)."""
    z = ca.DM([0.0, 0.0, 1.0])
    out = 0
    for i, m in enumerate(formation.masses_kg):
        out = out + m * ca.cross(r[:, i], v[:, i] + ca.cross(z, r[:, i]))
    return out


def inertial_spin_rate(formation: Formation, r: Expr, v: Expr, nvec: Expr) -> Expr:
    """Inertial spin rate about the axis ``n``: ``n . h / (n . I n)`` (multiples of n)."""
    h = inertial_angular_momentum(formation, r, v)
    return ca.dot(nvec, h) / ca.dot(nvec, inertia_tensor(formation, r) @ nvec)


def constraint_drift(formation: Formation, r: Expr, length: Expr) -> Expr:
    """Relative constraint violation ``| |r_b - r_a| - l_k | / l_k`` per tether."""
    return ca.fabs(tether_lengths(formation, r) - length) / length


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal ``(e1, e2, n)``: ``e1`` is +x projected on the plane (+y if ``n`` is along x)."""
    n = np.asarray(normal, dtype=float)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError("the plane normal must be a non-zero finite vector")
    n = n / norm
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - np.dot(ref, n) * n
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1), n


def triangle_positions(formation: Formation, sides_m: tuple[float, float, float], normal: np.ndarray,
                       phase_rad: float) -> np.ndarray:
    """Positions (``3 x 3``, metres, CM at the origin) of a triangle with the given sides.

    Side ``k`` is opposite satellite ``k`` (the tether order of :meth:`TetherGraph.triangle`).
    The satellites run counter-clockwise about ``normal``; satellite 1 lies at angle
    ``phase_rad`` from ``e1`` of :func:`plane_basis`.
    """
    l1, l2, l3 = (float(s) for s in sides_m)
    if min(l1, l2, l3) <= 0.0 or 2.0 * max(l1, l2, l3) >= l1 + l2 + l3:
        raise DegenerateFormationError(f"sides {sides_m} m do not form a non-degenerate triangle")
    x3 = (l3**2 + l2**2 - l1**2) / (2.0 * l3)
    planar = np.array([[0.0, 0.0], [l3, 0.0], [x3, np.sqrt(l2**2 - x3**2)]])
    m = np.asarray(formation.masses_kg)
    planar -= (m[:, None] * planar).sum(axis=0) / m.sum()
    rot = phase_rad - np.arctan2(planar[0, 1], planar[0, 0])
    c, s = np.cos(rot), np.sin(rot)
    planar = planar @ np.array([[c, s], [-s, c]])
    e1, e2, _ = plane_basis(normal)
    return (planar[:, 0:1] * e1 + planar[:, 1:2] * e2).T


def consistent_velocities(formation: Formation, r: np.ndarray, normal: np.ndarray, spin_inertial: float,
                          rates: np.ndarray | None = None) -> np.ndarray:
    """Hill-frame velocities (``3 x S``, metres per Hill time) of a spinning formation.

    Rigid rotation at inertial rate ``spin_inertial`` (multiples of n) about ``normal``, plus
    the mass-weighted least-norm correction that gives each tether the length rate
    ``rates[k]`` (metres per Hill time) while keeping the CM at rest.
    """
    _, _, n = plane_basis(normal)
    omega_rel = spin_inertial * n - np.array([0.0, 0.0, 1.0])
    v = np.cross(omega_rel, r.T).T
    if rates is None:
        return v
    S, K = formation.n_satellites, formation.n_tethers
    m = np.asarray(formation.masses_kg)
    C = np.zeros((K + 3, 3 * S))
    e = np.zeros(K + 3)
    for k, (a, b) in enumerate(formation.graph.edges):
        d = r[:, b] - r[:, a]
        C[k, 3 * b:3 * b + 3] = d
        C[k, 3 * a:3 * a + 3] = -d
        e[k] = np.linalg.norm(d) * rates[k] - d @ (v[:, b] - v[:, a])
    for i in range(S):
        C[K:K + 3, 3 * i:3 * i + 3] = m[i] * np.eye(3)
    winv = np.repeat(1.0 / m, 3)
    dv = winv * (C.T @ np.linalg.lstsq((C * winv) @ C.T, e, rcond=None)[0])
    return v + dv.reshape(S, 3).T
