"""Radau IIA direct collocation of a :class:`Problem` into a scaled NLP.

Built once per mesh: the rows' bounds and names from one template per check layout
(:meth:`Transcription.interval_template`), the flat expression graph of the whole mesh only when
it is asked for (:attr:`Transcription.nlp`).

Decision vector, ordered stage by stage (interval by interval, as a
structure-exploiting solver needs): ``[tau_f]`` (free final time only), then for each
interval ``i``: the state at its start ``X[i,0]``, then for each collocation point
``j = 1..d``: ``X[i,j]``, the controls ``U[i,j]`` and the tensions ``Z[i,j]``. Constraints,
in the same order: at each collocation point the collocation dynamics, the
acceleration-level tether constraint ``A T = b`` and the path constraints, then the
continuity ``X[i+1,0] = X[i,d]``; the terminal constraints come last. The initial state is
fixed through equal bounds on ``X[0,0]``. With ``explicit_starts`` (the form a
structure-exploiting solver needs) every ``X[i,0]`` is a variable tied by continuity
constraints, and a free final time is carried as a copy ``tf_i`` right after each ``X[i,0]``
(:attr:`Transcription.itf_copies`, tied by continuity rows; only the first is bounded); by
default ``X[i+1,0]`` is the same variable as ``X[i,d]`` (Radau includes the
right end, continuity coefficients ``e_d``), which keeps the stage-wise order and removes
the trivial rows; tension, length, rate, acceleration, CM-box and
terminal length/rate/acceleration conditions are simple bounds.

Check points: between the nodes of every interval the tension of the state and
control polynomials can dip below the floor (3.7 % on bench-planar-deploy at 40 intervals).
At the points of :meth:`Transcription.check_fractions` each interval therefore also carries
the tensions there as variables, tied to the interpolated state and control (linear
combinations of the interval's node values, not variables of their own) by ``A(r) T = b``
(so ``T = A^-1 b`` of the polynomials), with the tension floor and ceiling as simple bounds
and the reel-rate and reel-acceleration limits as rows; they come after the interval's
collocation points (stage order kept). Substituting the interpolated state instead of
carrying a copy with its interpolation rows halves the KKT system (bench-planar-deploy at 40
intervals: 7944 -> 4104 variables) at the same optimum.

Reduced node coordinates: a node state is carried as the coordinates of
:func:`~planner.transcription.model.state_reduction` (:attr:`Transcription.reduction`),
the full state being their linear expansion ``E x_d``: the heaviest satellite's position and
velocity follow from the CM relation, and a planar maneuver (CM at L2, formation in the
ecliptic) drops every ``z`` and ``vz``. Only the dynamics rows of the kept coordinates are
imposed (the others follow, collocation keeping linear invariants). Every function of the
model sees the full state; :meth:`Transcription.pack` and :meth:`Transcription.unpack` convert.
On bench-planar-deploy (planar) a node has 14 instead of 24 coordinates: 40 intervals, 2894
instead of 4104 variables, 0.175 s instead of 0.363 s median solve with compiled derivatives,
14 iterations either way, the same optimum.

Time: ``tau = t / t_ref``; interval ``i`` spans ``[s_i, s_{i+1}] tau_f`` with the mesh
breaks ``s`` in ``[0, 1]``. All variables are scaled by :mod:`planner.transcription.scaling`.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol, cast

import casadi as ca
import numpy as np

from planner.errors import InputError, SolveError
from planner.physics import formation as fm
from planner.problem.initial import InitialState
from planner.problem.spec import Problem
from planner.simulation.trajectory import Trajectory
from planner.transcription import radau as co
from planner.transcription.bounds import check_limits, node_bounds
from planner.transcription.indices import allocate
from planner.transcription.model import PointModel, Reduction, is_planar, state_reduction


class InitialLike(Protocol):
    """The consistent initial state: CM ``R, V`` (Hill units), ``r, v`` (3 x S, m, m per Hill time)."""

    @property
    def R(self) -> np.ndarray: ...

    @property
    def V(self) -> np.ndarray: ...

    @property
    def r(self) -> np.ndarray: ...

    @property
    def v(self) -> np.ndarray: ...


class ReferenceLike(Protocol):
    """A reference orbit: ``state(t_hill) -> (6,) or (N, 6)`` and a CasADi interpolant."""

    def state(self, t_hill: float | np.ndarray) -> np.ndarray: ...

    def casadi_interpolant(self) -> ca.Function: ...


Bound = float | np.ndarray
"""A lower or upper bound of constraint rows: one value for all, or one per row."""

Push = Callable[[Any, Bound, Bound, list[str], int], None]
"""``push(expr, lo, hi, names, j)``: add the rows ``lo <= expr <= hi`` at node ``j`` of an interval."""


@dataclasses.dataclass(frozen=True)
class RowPattern:
    """The rows of one interval template: each row's bounds, constraint family and node ``j``."""

    lbg: np.ndarray
    ubg: np.ndarray
    names: list[str]
    nodes: np.ndarray


