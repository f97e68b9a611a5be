"""The model seen by the transcription: scaled state layout and per-point CasADi functions.

State of one node (internal units: metres, Hill time, Hill CM units), in this order:
``r`` (3S, satellite by satellite), ``v`` (3S), ``l`` (K), ``ldot`` (K) and, when the CM is
a decision variable, ``dR = R - R_ref(t)`` (3) and ``dV`` (3). Controls: ``lddot`` (K) and
``u_sk`` (3, only with station keeping). Algebraic variables: tensions ``T`` (K).

Every equation comes from :mod:`planner.physics.formation` and :mod:`planner.physics.hill`;
the CM deviation uses ``grad_phi_difference(R_ref, dR)`` so that no two
O(1) numbers are subtracted (the reference orbit is ballistic).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.errors import InputError
from planner.physics import formation as fm
from planner.physics import hill
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.transcription.scaling import Scales, problem_scales

TAUT_ORBIT_SAMPLES = 6
"""Reference-orbit points (evenly spaced in time, the first at the orbit's tidal peak,
:func:`planner.problem.taut.taut_orbit_times`) at which the taut-after-stop condition holds."""


@dataclass(frozen=True)
class Layout:
    """Sizes and scale vectors of one node's state, control and tension blocks."""

    n_sat: int
    n_teth: int
    cm_states: bool
    station_keeping: bool
    x_scale: np.ndarray
    u_scale: np.ndarray
    z_scale: np.ndarray

    @property
    def nx(self) -> int:
        """State size."""
        return self.x_scale.size

    @property
    def nu(self) -> int:
        """Control size."""
        return self.u_scale.size

    @property
    def nz(self) -> int:
        """Number of algebraic variables (tensions)."""
        return self.z_scale.size

    def slices(self) -> dict[str, slice]:
        """Named slices of the state vector."""
        S, K = self.n_sat, self.n_teth
        out = {"r": slice(0, 3 * S), "v": slice(3 * S, 6 * S), "l": slice(6 * S, 6 * S + K),
               "ldot": slice(6 * S + K, 6 * S + 2 * K)}
        if self.cm_states:
            base = 6 * S + 2 * K
            out["dR"] = slice(base, base + 3)
            out["dV"] = slice(base + 3, base + 6)
        return out


def cm_is_state(problem: Problem) -> bool:
    """The CM is a decision variable unless the orbit is L2 itself without station keeping in the
    planning model (where the CM stays at L2); any other force model moves it."""
    return not (problem.orbit.family == "l2" and not problem.bounds.station_keeping
                and problem.model.is_planning_model)


def make_layout(problem: Problem, scales: Scales) -> Layout:
    """The node layout of a problem with its scale vectors."""
    S = len(problem.formation.masses_kg)
    K = problem.n_tethers
    cm = cm_is_state(problem)
    xs = [np.full(3 * S, scales.length_m), np.full(3 * S, scales.velocity),
          np.full(K, scales.length_m), np.full(K, scales.rate)]
    if cm:
        xs += [np.full(3, scales.cm_position), np.full(3, scales.cm_velocity)]
    us = [np.full(K, scales.accel)] + ([np.full(3, scales.usk)] if problem.bounds.station_keeping else [])
    return Layout(S, K, cm, problem.bounds.station_keeping, np.concatenate(xs), np.concatenate(us),
                  np.full(K, scales.tension))


