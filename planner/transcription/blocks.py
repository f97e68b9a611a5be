"""The constraint Jacobian and the Lagrangian Hessian assembled from per-interval derivatives.

CasADi's default derivatives of the flat NLP differentiate the whole expression graph at once
(star colouring of a Hessian with ~10^5 nonzeros): that is most of the build time (5.4 s of
the Hessian and 2.6 s of the Jacobian at 40 intervals, growing linearly to ~100 s at 1000).
Every interval of a mesh has the same rows up to its data, so they are differentiated once:
for each distinct interval layout (its check points) the rows of
:meth:`Transcription.interval_rows` become a template ``(v, p) -> (g, J)``
(:meth:`Transcription.interval_template`) of the interval's
local variables ``v`` (its start state, its own variables, and the final time when free) and
its data ``p`` (length, node times, reference CM positions, check-point times); its Jacobian
and the Hessian of ``lam_f J + lam^T g`` are mapped over the intervals of that layout and
scattered into the global sparsity (entries of a variable shared by two intervals, the
interval boundary state and the final time, are summed). The terminal rows
(:meth:`Transcription.terminal_rows`) are differentiated as one function of the variables they
read. The solver's objective and rows are the templates' outputs mapped the same way
(:meth:`BlockDerivatives.oracle`), so no flat graph of the whole mesh is built for a solve.

The templates are the same symbolic functions the flat NLP is built from, so the assembled
derivatives equal CasADi's of the flat graph to round-off (tests/transcription/test_blocks.py);
:func:`block_derivatives` returns ``None`` for the transcription variants it does not cover
(explicit interval starts, the mapped MX graph), which keep CasADi's default derivatives.

Differentiating a template (its Jacobian, its Hessian, their functions) is most of what the
templates cost, and it depends on the template alone: a :class:`DerivativeCache` keeps the
derivative functions by the content of the template (:func:`template_digest`, its graph on
fresh symbols), so that the passes of one solve (the repairs on a doubled mesh, the retry on
the same one) and the runs of a sweep that share a layout differentiate each template once.
Equal digests are equal functions, so a cached derivative is the one a new build would make.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from planner.lazy import lazy_function
from planner.transcription.nlp import Transcription

if TYPE_CHECKING:  # code generation is asked for by a few solves: imported at its first use
    from planner.transcription.codegen import compiled
else:
    compiled = lazy_function("planner.transcription.codegen", "compiled")

MAX_EVAL_THREADS = 4
"""Most threads that evaluate the mapped interval derivatives (:func:`eval_threads`)."""


def eval_threads() -> int:
    """Threads for the mapped interval derivatives: ``$TETHERPLAN_EVAL_THREADS``, else the cores
    this process may use, at most :data:`MAX_EVAL_THREADS`.

    The evaluations run between IPOPT's (single-threaded) factorizations, so on the 2-core machine
    two threads use the idle core for CasADi's virtual machine: bench-planar-deploy at 40 intervals
    0.291 s against 0.357 s, at 320 2.61 s against 3.29 s (median of 5 each). Compiled functions
    are fast enough that the threads cost more than they save (results/benchmarks.md, same
    table: halo-hold 0.358 s against 0.302 s, bench-planar-deploy at 160 intervals 0.86 s
    against 0.76 s), so :func:`block_derivatives` maps those serially.
    """
    env = os.environ.get("TETHERPLAN_EVAL_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            return 1
    return max(1, min(len(os.sched_getaffinity(0)), MAX_EVAL_THREADS))


def _mapped(f: ca.Function, n: int, threads: int) -> ca.Function:
    """``f`` mapped over ``n`` columns, on ``threads`` threads when more than one."""
    return f.map(n, "thread", min(threads, n)) if threads > 1 and n > 1 else f.map(n)


def template_digest(fn: ca.Function, *salt: object) -> str:
    """SHA-256 of ``fn``'s graph, independent of its name and of its symbols' names; ``salt``
    (what else the derivatives depend on, e.g. the compilation) is hashed with it.

    ``fn`` is called on fresh symbols of its input shapes and the resulting function serialised:
    two templates with the same operations on the same constants give the same digest.
    """
    args = [ca.SX.sym(f"i{k}", fn.sparsity_in(k)) for k in range(fn.n_in())]
    canonical = ca.Function("template", args, fn.call(args))
    digest = hashlib.sha256(canonical.serialize().encode())
    digest.update(repr(salt).encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class TemplateDerivatives:
    """The derivative functions of one template, with the triplets of their sparsities."""

    jac: ca.Function
    """``(v, p) -> (g, nonzeros of dg/dv)`` (the tail: ``v -> ...``)."""
    hess: ca.Function
    """``(v, p, lam_f, lam) -> nonzeros of triu(d2(lam_f J + lam^T g)/dv2)`` (the tail: ``(v, lam)``)."""
    jac_triplet: tuple[np.ndarray, np.ndarray]
    hess_triplet: tuple[np.ndarray, np.ndarray]
    rows: ca.Function
    """``(v, p) -> g`` (the tail: ``v -> g``)."""
    cost: ca.Function
    """``(v, p) -> J``, the interval's quadrature cost (the tail: none, an empty function)."""