class Transcription:
    """The NLP of one problem on one mesh: ``nlp = {x, f, g}`` with bounds and index maps."""

    def __init__(self, problem: Problem, initial: InitialLike, reference: ReferenceLike, *,
                 intervals: int | None = None, degree: int | None = None,
                 breaks: np.ndarray | None = None, explicit_starts: bool = False, graph: str = "sx",
                 check_points: int | Sequence[int] | np.ndarray | None = None,
                 hull_checks: bool | None = None,
                 extra_checks: Sequence[Sequence[float] | np.ndarray] | None = None,
                 reduce: bool = True, tension_margin: bool | None = None) -> None:
        start = time.perf_counter()
        self.problem = problem
        self.reference = reference
        self.degree = int(degree or problem.mesh.degree)
        if breaks is None:
            breaks = np.linspace(0.0, 1.0, int(intervals or problem.mesh.intervals) + 1)
        self.breaks = np.asarray(breaks, dtype=float)
        if self.breaks[0] != 0.0 or self.breaks[-1] != 1.0 or np.any(np.diff(self.breaks) <= 0):
            raise InputError("mesh breaks must increase from 0 to 1")
        self.N = self.breaks.size - 1
        self.explicit_starts = explicit_starts
        if graph not in ("sx", "map"):
            raise InputError(f"graph must be 'sx' or 'map', not {graph!r}")
        self.graph = graph
        triangle = problem.formation.graph().is_triangle()
        n_ref0 = (fm.triangle_normal(ca.DM(np.asarray(initial.r, float))).full().ravel() if triangle
                  else np.asarray(problem.formation.normal, float))
        self.model = PointModel(problem, n_ref0, spin_inertia0=_spin_inertia(problem, initial.r, n_ref0))
        self.layout = self.model.layout
        self.scales = self.model.scales
        full = Reduction(np.arange(self.layout.nx), np.eye(self.layout.nx))
        self.reduction = (state_reduction(self.layout, problem.formation.masses_kg,
                                          is_planar(problem, initial.r, initial.v, self.scales))
                          if reduce else full)
        """The node coordinates the NLP carries (:func:`state_reduction`; ``reduce=False``: all)."""
        self.nxd = self.reduction.nxd
        """Decision coordinates per node state (``layout.nx`` is the full state)."""
        units = problem.units
        self.tau_nominal = units.time_to_hill(problem.horizon.duration_s) / self.scales.t_ref_hill
        self.free_time = bool(problem.horizon.free_final_time)
        self.tau_points = co.radau_points(self.degree)
        self.mx_graph = graph == "map"
        """The mapped graph is MX (its per-point functions stay SX); every other case is pure SX
        (the reference orbit of a free final time is an SX series, :mod:`planner.problem.reference`)."""
        self.check_copies = self.free_time and self.layout.cm_states
        """Check-point states as variables (copies tied by interpolation rows) instead of
        expressions, for a free final time with a tracked CM: measured on deploy-min-time with
        the interval templates, the substituted form took 117 iterations and 12.8 s against 72
        and 9.1 s with the copies (AMF ordering; on the earlier MX graph 233 and 204 s against
        52 and 24.6 s)."""
        self.hull_checks = bool(problem.mesh.hull_checks if hull_checks is None else hull_checks)
        """Whether every interval also bounds its control polynomial's hull (``mesh.hull_checks``)."""
        self._check_layout(problem.mesh.check_points if check_points is None else check_points,
                           self.hull_checks, extra_checks)
        self._allocate()
        self.x_initial = self._initial_scaled(initial)
        """The full scaled initial state (its :attr:`reduction` coordinates are fixed by bounds)."""
        self.tension_margin_N = 0.0
        """The margin of the tension limits at the nodes and check points, N
        (:mod:`planner.transcription.margins`; ``tension_margin``, default ``mesh.tension_margin``)."""
        self.guess_motion: Trajectory | None = None
        """The guess law's trajectory when the margin simulated it (:func:`margins.guess_motion`),
        which the simulated guess then samples instead of simulating it again; else ``None``."""
        if (problem.mesh.tension_margin if tension_margin is None else tension_margin) and \
                isinstance(initial, InitialState):
            from planner.transcription.margins import guess_motion, tension_margin_N

            try:
                self.guess_motion = guess_motion(self, initial)
            except (SolveError, ValueError, ArithmeticError):
                self.guess_motion = None
            self.tension_margin_N = tension_margin_N(self, initial, self.guess_motion)
        implied = self.reduction.expand_array(self.x_initial[self.reduction.keep])
        if not np.allclose(implied, self.x_initial, rtol=1e-10, atol=1e-10):
            raise ValueError("the initial state breaks the relations of the reduced coordinates "
                             f"(largest scaled gap {np.abs(implied - self.x_initial).max():.3g})")
        self._assemble()
        self.build_time_s = time.perf_counter() - start

    # ------------------------------------------------------------------ layout
    def _check_layout(self, check_points: int | Sequence[int] | np.ndarray, hull: bool,
                      extra: Sequence[Sequence[float] | np.ndarray] | None) -> None:
        """Per-interval check points: ``check_points`` per gap (one count, or one per interval),
        the hull points (``hull``) and the ``extra`` positions of each interval (unit time)."""
        counts = np.asarray(check_points, dtype=int)
        if counts.ndim == 0:
            counts = np.full(self.N, int(counts))
        if counts.shape != (self.N,):
            raise InputError(f"check_points must be one count or one per interval ({self.N})")
        if np.any(counts < 0):
            raise InputError(f"check_points must be >= 0, not {int(counts.min())}")
        extra = [()] * self.N if extra is None else list(extra)
        if len(extra) != self.N or any(not all(0.0 < x < 1.0 for x in e) for e in extra):
            raise InputError(f"extra_checks must hold positions in (0, 1) for each of the {self.N} intervals")
        self.check_counts = counts.copy()
        """Check points per gap between nodes, per interval."""
        self.extra_checks = [np.unique(np.asarray(e, float)) for e in extra]
        """Further check-point positions of each interval in its unit time (the exchange step)."""
        cache: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        sets = []
        for c, e in zip(counts, self.extra_checks, strict=True):
            key = (int(c), tuple(e))
            if key not in cache:
                cache[key] = self._check_set(int(c), hull, e)
            sets.append(cache[key])
        self.checked = np.flatnonzero([s.size > 0 for s, _, _ in sets])
        """Intervals with check points."""
        self.check_sets = [sets[i][0] for i in self.checked]
        """Check-point positions in each checked interval's unit time (see :meth:`check_fractions`)."""
        self.check_states = [sets[i][1] for i in self.checked]
        """``(m, d+1)`` per checked interval: its state at each check point from the node values."""
        self.check_controls = [sets[i][2] for i in self.checked]
        """``(m, d)`` per checked interval: its control at each check point from the collocation values."""
        self.check_row = {int(i): c for c, i in enumerate(self.checked)}
        """Interval -> its row in :attr:`checked`."""

    def _check_set(self, count: int, hull: bool,
                   extra: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, state and control matrices of ``count`` points per gap, ``extra`` and hull points."""
        nodes = co.state_nodes(self.degree)
        inner = np.arange(1, count + 1) / (count + 1)
        gaps = (nodes[:-1, None] + np.diff(nodes)[:, None] * inner[None, :]).ravel()
        s = np.concatenate([[0.0] if count else [], gaps, extra])
        control = co.control_interpolation_matrix(self.degree, s)
        if hull:
            hull_s, hull_rows = co.control_hull_matrix(self.degree)
            s, control = np.concatenate([s, hull_s]), np.vstack([control, hull_rows])
        return s, co.state_interpolation_matrix(self.degree, s), control

    def _allocate(self) -> None:
        lay = self.layout
        labels = [np.array([self._check_node(s) for s in sk], dtype=int) for sk in self.check_sets]
        self.index = allocate(self.N, self.degree, (self.nxd, lay.nu, lay.nz), self.checked, labels,
                              check_copies=self.check_copies, free_time=self.free_time,
                              explicit_starts=self.explicit_starts)
        """Where each variable sits in the decision vector (:mod:`planner.transcription.indices`)."""
        idx = self.index
        self.ix, self.iu, self.iz, self.izc, self.ixc = idx.ix, idx.iu, idx.iz, idx.izc, idx.ixc
        self.itf, self.itf_copies, self.nw, self.x_node = idx.itf, idx.itf_copies, idx.nw, idx.x_node

    @property
    def reduced(self) -> bool:
        """Whether the node states are carried in reduced coordinates (the ``reduce`` argument)."""
        return self.nxd < self.layout.nx

    def node_slices(self) -> dict[str, slice]:
        """Named slices of a node's decision coordinates, for the blocks the reduction keeps whole
        (``l``, ``ldot`` and the CM deviation; see :meth:`Layout.slices` for the full state)."""
        pos = {int(k): c for c, k in enumerate(self.reduction.keep)}
        return {name: slice(pos[sl.start], pos[sl.start] + sl.stop - sl.start)
                for name, sl in self.layout.slices().items()
                if all(k in pos for k in range(sl.start, sl.stop))}

    def check_fractions(self) -> list[np.ndarray]:
        """Check-point positions of each interval in :attr:`checked`, as fractions of the horizon.

        In each interval's unit time: its start seen from the right (where the control
        polynomial of the interval takes over) and ``check_points`` evenly spaced points
        inside each gap between consecutive nodes ``0, tau_1, ..., tau_d``, so
        ``m = 1 + d check_points`` per interval (none when ``check_points = 0``), and with
        ``hull_checks`` the abscissae of the control's interior Bernstein coefficients. At each the
        tensions of the state and control polynomials, their length rates and reel
        accelerations are bounded like the collocation values, so that the limits hold between
        the nodes too.
        """
        h = np.diff(self.breaks)
        return [self.breaks[i] + h[i] * s for i, s in zip(self.checked, self.check_sets, strict=True)]

    def node_fractions(self) -> np.ndarray:
        """``(N, d+1)`` node positions as fractions of the horizon."""
        h = np.diff(self.breaks)
        return self.breaks[:-1, None] + h[:, None] * co.state_nodes(self.degree)[None, :]

    def tau_final(self, w: np.ndarray | ca.SX) -> float | ca.SX:
        """Final time in ``tau`` of a (numeric or symbolic) decision vector."""
        return w[self.itf] * self.tau_nominal if self.free_time else self.tau_nominal

    def node_times_hill(self, w: np.ndarray) -> np.ndarray:
        """``(N, d+1)`` node times in Hill time units."""
        return self.node_fractions() * float(self.tau_final(w)) * self.scales.t_ref_hill

    def _r_ref(self, t_hill: np.ndarray | ca.SX) -> np.ndarray | ca.SX:
        """Reference CM position at Hill times (numeric array, or symbolic for free final time)."""
        if isinstance(t_hill, ca.SX | ca.MX):
            if not self.layout.cm_states:
                return ca.DM(self.reference.state(0.0)[0:3])
            return self.reference.casadi_interpolant()(t_hill)[0:3]
        return np.asarray(self.reference.state(np.atleast_1d(t_hill))).reshape(-1, 6)[:, 0:3]

    def _initial_scaled(self, initial: InitialLike) -> np.ndarray:
        p, lay = self.problem, self.layout
        units = p.units
        parts = [np.asarray(initial.r, float).T.ravel(), np.asarray(initial.v, float).T.ravel(),
                 np.asarray(p.formation.initial_lengths_m, float),
                 np.array([units.speed_mps_to_rel(v) for v in p.formation.initial_rates_mps])]
        if lay.cm_states:
            ref0 = np.asarray(self.reference.state(0.0), float).ravel()
            parts += [np.asarray(initial.R, float) - ref0[0:3], np.asarray(initial.V, float) - ref0[3:6]]
        return np.concatenate(parts) / lay.x_scale

    # ---------------------------------------------------------------- assembly
    def _assemble(self) -> None:
        """The rows' bounds, names and nodes, from one template per check layout
        (:meth:`interval_template`), and the simple bounds; the flat expression graph of
        :attr:`nlp` is built when it is first asked for."""
        N, d = self.N, self.degree
        self._built: dict[str, Any] = {}
        """The flat graph, its row function and the terminal rows once built, shared with
        :meth:`without_margin`'s copies."""
        self.templates: dict[tuple, tuple[ca.Function, RowPattern]] = {}
        """Check layout (:meth:`layout_key`) -> the template of its intervals' rows and their pattern."""
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []
        self.g_family: list[str] = []
        self.g_node: list[tuple[int, int]] = []
        state_names = self._state_names()
        for i in range(N):
            key = self.layout_key(i)
            if key not in self.templates:
                self.templates[key] = self.interval_template(i)
            pattern = self.templates[key][1]
            lbg.append(pattern.lbg)
            ubg.append(pattern.ubg)
            self.g_family += pattern.names
            self.g_node += [(i, int(j)) for j in pattern.nodes]
            if i < N - 1 and self.explicit_starts:
                n_cont = self.nxd + (1 if self.itf_copies.size else 0)
                lbg.append(np.zeros(n_cont))
                ubg.append(np.zeros(n_cont))
                self.g_family += [f"continuity of {n}" for n in state_names]
                self.g_family += ["continuity of final time"] * (n_cont - self.nxd)
                self.g_node += [(i + 1, 0)] * n_cont
        if self.problem.final.taut_after_stop:
            n_tail = int(self.terminal_expression()[1].numel())
            tmin = self.problem.units.force_n_to_rel(self.problem.bounds.tension_min_N) / self.scales.tension
            lbg.append(np.full(n_tail, tmin))
            ubg.append(np.full(n_tail, np.inf))
            self.g_family += self.model.taut_after_stop_names()
            self.g_node += [(N - 1, d)] * n_tail
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        self.lbx, self.ubx, self.x_family = node_bounds(self.problem, self.layout, self.index,
                                                        self.reduction.keep, self.x_initial, self.tau_nominal,
                                                        self.tension_margin_N)
        self.ng = self.lbg.size

    @property
    def nlp(self) -> dict[str, Any]:
        """The NLP as one flat expression graph ``{x, f, g}`` (SX; MX for the mapped graph), built
        on first use: the stage form, CasADi's own derivatives, the scenario NLP and the KKT check of
        a saved solution read it. A solve on the assembled derivatives
        (:mod:`planner.transcription.blocks`) needs none of it: its rows are the templates mapped
        over the intervals."""
        if "nlp" not in self._built:
            self._built["nlp"] = self._flat_nlp()
        return cast(dict[str, Any], self._built["nlp"])

    def _flat_nlp(self) -> dict[str, Any]:
        """Every row of every interval through :meth:`interval_rows`, then the terminal rows, in
        the order of :attr:`lbg`; the objective with its final-time term."""
        N = self.N
        sym = ca.MX if self.mx_graph else ca.SX
        w = sym.sym("w", self.nw)
        if self.itf_copies.size and self.mx_graph:
            raise InputError("the mapped graph does not support a free final time in stage form")
        tau_f = self._interval_final_times(w)
        t_nodes, rref = self._times_and_reference(tau_f)
        self._g: list = []
        J = self._collocation_rows(w, tau_f, t_nodes, rref)
        if self.problem.final.taut_after_stop:
            self._push(self.terminal_rows(w), 0.0, 0.0, [], (N - 1, self.degree))
        J = J + self.problem.objective.final_time * tau_f[-1]
        g = ca.vertcat(*self._g)
        del self._g
        if g.numel() != self.ng:
            raise RuntimeError("the flat graph's rows are out of step with the interval templates")
        return {"x": w, "f": J, "g": g}

    def _interval_final_times(self, w: ca.SX | ca.MX) -> list:
        """Each interval's final time in ``tau``: its copy in the stage form (:attr:`itf_copies`),
        else the one."""
        if self.itf_copies.size:
            return [w[k] * self.tau_nominal for k in self.itf_copies]
        return [self.tau_final(w)] * self.N

    def terminal_rows(self, w: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The terminal rows of decision vector ``w`` (``final.taut_after_stop``: the least
        tensions of the stopped formation, floored like the tensions; none otherwise)."""
        N, d = self.N, self.degree
        if not self.problem.final.taut_after_stop:
            return ca.SX(0, 1)
        tau_f = self._interval_final_times(w)[-1]
        t_end = float(self.node_fractions()[N - 1, d]) * tau_f * self.scales.t_ref_hill
        rref = (self._r_ref(t_end) if self.free_time
                else ca.DM(self._r_ref(np.array([t_end], float))[0]))
        return self.model.taut_after_stop(self.reduction.expand(w[self.ix[N - 1, d]]), rref)

    def terminal_expression(self) -> tuple[ca.SX, ca.SX]:
        """``(w, terminal_rows(w))`` on one SX symbol of the whole decision vector, built once (the
        row count of the assembly and the terminal derivatives of
        :func:`planner.transcription.blocks.block_derivatives` read the same graph)."""
        if "terminal" not in self._built:
            w = ca.SX.sym("w", self.nw)
            self._built["terminal"] = (w, self.terminal_rows(w))
        return cast(tuple[ca.SX, ca.SX], self._built["terminal"])

    def final_time_cost(self, w: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The objective's final-time term of ``w`` (``objective.final_time`` times ``tau_f``)."""
        return self.problem.objective.final_time * self._interval_final_times(w)[-1]

    def layout_key(self, i: int) -> tuple:
        """The check layout of interval ``i`` (its check-point positions): intervals with the same
        key have the same rows up to their data (:meth:`interval_template`)."""
        c = self.check_row.get(i)
        return () if c is None else tuple(self.check_sets[c])

    def local_variables(self, i: int) -> np.ndarray:
        """Interval ``i``'s variables: its start state, then its own (allocation order), then its
        final time when free."""
        own_end = self.ix[i + 1, 1].min() if i + 1 < self.N else self.nw
        own = np.arange(self.ix[i, 1].min(), own_end)
        tail = [] if not self.free_time else [self.itf_copies[i] if self.itf_copies.size else self.itf]
        return np.concatenate([self.ix[i, 0], own, tail]).astype(int)

    def interval_template(self, i: int) -> tuple[ca.Function, RowPattern]:
        """The rows of interval ``i`` as a function ``(v, p) -> (g, J)`` of its local variables
        ``v`` (:meth:`local_variables`) and its data ``p``, and the pattern of their bounds, names
        and nodes (the same for every interval of its :meth:`layout_key`).

        ``p = [h, node fractions 1..d, reference CM at nodes 1..d, at the check points, check
        fractions]`` (``h`` the interval's share of the horizon); with a free final time and a
        tracked CM the reference is evaluated at the symbolic times instead, as in the flat graph.
        """
        d = self.degree
        V = self.local_variables(i)
        v = ca.SX.sym("v", V.size)
        c = self.check_row.get(i)
        m = 0 if c is None else self.check_sets[c].size
        p = ca.SX.sym("p", 1 + d + 3 * d + 3 * m + m)
        w = ca.SX.zeros(self.nw)  # only the local entries are read
        for k, g in enumerate(V):
            w[int(g)] = v[k]
        tau_f = v[-1] * self.tau_nominal if self.free_time else self.tau_nominal
        t = [None] + [p[1 + j] * tau_f * self.scales.t_ref_hill for j in range(d)]
        rref = [None] + [p[1 + d + 3 * j:1 + d + 3 * j + 3] for j in range(d)]
        rcheck = [p[1 + 4 * d + 3 * k:1 + 4 * d + 3 * k + 3] for k in range(m)]
        t_check = [p[1 + 4 * d + 3 * m + k] * tau_f * self.scales.t_ref_hill for k in range(m)]
        if self.free_time and self.layout.cm_states:  # the reference at the symbolic times
            rref = [None] + [self._r_ref(t[j]) for j in range(1, d + 1)]
            rcheck = [self._r_ref(tc) for tc in t_check]
        rows: list = []
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        names: list[str] = []
        nodes: list[int] = []

        def push(expr: ca.SX, low: Bound, high: Bound, labels: list[str], j: int) -> None:
            n = expr.numel()
            if n == 0:
                return
            rows.append(expr)
            lo.append(np.broadcast_to(np.asarray(low, float), (n,)))
            hi.append(np.broadcast_to(np.asarray(high, float), (n,)))
            names.extend(labels)
            nodes.extend([j] * n)

        J = self.interval_rows(self.interval_variables(w, i), c, p[0] * tau_f, t, rref,
                               list(zip(rcheck, t_check, strict=True)), push)
        g = ca.vertcat(*rows)
        fn = ca.Function(f"interval_rows_{i}", [v, p], [g, J], ["v", "p"], ["g", "J"])
        return fn, RowPattern(np.concatenate(lo), np.concatenate(hi), names, np.asarray(nodes, int))

    def _times_and_reference(self, tau_f: list) -> tuple[list, list]:
        """Node times (Hill) and reference CM positions, numeric unless the final time is free;
        ``tau_f`` holds each interval's final time."""
        N, d = self.N, self.degree
        frac = self.node_fractions()
        if self.free_time:
            t_ref = self.scales.t_ref_hill
            t_nodes = [[frac[i, j] * tau_f[i] * t_ref for j in range(d + 1)] for i in range(N)]
            return t_nodes, [[self._r_ref(t_nodes[i][j]) for j in range(d + 1)] for i in range(N)]
        t_num = frac * np.asarray(tau_f, float)[:, None] * self.scales.t_ref_hill
        rr = self._r_ref(t_num.ravel()).reshape(N, d + 1, 3)
        return t_num.tolist(), [[ca.DM(rr[i, j]) for j in range(d + 1)] for i in range(N)]

    def _collocation_rows(self, w: ca.SX | ca.MX, tau_f: list, t_nodes: list, rref: list) -> ca.SX | ca.MX:
        """Push the rows of every interval (and continuity) stage by stage; return the quadrature
        cost. ``tau_f`` holds each interval's final time."""
        N, d = self.N, self.degree
        state_names = self._state_names()
        mapped = self._mapped_points(w, tau_f, t_nodes, rref) if self.graph == "map" else None
        rcheck = self._check_reference(tau_f)
        J = 0.0
        for i in range(N):
            h = (self.breaks[i + 1] - self.breaks[i]) * tau_f[i]
            c, rc = rcheck.get(i, (None, []))
            points = (None if mapped is None
                      else [[out[:, i * d + j - 1] for out in mapped] for j in range(1, d + 1)])

            def push(expr: ca.SX, lo: Bound, hi: Bound, names: list[str], j: int, i: int = i) -> None:
                self._push(expr, lo, hi, names, (i, j))

            J = J + self.interval_rows(self.interval_variables(w, i), c, h, t_nodes[i], rref[i], rc, push,
                                       points)
            if i < N - 1 and self.explicit_starts:
                self._push(w[self.ix[i + 1, 0]] - w[self.ix[i, d]], 0.0, 0.0,
                           [f"continuity of {n}" for n in state_names], (i + 1, 0))
                if self.itf_copies.size:  # after the state's rows: stage i+1's state is [X, tf]
                    self._push(w[self.itf_copies[i + 1]] - w[self.itf_copies[i]], 0.0, 0.0,
                               ["continuity of final time"], (i + 1, 0))
        return J

    def interval_variables(self, w: ca.SX | ca.MX, i: int) -> tuple[list, ...]:
        """Interval ``i``'s node states ``X[i, 0..d]``, controls, tensions, check tensions and
        check-state copies (:attr:`check_copies`) in ``w``; the states are full (expanded from
        the decision coordinates, :attr:`reduction`)."""
        d, full = self.degree, self.reduction.expand
        c = self.check_row.get(i)
        checks = ([], []) if c is None else ([w[k] for k in self.izc[c]], [full(w[k]) for k in self.ixc[c]]
                                             if self.check_copies else [])
        return ([full(w[self.ix[i, j]]) for j in range(d + 1)], [w[self.iu[i, j]] for j in range(d)],
                [w[self.iz[i, j]] for j in range(d)], *checks)

    def interval_rows(self, V: tuple[list, ...], c: int | None, h: Any, t_nodes: list,
                      rref: list, rcheck: list, push: Push, points: list | None = None) -> Any:
        """The rows of one interval through ``push(expr, lo, hi, names, j)`` (``j`` its node, for
        messages); returns its quadrature cost.

        The one definition of an interval's rows, used for the NLP and for its per-interval
        derivatives (:mod:`planner.transcription.blocks`): ``V`` holds the symbols from
        :meth:`interval_variables`, ``c`` the interval's row in :attr:`checked` (``None``:
        no check points), ``h`` its length in ``tau``, ``t_nodes``, ``rref`` and ``rcheck`` the
        Hill times and reference CM positions of its nodes and check points. ``points`` are the
        precomputed point outputs of the mapped graph.
        """
        lay, d, pm = self.layout, self.degree, self.model
        keep = self.reduction.keep.tolist()
        X, U, Z, Zc, Xc = V
        D = co.differentiation_matrix(d).tolist()  # Python floats: no NumPy dispatch per SX product
        b = co.quadrature_weights(d)
        tether_rows = [f"tether constraint A T = b on tether {k + 1}" for k in range(lay.n_teth)]
        families = ([f"dynamics of {n}" for n in self._state_names()], tether_rows, pm.path_names)
        J = 0.0
        for j in range(1, d + 1):
            if points is None:
                dxs = sum(D[j][m] * X[m] for m in range(d + 1))
                dyn, ten, path, L = pm.point(X[j], dxs, U[j - 1], Z[j - 1], h, t_nodes[j], rref[j])
            else:
                dyn, ten, path, L = points[j - 1]
            dyn = dyn[keep]
            J = J + h * b[j - 1] * L
            lows: tuple[Bound, ...] = (0.0, 0.0, pm.path_lb)
            highs: tuple[Bound, ...] = (0.0, 0.0, pm.path_ub)
            for expr, lo, hi, names in zip((dyn, ten, path), lows, highs, families, strict=True):
                push(expr, lo, hi, names, j)
        if c is not None:
            self._check_rows(X, U, Zc, Xc, c, rcheck, push)
        return J

    def _check_reference(self, tau_f: list) -> dict[int, tuple[int, list]]:
        """Interval -> (row in :attr:`checked`, ``(reference CM position, Hill time)`` of its check points);
        ``tau_f`` holds each interval's final time."""
        frac = self.check_fractions()
        if not frac:
            return {}
        t_ref = self.scales.t_ref_hill
        tt = [[f * tau_f[i] * t_ref for f in row] for row, i in zip(frac, self.checked, strict=True)]
        if self.free_time:
            rr = [[self._r_ref(t) for t in row] for row in tt]
        else:
            rows = [row * tau_f[i] for row, i in zip(frac, self.checked, strict=True)]
            num = self._r_ref(np.concatenate(rows) * t_ref)
            cut = np.cumsum([row.size for row in frac])[:-1]
            rr = [[ca.DM(v) for v in part] for part in np.split(num, cut)]
        return {int(i): (c, list(zip(rr[c], tt[c], strict=True))) for c, i in enumerate(self.checked)}

    def _check_node(self, s: float) -> int:
        """Node label of a check point: the next collocation point (messages, stage order)."""
        return int(np.searchsorted(self.tau_points, s, side="right")) + 1

    def _check_rows(self, X: list, U: list, Zc: list, Xc: list, c: int, rref: list, push: Push) -> None:
        """Limits at the check points of an interval (row ``c`` of :attr:`checked`; see
        :meth:`check_fractions`).

        The tensions there are decision variables ``Tc`` (simply bounded by the floor and
        ceiling) tied to the interpolated state and control (expressions in the node values)
        by the acceleration-level tether constraint ``A(r) Tc = b`` (the residual of the
        collocation points), which defines ``Tc = A^-1 b`` where ``A`` is regular; the reel
        rate and acceleration of the polynomials there are linear rows. With
        :attr:`check_copies` the interpolated state is the variable ``Xc`` tied by rows.
        """
        d, lay = self.degree, self.layout
        K = lay.n_teth
        Ls, Lc = self.check_states[c].tolist(), self.check_controls[c].tolist()  # as in interval_rows
        limits = check_limits(self.problem, self.layout)
        ldot = lay.slices()["ldot"]
        for k, s in enumerate(self.check_sets[c]):
            xs: Any = sum(Ls[k][m] * X[m] for m in range(d + 1) if Ls[k][m] != 0.0)
            us: Any = sum(Lc[k][m] * U[m] for m in range(d) if Lc[k][m] != 0.0)
            node = self._check_node(s)
            if Xc:
                names = [f"state polynomial at a check point: {n}" for n in self._state_names()]
                push((Xc[k] - xs)[self.reduction.keep.tolist()], 0.0, 0.0, names, node)
                xs = Xc[k]
            push(self.model.check_residual(xs, us, Zc[k], *rref[k]), 0.0, 0.0,
                 [f"tether constraint A T = b on tether {t + 1} between nodes" for t in range(K)], node)
            rows = {"rate": (xs[ldot], "reel rate bound"), "accel": (us[0:K], "reel acceleration bound")}
            for key, (expr, label) in rows.items():
                if key in limits:
                    names = [f"{label} on tether {t + 1} between nodes" for t in range(K)]
                    push(expr, *limits[key], names, node)

    def _mapped_points(self, w: ca.MX, tau_f: list, t_nodes: list, rref: list) -> list[ca.MX]:
        """All collocation points in one ``map`` call of the SX point function (``graph='map'``).

        Derivatives are then taken of the small point function once instead of the whole
        flat graph; the outputs are ``(rows, N d)`` matrices, column ``i d + j - 1`` for point
        ``(i, j)``.
        """
        lay, N, d = self.layout, self.N, self.degree
        P = N * d
        XA = self.reduction.expand(ca.reshape(w[self.ix.reshape(-1).tolist()], self.nxd, N * (d + 1)))
        D = co.differentiation_matrix(d)
        M = np.zeros((N * (d + 1), P))
        for i in range(N):
            M[i * (d + 1):(i + 1) * (d + 1), i * d:(i + 1) * d] = D[1:, :].T
        pts = [(i, j) for i in range(N) for j in range(1, d + 1)]
        XJ = ca.horzcat(*[XA[:, i * (d + 1) + j] for i, j in pts])
        cols, rows = np.nonzero(M.T)  # column-major, the order of CasADi's nonzeros
        Msp = ca.DM(ca.Sparsity.triplet(*M.shape, rows.tolist(), cols.tolist()), M[rows, cols].tolist())
        DXJ = ca.mtimes(XA, Msp)
        UJ = ca.reshape(w[self.iu.reshape(-1).tolist()], lay.nu, P)
        ZJ = ca.reshape(w[self.iz.reshape(-1).tolist()], lay.nz, P)
        H = ca.horzcat(*[(self.breaks[i + 1] - self.breaks[i]) * tau_f[i] for i, _ in pts])
        T = ca.horzcat(*[t_nodes[i][j] for i, j in pts])
        R = ca.horzcat(*[rref[i][j] for i, j in pts])
        return list(self.model.point.map(P)(XJ, DXJ, UJ, ZJ, H, T, R))

    def _state_names(self) -> list[str]:
        lay = self.layout
        names = [f"relative position of satellite {i // 3 + 1}" for i in range(3 * lay.n_sat)]
        names += [f"relative velocity of satellite {i // 3 + 1}" for i in range(3 * lay.n_sat)]
        names += [f"length of tether {k + 1}" for k in range(lay.n_teth)]
        names += [f"length rate of tether {k + 1}" for k in range(lay.n_teth)]
        if lay.cm_states:
            names += ["CM position"] * 3 + ["CM velocity"] * 3
        return [names[k] for k in self.reduction.keep]

    def _push(self, expr: ca.SX, lo: Bound, hi: Bound, names: list[str],
              node: tuple[int, int]) -> None:
        """Add the rows of ``expr`` to the flat graph (their bounds and names are :attr:`lbg`'s,
        from the templates' patterns)."""
        if expr.numel():
            self._g.append(expr)

    # ------------------------------------------------------------ pack/unpack
    def pack(self, X: np.ndarray, U: np.ndarray, Z: np.ndarray, tau_f: float | None = None) -> np.ndarray:
        """Scaled decision vector from internal-unit arrays ``X (N, d+1, nx)``, ``U, Z (N, d, .)``."""
        lay = self.layout
        w = np.zeros(self.nw)
        X = np.asarray(X)
        keep = self.reduction.keep
        w[self.ix[:, 0]] = X[:, 0, keep] / lay.x_scale[keep]
        w[self.ix[:, 1:]] = X[:, 1:, keep] / lay.x_scale[keep]
        w[self.iu] = np.asarray(U) / lay.u_scale
        w[self.iz] = np.asarray(Z) / lay.z_scale
        if self.free_time:
            w[self.itf] = (tau_f if tau_f is not None else self.tau_nominal) / self.tau_nominal
            w[self.itf_copies] = w[self.itf]
        tau = tau_f if tau_f is not None else self.tau_nominal
        for c, i in enumerate(self.checked if self.check_copies else []):
            w[self.ixc[c]] = self.check_states[c] @ w[self.ix[i]]
        if self.checked.size:
            tensions = self._check_tensions(w, tau)
            for c in range(self.checked.size):
                w[self.izc[c]] = tensions[c]
        return w

    def _check_tensions(self, w: np.ndarray, tau_f: float) -> list[np.ndarray]:
        """Scaled tensions ``A^-1 b`` at the check points of the state and control polynomials in
        ``w``: one ``(m, nz)`` array per interval in :attr:`checked`."""
        xs = self.reduction.expand_array(np.concatenate([Ls @ w[self.ix[i]] for i, Ls in
                                                          zip(self.checked, self.check_states, strict=True)]))
        us = np.concatenate([Lc @ w[self.iu[i]]
                             for i, Lc in zip(self.checked, self.check_controls, strict=True)])
        t = np.concatenate(self.check_fractions()) * tau_f * self.scales.t_ref_hill
        out = self.polynomial_tensions(xs, us, t)
        return np.split(out, np.cumsum([idx.shape[0] for idx in self.izc])[:-1])

    def polynomial_tensions(self, xs: np.ndarray, us: np.ndarray, t_hill: np.ndarray) -> np.ndarray:
        """Scaled tensions ``A^-1 b`` ``(n, nz)`` of scaled states ``(n, nx)`` and controls ``(n, nu)``
        at Hill times ``t_hill`` (the residual of :meth:`PointModel.check_residual` solved)."""
        rr = self._r_ref(np.asarray(t_hill, float))
        t = np.asarray(t_hill, float).reshape(1, -1)
        return np.asarray(self.model.check.map(xs.shape[0])(xs.T, us.T, rr.T, t)).T

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Internal-unit ``X (N, d+1, nx)``, ``U (N, d, nu)``, ``Z (N, d, nz)`` of a decision vector."""
        lay = self.layout
        w = np.asarray(w, float).ravel()
        X = self.reduction.expand_array(w[self.ix]) * lay.x_scale
        return X, w[self.iu] * lay.u_scale, w[self.iz] * lay.z_scale

    def without_margin(self) -> Transcription:
        """This transcription on the plain tension limits (``mesh.tension_margin`` off).

        The margin tightens only the simple bounds of the tensions (:func:`node_bounds`), so the
        copy shares the rows, the variables and the expression graph and differs in :attr:`lbx`,
        :attr:`ubx` and :attr:`tension_margin_N`: the transcription that ``mesh.tension_margin =
        false`` builds, and one solver serves both (the continuation of
        :func:`planner.solving.verified_solve.margin_solve`).
        """
        plain = copy.copy(self)
        plain.problem = dataclasses.replace(self.problem, mesh=dataclasses.replace(self.problem.mesh,
                                                                                   tension_margin=False))
        plain.tension_margin_N = 0.0
        plain.lbx, plain.ubx, plain.x_family = node_bounds(self.problem, self.layout, self.index,
                                                           self.reduction.keep, self.x_initial,
                                                           self.tau_nominal, 0.0)
        return plain

    def evaluate_rows_with(self, rows: ca.Function) -> None:
        """Evaluate :meth:`constraint_values` with ``rows`` (``w -> g``, e.g. the solver's mapped
        templates, :attr:`planner.transcription.blocks.BlockDerivatives.constraints`) instead of a
        function of the flat graph, which is then not built for it."""
        self._built["g"] = rows

    def constraint_values(self, w: np.ndarray) -> np.ndarray:
        """The constraint rows ``g(w)`` of a numeric decision vector (scaled, the order of :attr:`lbg`)."""
        if "g" not in self._built:
            self._built["g"] = ca.Function("g", [self.nlp["x"]], [self.nlp["g"]])
        return np.asarray(self._built["g"](w)).ravel()

    def reference_states(self, t_hill: np.ndarray) -> np.ndarray:
        """Reference CM states ``(len(t), 6)`` at Hill times."""
        return np.asarray(self.reference.state(np.atleast_1d(t_hill)), float).reshape(-1, 6)


def _spin_inertia(problem: Problem, r0: np.ndarray, n_ref0: np.ndarray) -> float:
    """Initial moment of inertia about the initial normal, ``n^T J(r_0) n`` (kg m^2)."""
    J = fm.inertia_tensor(problem.formation.formation(problem.units), ca.DM(np.asarray(r0, float)))
    n = ca.DM(np.asarray(n_ref0, float))
    return float(n.T @ J @ n)