@dataclass(frozen=True)
class Reduction:
    """The node state the NLP carries: ``x_d = x[keep]`` of the full scaled state ``x = E x_d``.

    Two exact invariants of the relative motion make coordinates of the full state redundant
    (:func:`state_reduction`); the transcription carries only the others, which shrinks every
    interval's dense KKT block (the factorizations dominate the solve time).
    """

    keep: np.ndarray
    """Full-state indices of the decision coordinates, increasing."""
    E: np.ndarray
    """``(nx, nxd)`` full scaled state of the decision coordinates (identity rows at ``keep``)."""

    @property
    def nxd(self) -> int:
        """Decision coordinates per node."""
        return self.keep.size

    def expand(self, xd: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """Full scaled state (symbolic) of decision coordinates; eliminated zeros stay structural."""
        if self.keep.size == self.E.shape[0]:
            return xd
        return ca.mtimes(ca.sparsify(ca.DM(self.E)), xd)

    def expand_array(self, xd: np.ndarray) -> np.ndarray:
        """Full scaled states ``(..., nx)`` of numeric decision coordinates ``(..., nxd)``."""
        return np.asarray(xd, float) @ self.E.T


def state_reduction(layout: Layout, masses: tuple[float, ...], planar: bool) -> Reduction:
    """The decision coordinates of a node state (see :class:`Reduction`).

    - Centre of mass: the satellite positions and velocities are relative to the CM, so
      ``sum m_i r_i = 0`` and ``sum m_i v_i = 0`` hold along every motion of the model (the
      tension forces cancel in pairs, the tidal, Coriolis and second-order gravity terms of
      :mod:`planner.physics.formation` have a zero mass-weighted sum). The heaviest satellite's position and
      velocity (so that the coefficients ``m_i / m_s`` are at most 1) are eliminated:
      ``r_s = -sum_{i != s} (m_i / m_s) r_i``, six coordinates.
    - Planar motion (``planar``): with the CM held at L2 and the formation in the ecliptic at
      rest out of plane, ``z = vz = 0`` is the unique solution of the out-of-plane equations
      (they are linear and homogeneous in ``z, vz`` there), so the ``z`` and ``vz`` of every
      satellite are dropped: ``2 S`` coordinates.

    Collocation keeps linear invariants exactly, so the reduced NLP has the same solutions as
    the full one. The positions and velocities share one scale each, so the relation is the
    same in scaled variables.
    """
    S = layout.n_sat
    m = np.asarray(masses, float)
    s = int(np.flatnonzero(m == m.max())[-1])
    axes = (0, 1) if planar else (0, 1, 2)
    nx = layout.nx
    keep = [k for k in range(nx) if k >= 6 * S or (k % (3 * S)) // 3 != s and k % 3 in axes]
    col = {k: c for c, k in enumerate(keep)}
    E = np.zeros((nx, len(keep)))
    for k, c in col.items():
        E[k, c] = 1.0
    for base in (0, 3 * S):  # positions, velocities
        for a in axes:
            for i in range(S):
                if i != s:
                    E[base + 3 * s + a, col[base + 3 * i + a]] = -m[i] / m[s]
    return Reduction(np.asarray(keep, dtype=int), E)


def is_planar(problem: Problem, r: np.ndarray, v: np.ndarray, scales: Scales) -> bool:
    """Whether the motion stays in the ecliptic: CM held at L2 and no out-of-plane initial state.

    ``r, v`` (3 x S, internal units) is the initial relative state; out-of-plane parts below
    1e-12 of the scales count as zero.
    """
    if cm_is_state(problem):
        return False
    r, v = np.asarray(r, float), np.asarray(v, float)
    return bool(np.all(np.abs(r[2]) <= 1e-12 * scales.length_m)
                and np.all(np.abs(v[2]) <= 1e-12 * scales.velocity))


class PointModel:
    """Per-point CasADi functions of a problem in scaled variables (built once per problem)."""

    def __init__(self, problem: Problem, n_ref0: np.ndarray, spin_inertia0: float | None = None) -> None:
        self.problem = problem
        self.scales = problem_scales(problem)
        self.layout = make_layout(problem, self.scales)
        self.formation = problem.formation_model()
        if problem.objective.libration > 0 and not self.formation.graph.is_triangle():
            raise InputError("the libration objective needs a triangle formation: set libration = 0")
        self.n_ref0 = np.asarray(n_ref0, dtype=float)
        self.w0 = problem.units.rate_to_hill(problem.formation.spin_rate_radps)
        self.spin_inertia0 = spin_inertia0
        if problem.objective.spin_deviation > 0 and spin_inertia0 is None:
            raise ValueError("the spin_deviation objective needs the initial moment of inertia")
        self.point = self._point_function()
        self.check = self._check_function()
        self.check_rows = self._check_residual_function()

    def unpack(self, xs: ca.SX, us: ca.SX, zs: ca.SX, R_ref: ca.SX) -> dict[str, ca.SX]:
        """Physical quantities of one node from its scaled variables."""
        lay = self.layout
        x = xs * lay.x_scale
        u = us * lay.u_scale
        sl = lay.slices()
        S, K = lay.n_sat, lay.n_teth
        out = {"r": ca.reshape(x[sl["r"]], 3, S), "v": ca.reshape(x[sl["v"]], 3, S), "l": x[sl["l"]],
               "ldot": x[sl["ldot"]], "lddot": u[0:K], "T": zs * lay.z_scale}
        out["dR"] = x[sl["dR"]] if lay.cm_states else ca.DM.zeros(3)
        out["dV"] = x[sl["dV"]] if lay.cm_states else ca.DM.zeros(3)
        out["usk"] = u[K:K + 3] if lay.station_keeping else ca.DM.zeros(3)
        out["R"] = R_ref + out["dR"]
        return out

    def rhs(self, q: dict[str, ca.SX], R_ref: ca.SX, t: ca.SX) -> ca.SX:
        """State derivative with respect to Hill time (``t`` is Hill time, used by time-dependent forces)."""
        f = self.formation
        acc = fm.relative_accelerations(f, q["R"], q["r"], q["v"], q["T"], t=t)
        parts = [ca.vec(q["v"]), ca.vec(acc), q["ldot"], q["lddot"]]
        if self.layout.cm_states:
            _, a_couple = fm.second_order_terms(f, q["R"], q["r"])
            if not f.forces.is_planning_model:
                a_couple = a_couple + fm.environment_accelerations(f, q["R"], q["r"], t)[1]
            ddV = hill.grad_phi_difference(R_ref, q["dR"]) - hill.coriolis(q["dV"]) + a_couple + q["usk"]
            parts += [q["dV"], ddV]
        return ca.vertcat(*parts)

    def integrand(self, q: dict[str, ca.SX], t_hill: ca.SX) -> ca.SX:
        """Normalised running cost of :class:`ObjectiveSpec` (per unit of ``tau``)."""
        ob = self.problem.objective
        K = self.layout.n_teth
        total = 0.0 * t_hill
        if ob.libration or ob.spin_deviation:
            nvec = fm.triangle_normal(q["r"])
        if ob.libration:
            total += ob.libration * fm.sin2_libration(nvec, fm.reference_normal(ca.DM(self.n_ref0), t_hill))
        if ob.spin_deviation:
            total += ob.spin_deviation * self._spin_deviation(q, nvec)
        if ob.station_keeping and self.layout.station_keeping:
            total += ob.station_keeping * ca.sumsqr(q["usk"] / self.scales.usk)
        if ob.reel_effort:
            total += ob.reel_effort * ca.sumsqr(q["lddot"][0:K] / self.scales.accel)
        return total

    def _spin_deviation(self, q: dict[str, ca.SX], nvec: ca.SX) -> ca.SX:
        """``((W - W_tf) / W_0)^2``: the spin against the torque-free spin ``W_tf = W_0 I_0 / I``.

        ``I = n^T J(r) n`` is the moment of inertia about the current normal and ``I_0`` its
        initial value, so that reeling alone (which conserves the angular momentum ``I W``)
        costs nothing and only what the gravity-gradient torque adds or removes is penalised.
        ``W_0`` is the initial spin (the spin scale when it is zero).
        """
        w = fm.inertial_spin_rate(self.formation, q["r"], q["v"], nvec)
        inertia = ca.mtimes([nvec.T, fm.inertia_tensor(self.formation, q["r"]), nvec])
        torque_free = self.w0 * float(self.spin_inertia0 or 0.0) / inertia
        w0 = self.w0 if abs(self.w0) > 0 else self.scales.spin_hill
        return ((w - torque_free) / w0) ** 2

    def path_constraints(self, q: dict[str, ca.SX]) -> tuple[ca.SX, np.ndarray, np.ndarray, list[str]]:
        """Scaled path constraints at a collocation point: ``(g, lb, ub, family names)``."""
        b = self.problem.bounds
        rows, lb, ub, names = [], [], [], []
        if self.formation.graph.is_triangle():
            l_all = q["l"]
            for k in range(3):
                others = sum(l_all[j] for j in range(3) if j != k)
                rows.append((others - (1.0 + b.triangle_margin) * l_all[k]) / self.scales.length_m)
                lb.append(0.0)
                ub.append(np.inf)
                names.append(f"triangle inequality on tether {k + 1}")
        if b.station_keeping and b.usk_max_mps2 is not None:
            umax = b.usk_max_mps2 / self.problem.units.acceleration_mps2
            rows.append(ca.sumsqr(q["usk"]) / umax**2 - 1.0)
            lb.append(-np.inf)
            ub.append(0.0)
            names.append("station-keeping bound")
        return ca.vertcat(*rows) if rows else ca.SX(0, 1), np.array(lb), np.array(ub), names

    def _point_function(self) -> ca.Function:
        """``(xs, dxs, us, zs, h, t, R_ref) -> (dyn, tension, path, L)`` at one collocation point.

        ``dxs`` is the derivative of the scaled state polynomial per unit of the interval's
        normalised time, ``h`` the interval length in ``tau``. The dynamics residual is
        ``dxs - h c f(x) / x_ref`` and the tension residual ``(A T - b) / (l_ref^2 w_ref^2)``.
        """
        lay = self.layout
        xs, dxs = ca.SX.sym("xs", lay.nx), ca.SX.sym("dxs", lay.nx)
        us, zs = ca.SX.sym("us", lay.nu), ca.SX.sym("zs", lay.nz)
        h, t, R_ref = ca.SX.sym("h"), ca.SX.sym("t"), ca.SX.sym("R_ref", 3)
        q = self.unpack(xs, us, zs, R_ref)
        dyn = dxs - h * self.scales.t_ref_hill * self.rhs(q, R_ref, t) / lay.x_scale
        A, bvec = fm.tension_system(self.formation, q["R"], q["r"], q["v"], q["l"], q["ldot"], q["lddot"],
                                    t=t)
        ten = (A @ q["T"] - bvec) / self.scales.tension_equation
        path, self.path_lb, self.path_ub, self.path_names = self.path_constraints(q)
        # Common subexpressions (tether vectors, free accelerations shared by the dynamics and
        # A T = b) are merged: 40 % fewer instructions, and a faster derivative build.
        outs = ca.cse([dyn, ten, path, self.integrand(q, t)])
        return ca.Function("colloc_point", [xs, dxs, us, zs, h, t, R_ref], outs,
                           ["xs", "dxs", "us", "zs", "h", "t", "R_ref"], ["dyn", "ten", "path", "L"])

    def _check_function(self) -> ca.Function:
        """``(xs, us, R_ref, t) -> T`` (tension scale units) at a check point between the nodes.

        The tensions of the state and controls given, from the acceleration-level tether
        constraint ``A(r) T = b(r, v, l, ldot, lddot)`` of
        :func:`planner.physics.formation.tension_system` solved for ``T``.
        """
        lay = self.layout
        xs, us, R_ref = ca.SX.sym("xs", lay.nx), ca.SX.sym("us", lay.nu), ca.SX.sym("R_ref", 3)
        t = ca.SX.sym("t")
        q = self.unpack(xs, us, ca.DM.zeros(lay.nz), R_ref)
        A, bvec = fm.tension_system(self.formation, q["R"], q["r"], q["v"], q["l"], q["ldot"], q["lddot"],
                                    t=t)
        T = ca.cse(ca.solve(A, bvec) / self.scales.tension)
        return ca.Function("check_point", [xs, us, R_ref, t], [T], ["xs", "us", "R_ref", "t"], ["T"])

    def _check_residual_function(self) -> ca.Function:
        """``(xs, us, zs, R_ref, t) -> (A T - b) / (l_ref^2 w_ref^2)`` at a check point.

        One function of the tension system built once and called at every check point: building
        the expression anew at each of them was three quarters of the NLP build
        (bench-planar-deploy at 40 intervals: 2.6 of 3.4 s).
        """
        lay = self.layout
        xs, us, R_ref = ca.SX.sym("xs", lay.nx), ca.SX.sym("us", lay.nu), ca.SX.sym("R_ref", 3)
        zs, t = ca.SX.sym("zs", lay.nz), ca.SX.sym("t")
        q = self.unpack(xs, us, zs, R_ref)
        A, bvec = fm.tension_system(self.formation, q["R"], q["r"], q["v"], q["l"], q["ldot"], q["lddot"],
                                    t=t)
        res = ca.cse((A @ q["T"] - bvec) / self.scales.tension_equation)
        return ca.Function("check_residual", [xs, us, zs, R_ref, t], [res], ["xs", "us", "zs", "R_ref", "t"],
                           ["res"])

    def check_residual(self, xs: ca.SX, us: ca.SX, zs: ca.SX, R_ref: ca.SX, t: ca.SX | float) -> ca.SX:
        """``(A T - b) / (l_ref^2 w_ref^2)`` of scaled variables at a check point (Hill time ``t``)."""
        return self.check_rows(xs, us, zs, R_ref, t)

    def taut_after_stop(self, xs: ca.SX, R_ref: ca.SX) -> ca.SX:
        """Least tensions of the final configuration left spinning rigidly with the reels stopped.

        Over every in-plane angle, every azimuth of the inertially fixed normal as the Hill
        frame turns, and the CM at its final position and at :data:`TAUT_ORBIT_SAMPLES`
        points of the reference orbit, the first where its tidal field is strongest (with
        :data:`~planner.physics.rigid_spin.PEAK_PSI_SAMPLES` azimuths there)
        (:func:`planner.physics.rigid_spin.rigid_spin_min_tensions`),
        in tension scale units; rows named by :meth:`taut_after_stop_names`.
        """
        # The taut-after-stop condition's modules, imported by the problems that ask for it.
        from planner.physics.rigid_spin import rigid_spin_min_tensions

        q = self.unpack(xs, ca.DM.zeros(self.layout.nu), ca.DM.zeros(self.layout.nz), R_ref)
        cms = [q["R"], *self._taut_orbit_positions()]
        # The rigid-spin law is the planning model's (Hill's tide, no solar pressure): the stopped
        # formation's future under other forces is what a replay in that model judges.
        f = self.formation
        planning = fm.Formation(f.masses_kg, f.graph, f.units)
        T = rigid_spin_min_tensions(planning, q["r"], q["v"], cms, self._taut_azimuths())
        return T / self.scales.tension

    def _taut_azimuths(self) -> list[int]:
        """Azimuth samples per CM position of :meth:`taut_after_stop` (more at the tidal peak)."""
        from planner.physics.rigid_spin import PEAK_PSI_SAMPLES, PSI_SAMPLES

        n_orbit = len(self._taut_orbit_positions())
        return [PSI_SAMPLES] + ([PEAK_PSI_SAMPLES] if n_orbit else []) + [PSI_SAMPLES] * max(n_orbit - 1, 0)

    def taut_after_stop_names(self) -> list[str]:
        """Constraint family names of the rows of :meth:`taut_after_stop`."""
        return [f"taut after stop on tether {k + 1}" for _ in range(sum(self._taut_azimuths()))
                for k in range(self.layout.n_teth)]

    def _taut_orbit_positions(self) -> list[np.ndarray]:
        """CM positions on the reference orbit where the stopped formation must stay taut."""
        ref = reference_orbit(self.problem.orbit, self.problem.units)
        if not np.isfinite(ref.period):
            return []
        from planner.problem.taut import taut_orbit_times

        t = taut_orbit_times(ref, self.n_ref0, TAUT_ORBIT_SAMPLES)
        return [np.asarray(ref.state(ti), float).ravel()[0:3] for ti in t]
