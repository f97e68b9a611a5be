"""One NLP for K scenarios that share one reel plan.

Each scenario ``k = 0 .. K-1`` (scenario 0 the nominal) is its own problem (other masses, areas
and reflectivities, initial spin: :mod:`planner.problem.scenarios`) transcribed by
:class:`~planner.transcription.nlp.Transcription` on the same mesh and check points, with its own
decision vector ``w_k`` (states ``X_k``, controls ``U_k``, tensions ``Z_k``, check tensions),
its own rows ``g_k(w_k)`` and bounds (the tension floor among them) and its objective
``J_k(w_k)``. The scenario NLP is

    min_{w_0..w_{K-1}}  (1/K) sum_k J_k(w_k)
    s.t.  lbg_k <= g_k(w_k) <= ubg_k,  lbx_k <= w_k <= ubx_k      (every scenario)
          w_k[s] = w_0[s]                                          (k = 1 .. K-1)

with ``s`` the reel plan (:meth:`ScenarioTranscription.shared_indices`): the controls (reel
accelerations, and the planned station-keeping acceleration when the problem plans one), a
free final time, and the reel's own states, the tether lengths ``l`` and rates ``ldot`` at
every node. The reels are commanded once, whichever scenario the formation turns out to be,
and the reel states follow from the commands alone (``l' = ldot``, ``ldot' = l''``, from the
initial lengths and rates every scenario shares), so they are one trajectory too.

Rows on the reel plan alone (the kinematics of ``l`` and ``ldot``, the triangle inequality, the
reel rate and acceleration limits between the nodes) are then the same function of the same
entries in every scenario: scenario ``k >= 1``'s copy of such a row is left out
(:attr:`ScenarioTranscription.kept_rows`), since K copies of one row make the constraint
Jacobian rank deficient, and IPOPT, regularizing the KKT matrix at every iteration, then creeps
to the optimum in short steps (deploy-robust-spin, K = 8 at 30 intervals: 35 iterations ending
at IPOPT's acceptable level, 3e-4 above the optimum, before the rows were left out). A row is
left out only where it depends on the shared entries alone, its bounds are the nominal's
and its values equal the nominal's at two test points.

The sharing is ``K - 1`` blocks of equality rows ``w_k[s] - w_0[s] = 0`` after every scenario's
rows (``sharing="rows"``; none for an entry the bounds fix to the nominal's value in both, such as
the initial lengths), or the same decision variables for every scenario (``"variables"``):
scenario ``k``'s reel plan is the nominal's entries of the decision vector. Both give the same
optimum in exact arithmetic; :data:`DEFAULT_SHARING` says which is the default and why.

Derivatives: each scenario's Jacobian and Lagrangian Hessian come from its own per-interval
templates (:func:`planner.transcription.blocks.block_derivatives`) and are assembled here: the
Jacobian is block diagonal (each scenario's kept rows) plus the constant tie rows, the Hessian
block diagonal with each scenario's objective multiplier ``lam_f / K`` and its rows'
multipliers (zero for a row left out; the tie rows are linear). With shared variables a
scenario's columns are mapped onto the decision vector (``J_k P_k``, ``P_k^T H_k P_k``). Rows
and variables are ordered scenario by scenario; IPOPT with MUMPS orders the factorization
itself, so the stage-wise order inside each scenario is kept and nothing else is needed for the
solver.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import casadi as ca
import numpy as np
from scipy import sparse

from planner.errors import InputError
from planner.problem.spec import Problem
from planner.transcription.blocks import block_derivatives
from planner.transcription.nlp import InitialLike, ReferenceLike, Transcription

SHARING = ("rows", "variables")
"""How the scenarios share the controls (module docstring)."""

DEFAULT_SHARING = "variables"
"""The sharing :class:`ScenarioTranscription` uses unless told. Measured on bench-planar-deploy at
40 intervals, K = 4 drawn from problems/uncertainty/planning.toml, the two forms alternated twice
on the shared 2-core machine (load average 6-7): both 17 iterations to the same optimum (objectives
equal to 1e-11), solve 32.9 and 25.3 s with shared variables, 24.0 and 31.6 s with tie rows (no
difference beyond the machine's noise), build 47.3 and 23.5 s against 64.2 and 57.1 s (the
controls alone shared, before the reel states were). Shared variables are kept: the smaller NLP
(no ``K - 1`` blocks of tie rows and tied variables), built faster."""


class ScenarioTranscription:
    """The NLP of K scenarios on one mesh sharing their reel plan: ``nlp = {x, f, g}`` and bounds.

    Parameters
    ----------
    problems, initials, references
        Each scenario's problem, consistent initial state and reference orbit (scenario 0 the nominal).
    intervals, degree, breaks, check_points, extra_checks, hull_checks
        The one mesh of every scenario (as :class:`~planner.transcription.nlp.Transcription`).
    sharing
        ``"rows"`` or ``"variables"`` (module docstring).
    codegen
        Compile each scenario's per-interval derivatives (:mod:`planner.transcription.codegen`).
    """

    def __init__(self, problems: Sequence[Problem], initials: Sequence[InitialLike],
                 references: Sequence[ReferenceLike], *, intervals: int | None = None,
                 degree: int | None = None, breaks: np.ndarray | None = None,
                 check_points: int | Sequence[int] | None = None,
                 extra_checks: Sequence[Sequence[float]] | None = None, hull_checks: bool | None = None,
                 sharing: str = DEFAULT_SHARING, codegen: bool = False) -> None:
        start = time.perf_counter()
        if not problems or len(problems) != len(initials) or len(problems) != len(references):
            raise InputError("give at least one scenario, and one initial state and one reference orbit "
                             "for each")
        if sharing not in SHARING:
            raise InputError(f"unknown control sharing {sharing!r}: expected one of {', '.join(SHARING)}")
        self.sharing = sharing
        self.transcriptions = [Transcription(p, i, r, intervals=intervals, degree=degree, breaks=breaks,
                                             check_points=check_points, extra_checks=extra_checks,
                                             hull_checks=hull_checks)
                               for p, i, r in zip(problems, initials, references, strict=True)]
        """Each scenario's own transcription (the same mesh and check points)."""
        self.K = len(self.transcriptions)
        self._check_compatible()
        self._layout()
        self._assemble(codegen)
        self.build_time_s = time.perf_counter() - start

    @property
    def nominal(self) -> Transcription:
        """Scenario 0's transcription."""
        return self.transcriptions[0]

    def shared_indices(self, k: int) -> np.ndarray:
        """Scenario ``k``'s shared entries of its own decision vector (the reel plan): its controls, its
        final time when free, then its reel states ``l`` and ``ldot`` at every node and check-point
        copy, where the node coordinates carry them whole (:meth:`Transcription.node_slices`)."""
        tr = self.transcriptions[k]
        slices = tr.node_slices()
        reel = [np.zeros(0, dtype=int)]
        for name in ("l", "ldot"):
            if name in slices:
                reel += [tr.ix[..., slices[name]].ravel()] + [c[:, slices[name]].ravel() for c in tr.ixc
                                                             if c.shape[1]]
        states = np.unique(np.concatenate(reel))  # a boundary node is one variable of two intervals
        return np.concatenate([tr.iu.ravel(), [tr.itf] if tr.free_time else [], states]).astype(int)

    def _check_compatible(self) -> None:
        tr0 = self.nominal
        for k, tr in enumerate(self.transcriptions[1:], start=1):
            same = (tr.N == tr0.N and tr.degree == tr0.degree and np.array_equal(tr.breaks, tr0.breaks)
                    and tr.iu.shape == tr0.iu.shape and tr.free_time == tr0.free_time
                    and np.array_equal(tr.check_counts, tr0.check_counts)
                    and all(np.array_equal(a, b)
                            for a, b in zip(tr.extra_checks, tr0.extra_checks, strict=True)))
            if not same:
                raise InputError(f"scenario {k} ({tr.problem.name}) does not share the nominal's mesh, "
                                 "controls and horizon: scenarios may differ only in their physical "
                                 "parameters")
            if tr.tau_nominal != tr0.tau_nominal:
                raise InputError(f"scenario {k} ({tr.problem.name}) has another horizon or time scale than "
                                 "the nominal: give every scenario the nominal's [horizon] and [scales]")
            reel = np.r_[tr0.layout.slices()["l"], tr0.layout.slices()["ldot"]]
            if not (np.allclose(tr.layout.u_scale, tr0.layout.u_scale, rtol=1e-14, atol=0.0)
                    and np.allclose(tr.layout.x_scale[reel], tr0.layout.x_scale[reel], rtol=1e-14, atol=0.0)):
                raise InputError(f"scenario {k} ({tr.problem.name}) scales its reel plan differently from "
                                 "the nominal: give every scenario the nominal's [scales]")

    def _layout(self) -> None:
        """Where each scenario's decision vector sits in ``x`` (:attr:`maps`) and the tie rows."""
        sizes = [tr.nw for tr in self.transcriptions]
        shared0 = self.shared_indices(0)
        self.maps: list[np.ndarray] = []
        """``maps[k][i]``: the entry of ``x`` holding entry ``i`` of scenario ``k``'s own vector."""
        start = 0
        for k, n in enumerate(sizes):
            m = np.full(n, -1, dtype=int)
            if self.sharing == "rows" or k == 0:
                m[:] = start + np.arange(n)
            else:
                own = np.ones(n, bool)
                own[self.shared_indices(k)] = False
                m[own] = start + np.arange(int(own.sum()))
                m[self.shared_indices(k)] = self.maps[0][shared0]
            self.maps.append(m)
            start = int(m.max()) + 1
        self.nw = start
        self.kept_rows = self._kept_rows()
        """``kept_rows[k]``: scenario ``k``'s own rows in the NLP (all of the nominal's; a later scenario's
        without its copies of the nominal's rows on the reel plan alone, module docstring)."""
        self.row_offsets = np.concatenate([[0], np.cumsum([r.size for r in self.kept_rows])]).astype(int)
        """Scenario ``k``'s kept rows are ``row_offsets[k]:row_offsets[k + 1]``; the tie rows follow."""
        ties: list[tuple[int, int]] = []
        tr0 = self.nominal
        if self.sharing == "rows":  # no tie between two entries their bounds fix to one value (a zero row)
            for k, tr in enumerate(self.transcriptions[1:], start=1):
                sk = self.shared_indices(k)
                fixed = ((tr.lbx[sk] == tr.ubx[sk]) & (tr0.lbx[shared0] == tr0.ubx[shared0])
                         & (tr.lbx[sk] == tr0.lbx[shared0]))
                ties += list(zip(self.maps[k][sk[~fixed]], self.maps[0][shared0[~fixed]], strict=True))
        self.n_ties = len(ties)
        n = self.n_ties
        rows = np.repeat(np.arange(n), 2)
        cols = np.array(ties, dtype=int).ravel()
        vals = np.tile([1.0, -1.0], n)
        sparsity, order = ca.Sparsity.triplet(n, self.nw, rows.tolist(), cols.tolist(), True)
        nonzeros = np.empty(vals.size)
        nonzeros[np.asarray(order, dtype=int)] = vals  # triplet i is nonzero order[i] (column-major)
        self.tie_matrix = ca.DM(sparsity, nonzeros.tolist())
        """``(n_ties, nw)``: the rows ``w_k[shared] - w_0[shared] = 0``."""
        lbx, ubx = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        for k, tr in enumerate(self.transcriptions):  # shared variables: the tightest of all bounds
            lbx[self.maps[k]] = np.maximum(lbx[self.maps[k]], tr.lbx)
            ubx[self.maps[k]] = np.minimum(ubx[self.maps[k]], tr.ubx)
        self.lbx, self.ubx = lbx, ubx
        kept = list(zip(self.transcriptions, self.kept_rows, strict=True))
        self.lbg = np.concatenate([tr.lbg[r] for tr, r in kept] + [np.zeros(n)])
        self.ubg = np.concatenate([tr.ubg[r] for tr, r in kept] + [np.zeros(n)])
        self.ng = self.lbg.size

    def _kept_rows(self) -> list[np.ndarray]:
        """Each scenario's rows but a later scenario's copies of the nominal's rows on the reel plan:
        a row left out depends on the shared entries alone (its Jacobian's columns, the nominal's
        row's), has the nominal's bounds and the nominal's values at two test points (random, with
        the nominal's shared entries)."""
        tr0 = self.nominal
        rng = np.random.default_rng(0)
        tests = [1.0 + 0.1 * rng.standard_normal(tr0.nw) for _ in range(2)]
        values0 = [tr0.constraint_values(w) for w in tests]
        pattern0 = _row_columns(tr0)
        shared = self.shared_indices(0)  # the same entries of every scenario's own vector
        out = [np.arange(tr0.ng)]
        for tr in self.transcriptions[1:]:
            pattern = _row_columns(tr)
            own = np.ones(tr.nw, bool)
            own[shared] = False
            same = ((pattern[:, np.flatnonzero(own)].getnnz(axis=1) == 0)
                    & ((pattern != pattern0).getnnz(axis=1) == 0) & (tr.lbg == tr0.lbg) & (tr.ubg == tr0.ubg))
            for w0, g0 in zip(tests, values0, strict=True):
                w = 1.0 + 0.1 * rng.standard_normal(tr.nw)
                w[shared] = w0[shared]
                same &= np.isclose(tr.constraint_values(w), g0, rtol=1e-12, atol=1e-14)
            out.append(np.flatnonzero(~same))
        return out

    def _assemble(self, codegen: bool) -> None:
        x = ca.MX.sym("x", self.nw)
        fs = [ca.Function(f"f_{k}", [tr.nlp["x"]], [tr.nlp["f"]]) for k, tr in enumerate(self.transcriptions)]
        gs = [ca.Function(f"g_{k}", [tr.nlp["x"]], [tr.nlp["g"]]) for k, tr in enumerate(self.transcriptions)]
        each = [f(x[m.tolist()]) for f, m in zip(fs, self.maps, strict=True)]
        self.objectives = ca.Function("objectives", [x], [ca.vertcat(*each)])
        """``x -> (K,)``: each scenario's own objective ``J_k`` at its slice of ``x``."""
        f = sum(self.objectives(x)[k] for k in range(self.K)) / self.K
        g = ca.vertcat(*[gk(x[m.tolist()])[r.tolist()] for gk, m, r in zip(gs, self.maps, self.kept_rows,
                                                                             strict=True)],
                       ca.mtimes(self.tie_matrix, x))
        self.nlp = {"x": x, "f": f, "g": g}
        self.options: dict[str, ca.Function] = {}
        """``nlpsol`` options handing the assembled derivatives to the solver (empty: CasADi's own)."""
        blocks = [block_derivatives(tr, codegen=codegen) for tr in self.transcriptions]
        if all(b is not None for b in blocks):
            self.options = self._derivatives([b for b in blocks if b is not None])
        self.derivatives = ("compiled" if codegen else "templates") if self.options else "casadi"

    def _derivatives(self, blocks: list) -> dict[str, ca.Function]:
        """``jac_g`` and ``hess_lag`` of the scenario NLP from each scenario's block derivatives."""
        x = ca.MX.sym("x", self.nw)
        p = ca.MX.sym("p", 0, 1)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.ng)
        g_parts, j_parts, h_sum = [], [], ca.MX(self.nw, self.nw)
        for k, (b, m) in enumerate(zip(blocks, self.maps, strict=True)):
            xk = x[m.tolist()]
            lk = lam_g[int(self.row_offsets[k]):int(self.row_offsets[k + 1])]
            rows = self.kept_rows[k].tolist()
            gk, jk = b.jac_g(xk, p)
            hk = b.hess_lag(xk, p, lam_f / self.K, ca.mtimes(self._row_selection(k).T, lk))
            P = self._selection(k)
            g_parts.append(gk[rows])
            j_parts.append(ca.mtimes(jk[rows, :], P))
            full = hk + hk.T - ca.diag(ca.diag(hk))
            h_sum = h_sum + ca.mtimes(P.T, ca.mtimes(full, P))
        g_parts.append(ca.mtimes(self.tie_matrix, x))
        j_parts.append(ca.MX(self.tie_matrix))
        jac = ca.Function("scenarios_jac_g", [x, p], [ca.vertcat(*g_parts), ca.vertcat(*j_parts)],
                          ["x", "p"], ["g", "jac_g_x"])
        hess = ca.Function("scenarios_hess_l", [x, p, lam_f, lam_g], [ca.triu(h_sum)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return {"jac_g": jac, "hess_lag": hess}

    def _selection(self, k: int) -> ca.DM:
        """``P_k (nw_k, nw)``: ``w_k = P_k x``."""
        m = self.maps[k]
        return ca.DM(ca.Sparsity.triplet(m.size, self.nw, list(range(m.size)), m.tolist()), 1.0)

    def _row_selection(self, k: int) -> ca.DM:
        """``S_k (kept, ng_k)``: scenario ``k``'s kept rows of its own rows, ``g_k[kept] = S_k g_k``."""
        r = self.kept_rows[k]
        ng = self.transcriptions[k].ng
        return ca.DM(ca.Sparsity.triplet(r.size, ng, list(range(r.size)), r.tolist()), 1.0)

    # ------------------------------------------------------------ pack/split
    def pack(self, parts: Sequence[np.ndarray]) -> np.ndarray:
        """The decision vector of each scenario's own vector (shared entries: the nominal's)."""
        x = np.zeros(self.nw)
        for k in reversed(range(self.K)):
            x[self.maps[k]] = np.asarray(parts[k], float).ravel()
        return x

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """Each scenario's own decision vector in ``x``."""
        x = np.asarray(x, float).ravel()
        return [x[m] for m in self.maps]

    def split_rows(self, lam_g: np.ndarray) -> list[np.ndarray]:
        """Each scenario's row multipliers, one per row of its own NLP, from multipliers over :attr:`ng`
        rows: zero at the rows left out (:attr:`kept_rows`), whose multiplier the nominal's copy carries."""
        lam_g = np.asarray(lam_g, float).ravel()
        out = []
        for k, (tr, rows) in enumerate(zip(self.transcriptions, self.kept_rows, strict=True)):
            own = np.zeros(tr.ng)
            own[rows] = lam_g[int(self.row_offsets[k]):int(self.row_offsets[k + 1])]
            out.append(own)
        return out

    def scenario_objectives(self, x: np.ndarray) -> np.ndarray:
        """``(K,)`` each scenario's objective at ``x``."""
        return np.asarray(self.objectives(np.asarray(x, float))).ravel()


def _row_columns(tr: Transcription) -> sparse.csr_matrix:
    """``(ng, nw)`` the sparsity of the Jacobian of ``tr``'s rows (which entries each row depends on)."""
    sp = ca.jacobian_sparsity(tr.nlp["g"], tr.nlp["x"])
    rows, cols = sp.get_triplet()
    return sparse.csr_matrix((np.ones(len(rows), bool), (rows, cols)), shape=(tr.ng, tr.nw))