class DerivativeCache:
    """Derivative functions of interval (and terminal-row) templates by :func:`template_digest`.

    Belongs to its caller (a command, a sweep worker): pass the same cache to every build that may
    share templates. At most ``max_entries`` templates are kept, the least recently used dropped.
    ``hits`` and ``misses`` count the lookups.
    """

    def __init__(self, max_entries: int = 16) -> None:
        self.max_entries = int(max_entries)
        self._entries: OrderedDict[str, TemplateDerivatives] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key: str, build: Callable[[], TemplateDerivatives]) -> TemplateDerivatives:
        """The entry of ``key``, made by ``build()`` when it is missing."""
        if key in self._entries:
            self.hits += 1
            self._entries.move_to_end(key)
            return self._entries[key]
        self.misses += 1
        entry = build()
        self._entries[key] = entry
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
        return entry


def _triplet(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=int), np.asarray(c, dtype=int)


def _interval_derivatives(rows: ca.Function, nv: int, n_p: int, ng: int,
                          codegen: bool) -> TemplateDerivatives:
    """Jacobian and Lagrangian Hessian functions of an interval template ``rows``."""
    vs, ps = ca.SX.sym("v", nv), ca.SX.sym("p", n_p)
    lg, lf = ca.SX.sym("lam", ng), ca.SX.sym("lam_f")
    g, J = rows(vs, ps)
    jac = ca.jacobian(g, vs)
    hess = ca.triu(ca.hessian(lf * J + ca.dot(lg, g), vs)[0])
    fj = ca.Function("jac_block", [vs, ps], [g, _nonzeros(jac)])
    fh = ca.Function("hess_block", [vs, ps, lf, lg], [_nonzeros(hess)])
    if codegen:
        fj, fh = compiled([fj, fh])
    # The rows and the cost stay in CasADi's virtual machine, where the solver takes the gradient
    # of the objective (and the progress line grad f + J^T lam) by its reverse mode.
    fg = ca.Function("rows_block", [vs, ps], [g])
    fc = ca.Function("cost_block", [vs, ps], [J])
    return TemplateDerivatives(fj, fh, _triplet(jac.sparsity()), _triplet(hess.sparsity()), fg, fc)


def _tail_derivatives(tail: ca.Function) -> TemplateDerivatives:
    """Jacobian and Hessian functions of the terminal rows ``tail: v -> g``."""
    wt = ca.SX.sym("v", tail.sparsity_in(0))
    g_tail = tail(wt)
    lt = ca.SX.sym("lam", g_tail.numel())
    jac = ca.jacobian(g_tail, wt)
    hess = ca.triu(ca.hessian(ca.dot(lt, g_tail), wt)[0])
    # Not compiled: the terminal rows (taut after stop: every in-plane angle, azimuth and
    # orbit sample) are one large function evaluated once per iteration; deploy's Hessian of
    # them is 86 MB of C, which -O1 takes minutes to compile.
    ftj = ca.Function("tail_jac_block", [wt], [g_tail, _nonzeros(jac)])
    fth = ca.Function("tail_hess_block", [wt, lt], [_nonzeros(hess)])
    ftg = ca.Function("tail_rows_block", [wt], [g_tail])
    ftc = ca.Function("tail_cost_block", [wt], [ca.SX(1, 1)])
    return TemplateDerivatives(ftj, fth, _triplet(jac.sparsity()), _triplet(hess.sparsity()), ftg, ftc)


@dataclass
class Kind:
    """The intervals sharing one check-point layout, with their template and index maps."""

    c: int | None
    """A row of :attr:`Transcription.checked` with this layout (``None``: no check points)."""
    ng: int = 0
    """Rows per interval."""
    intervals: list[int] = field(default_factory=list)
    V: np.ndarray | None = None
    """``(n, nv)`` global variable index of each local variable, per interval."""
    R: np.ndarray | None = None
    """``(n, ng)`` global row of each local row, per interval."""
    P: np.ndarray | None = None
    """``(np, n)`` data columns, per interval."""
    rows: ca.Function | None = None
    """Template ``(v, p) -> (g, J)``."""


def _interval_data(tr: Transcription, i: int, nodes: np.ndarray, checks: list[np.ndarray]) -> np.ndarray:
    """``[h, node fractions 1..d, reference CM at nodes 1..d, at the check points, check fractions]``
    of interval ``i``.

    The reference CM positions are those the flat graph holds: sampled at the node times for a
    fixed final time; for a free one without a tracked CM the constant the transcription's
    ``_r_ref`` returns for a symbolic time; with a tracked CM the template evaluates the
    reference series at the symbolic times itself (:meth:`Transcription.interval_template`), and
    the columns are zeros. ``nodes`` and ``checks`` are :meth:`Transcription.node_fractions` and
    :meth:`Transcription.check_fractions`.
    """
    c = tr.check_row.get(i)
    frac = [nodes[i, 1:], np.zeros(0) if c is None else checks[c]]
    if tr.free_time and tr.layout.cm_states:
        ref = [np.zeros(3 * f.size) for f in frac]
    elif tr.free_time:
        ref = [np.tile(np.asarray(tr._r_ref(ca.SX(0.0))).ravel(), f.size) for f in frac]
    else:
        ref = [np.asarray(tr._r_ref(f * tr.tau_nominal * tr.scales.t_ref_hill)).ravel() for f in frac]
    return np.concatenate([[tr.breaks[i + 1] - tr.breaks[i]], frac[0], *ref, frac[1]])


def _kinds(tr: Transcription) -> tuple[list[Kind], int]:
    """Intervals grouped by check-point layout, with their templates; and the first terminal row."""
    by_key: dict[tuple, Kind] = {}
    starts: dict[tuple, list[int]] = {}
    row = 0
    for i in range(tr.N):
        key = tr.layout_key(i)
        if key not in by_key:
            rows, pattern = tr.templates[key]
            by_key[key] = Kind(tr.check_row.get(i), ng=pattern.lbg.size, rows=rows)
        by_key[key].intervals.append(i)
        starts.setdefault(key, []).append(row)
        row += by_key[key].ng
    nodes, checks = tr.node_fractions(), tr.check_fractions()
    for key, k in by_key.items():
        k.V = np.stack([tr.local_variables(i) for i in k.intervals])
        k.P = np.stack([_interval_data(tr, i, nodes, checks) for i in k.intervals], axis=1)
        k.R = np.asarray(starts[key])[:, None] + np.arange(k.ng)[None, :]
    return list(by_key.values()), row


@dataclass
class BlockDerivatives:
    """``jac_g`` and ``hess_lag`` functions in CasADi's ``nlpsol`` signatures, and the interval kinds."""

    jac_g: ca.Function
    hess_lag: ca.Function
    kinds: list[Kind]
    objective: ca.Function
    """``x -> f``: the interval templates' quadrature costs mapped and summed, and the final-time term."""
    constraints: ca.Function
    """``x -> g``: the interval templates' rows mapped, and the terminal rows, in the order of ``lbg``."""

    def oracle(self) -> dict[str, ca.MX]:
        """The NLP ``{x, f, g}`` as calls of :attr:`objective` and :attr:`constraints`: the values
        of the flat graph (:attr:`Transcription.nlp`) without building it."""
        x = ca.MX.sym("x", self.objective.size1_in(0))
        return {"x": x, "f": self.objective(x), "g": self.constraints(x)}

    def options(self) -> dict[str, ca.Function]:
        """The ``nlpsol`` options that hand the assembled derivatives to the solver."""
        return {"jac_g": self.jac_g, "hess_lag": self.hess_lag}


def block_derivatives(tr: Transcription, codegen: bool = False, threads: int | None = None,
                      cache: DerivativeCache | None = None) -> BlockDerivatives | None:
    """The assembled derivatives of ``tr``'s NLP, or ``None`` where the flat graph is not pure SX
    built from :meth:`Transcription.interval_rows` (see the module docstring).

    ``codegen`` compiles the per-interval derivative functions to C
    (:func:`planner.transcription.codegen.compiled`) and maps the compiled ones (the terminal rows'
    derivatives stay in CasADi's virtual machine). ``threads`` evaluate the mapped functions
    (default: :func:`eval_threads` for CasADi's virtual machine, one for compiled functions).
    ``cache`` supplies and keeps the templates' derivative functions (:class:`DerivativeCache`;
    default: a new one, nothing shared with other builds).
    """
    cache = DerivativeCache() if cache is None else cache
    threads = (1 if codegen else eval_threads()) if threads is None else max(1, int(threads))
    if tr.explicit_starts or tr.mx_graph:
        return None
    kinds, tail_row = _kinds(tr)
    for k in kinds:  # the templates' rows are the flat graph's, interval by interval
        assert k.R is not None
        if any(tr.g_node[r][0] != i for i, r in zip(k.intervals, k.R[:, -1], strict=True)):
            raise RuntimeError("interval templates out of step with the transcription's rows")
    x = ca.MX.sym("x", tr.nw)
    p = ca.MX.sym("p", 0, 1)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", tr.ng)
    g_parts: list[ca.MX] = []
    row_parts: list[ca.MX] = []
    cost = tr.final_time_cost(x)
    j_parts: list[ca.MX] = []
    h_parts: list[ca.MX] = []
    g_rows: list[np.ndarray] = []
    j_rows: list[np.ndarray] = []
    j_cols: list[np.ndarray] = []
    h_rows: list[np.ndarray] = []
    h_cols: list[np.ndarray] = []
    for k in kinds:
        assert k.V is not None and k.R is not None and k.P is not None and k.rows is not None
        n, nv = k.V.shape
        d = cache.get(template_digest(k.rows, "interval", bool(codegen)),
                      functools.partial(_interval_derivatives, k.rows, nv, k.P.shape[0], k.ng, bool(codegen)))
        X = ca.reshape(x[k.V.ravel().tolist()], nv, n)
        L = ca.reshape(lam_g[k.R.ravel().tolist()], k.ng, n)
        gk, jk = _mapped(d.jac, n, threads)(X, ca.DM(k.P))
        hk = _mapped(d.hess, n, threads)(X, ca.DM(k.P), ca.repmat(lam_f, 1, n), L)
        g_parts.append(ca.vec(gk))
        row_parts.append(ca.vec(d.rows.map(n)(X, ca.DM(k.P))))
        cost = cost + ca.sum2(d.cost.map(n)(X, ca.DM(k.P)))
        g_rows.append(k.R.ravel())  # row-major (interval, row) = column-major of (ng, n)
        jr, jc = d.jac_triplet
        j_parts.append(ca.vec(jk))
        j_rows.append(k.R[:, jr].ravel())
        j_cols.append(k.V[:, jc].ravel())
        hr, hc = d.hess_triplet
        a, b = k.V[:, hr].ravel(), k.V[:, hc].ravel()
        h_parts.append(ca.vec(hk))
        h_rows.append(np.minimum(a, b))
        h_cols.append(np.maximum(a, b))
    if tail_row < tr.ng:
        w, g_tail = tr.terminal_expression()
        cols = np.unique(ca.jacobian_sparsity(g_tail, w).get_triplet()[1]).astype(int)
        tail = ca.Function("tail_rows", [w[cols.tolist()]], [g_tail])
        d = cache.get(template_digest(tail, "tail"), functools.partial(_tail_derivatives, tail))
        gt, jt = d.jac(x[cols.tolist()])
        ht = d.hess(x[cols.tolist()], lam_g[tail_row:])
        rows_t = np.arange(tail_row, tr.ng)
        g_parts.append(gt)
        row_parts.append(d.rows(x[cols.tolist()]))
        g_rows.append(rows_t)
        jr, jc = d.jac_triplet
        j_parts.append(jt)
        j_rows.append(rows_t[jr])
        j_cols.append(cols[jc])
        hr, hc = d.hess_triplet
        h_parts.append(ht)
        h_rows.append(np.minimum(cols[hr], cols[hc]))
        h_cols.append(np.maximum(cols[hr], cols[hc]))
    order = np.argsort(np.concatenate(g_rows), kind="stable").tolist()
    g_glob = ca.vertcat(*g_parts)[order]
    jac_glob = _scatter(ca.vertcat(*j_parts), np.concatenate(j_rows), np.concatenate(j_cols), tr.ng, tr.nw)
    hess_glob = _scatter(ca.vertcat(*h_parts), np.concatenate(h_rows), np.concatenate(h_cols), tr.nw, tr.nw)
    jac_g = ca.Function("nlp_jac_g", [x, p], [g_glob, jac_glob], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess_glob],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    objective = ca.Function("nlp_objective", [x], [cost], ["x"], ["f"])
    constraints = ca.Function("nlp_constraints", [x], [ca.vertcat(*row_parts)[order]], ["x"], ["g"])
    return BlockDerivatives(jac_g, hess_lag, kinds, objective, constraints)


def _nonzeros(m: ca.SX) -> ca.SX:
    """The structural nonzeros of ``m`` as a column (column-major, the order of its triplets)."""
    return ca.vertcat(*m.nonzeros()) if m.nnz() else ca.SX(0, 1)


def _scatter(values: ca.MX, rows: np.ndarray, cols: np.ndarray, nrow: int, ncol: int) -> ca.MX:
    """The sparse matrix with entries ``values`` at ``(rows, cols)``, duplicates summed."""
    sp, nz = ca.Sparsity.triplet(nrow, ncol, rows.astype(int).tolist(), cols.astype(int).tolist(), True)
    nz = np.asarray(nz, dtype=int)
    if nz.size == sp.nnz():  # every entry its own nonzero (each nonzero holds at least one)
        inverse = np.empty(nz.size, dtype=int)
        inverse[nz] = np.arange(nz.size)
        return ca.MX(sp, values[inverse.tolist()])
    S = ca.DM(ca.Sparsity.triplet(sp.nnz(), nz.size, nz.tolist(), list(range(nz.size))), 1.0)
    return ca.MX(sp, ca.mtimes(S, values))
