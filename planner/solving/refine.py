"""Adaptive mesh refinement of the collocation: ph refinement after Patterson-Hager-Rao.

The relative error of each interval is estimated from the collocation's dynamics residual
*between* its collocation points (where it is not forced to zero): at ``s`` in the interval's
unit time, with the state polynomial ``x(s)``, the control polynomial ``u(s)`` and the tensions
``T(s) = A^-1 b`` of those (the check-point function of the transcription), the residual of
the point function,

    e(s) = x'(s) - h c f(x(s), u(s), T(s)) / x_ref,

is the error of the state per unit of ``s`` in the state scales ``x_ref`` (the scaling of
:mod:`planner.transcription.scaling`), so its largest component over the samples is the
interval's relative error ``e_i`` (Patterson, Hager & Rao, *A ph mesh refinement method for
optimal control*, OCAM 36 (2015), eq. 17 uses the same residual at non-collocation points).

Each pass either raises the degree or splits intervals (:func:`next_mesh`). As in that paper,
an interval above the tolerance ``tol`` would need ``P_i = ceil(log(e_i / tol) / log(d))``
more collocation points (the error taken to fall by a factor ``d`` per added point; the
measured fall is larger, 25-30 per degree on bench-planar-deploy, so the estimate is
conservative). The transcription has one degree for the whole mesh, so the decision is made
for the mesh, between two candidates. The p candidate raises the degree by one (re-estimated
at the next pass, since a mesh-wide degree costs in every interval) and splits only the
intervals above ``tol`` that could not reach it within ``max_degree`` (``d + P_i >
max_degree``); the h candidate splits every interval above ``tol``. The p candidate is taken
when at least half of the intervals above ``tol`` could reach it by degree (errors of a smooth
solution) and its :func:`mesh_cost` is not larger. An interval is split into
``q = ceil((e_i / tol)^(1 / (d + 1)))`` equal parts (at least 2, at most :data:`MAX_SPLIT`),
the local error of degree-``d`` collocation falling as ``h^(d+1)`` (local features: bounds
that switch on, fast transients). ``max_degree`` at the starting degree gives pure
h-refinement. Each new mesh is warm-started from the last solution through its polynomials
(or from the simulated guess when that reaches a better optimum, see :data:`OBJECTIVE_JUMP`);
the transcription takes non-uniform breaks and any degree.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from planner.problem.spec import Problem
from planner.solving.solution import Solution
from planner.timing import merged
from planner.transcription import radau as co
from planner.transcription.nlp import Transcription

DEFAULT_TOL = 1e-6
"""Default relative error tolerance of an interval."""

MAX_SPLIT = 4
"""Largest number of parts one interval is split into in one pass."""

OBJECTIVE_JUMP = 1e-3
"""Relative rise of the objective from one pass to the next beyond which the warm-started pass
is repeated from the simulated guess (the better optimum is kept). A refinement changes the
optimum's objective by far less (bench-planar-deploy: 4e-5 relative from 40 to 165 intervals),
but the warm start of a split mesh can fall into another local optimum: the benchmark moved from
its best optimum 0.04573 to the other one, 0.05287, at 110 intervals."""

WARM_MAX_ITER = 250
"""Iteration cap of a warm-started pass before it falls back to the simulated guess. Warm passes
that converge need at most ~100 iterations (robustness suite, deploy-min-time refined to 60
intervals), but one that goes astray runs to the problem's limit: reshape refined from 29 to 31
intervals took 7 iterations or 1000, depending on round-off differences of 1e-9 in its start."""

MAX_DEGREE = 8
"""Default highest degree the refinement raises the mesh to. The KKT blocks grow with the
degree (bench-planar-deploy at 40 intervals: 0.70 s at degree 3, 1.42 s at 5, 3.14 s at 6,
against 2.77 s for 145 intervals of degree 3)."""

SAMPLES = 8
"""Residual samples per interval (midpoints of 8 equal parts, away from the collocation points)."""


def interval_errors(tr: Transcription, sol: Solution, samples: int = SAMPLES) -> np.ndarray:
    """``(N,)`` relative error estimates of the intervals of ``sol`` (see the module docstring).

    ``tr`` is a transcription of the same problem on the same mesh (it provides the point
    functions, scales and reference orbit; its check points do not matter).
    """
    lay = tr.layout
    d = sol.degree
    s = (np.arange(samples) + 0.5) / samples
    X, U = sol.X / lay.x_scale, sol.U / lay.u_scale
    xs = np.einsum("km,imn->ikn", co.state_interpolation_matrix(d, s), X)
    dxs = np.einsum("km,imn->ikn", co.lagrange_basis_derivative(co.state_nodes(d), s), X)
    us = np.einsum("km,imn->ikn", co.control_interpolation_matrix(d, s), U)
    br = sol.breaks_hill / tr.scales.t_ref_hill  # breaks in tau
    t = (sol.breaks_hill[:-1, None] + np.diff(sol.breaks_hill)[:, None] * s[None, :]).ravel()
    rr = tr.reference_states(t)[:, 0:3].T
    n = t.size
    flat = (xs.reshape(n, -1).T, us.reshape(n, -1).T)
    zs = tr.model.check.map(n)(*flat, rr, t[None, :])
    hh = np.repeat(np.diff(br), samples)[None, :]
    dyn = tr.model.point.map(n)(flat[0], dxs.reshape(n, -1).T, flat[1], zs, hh, t[None, :], rr)[0]
    return np.abs(np.asarray(dyn)).reshape(-1, sol.intervals, samples).max(axis=(0, 2))


def refined_breaks(breaks: np.ndarray, errors: np.ndarray, tol: float, degree: int,
                   split: np.ndarray | None = None) -> np.ndarray:
    """New breaks (fractions of the horizon): intervals above ``tol`` (only those where ``split``
    is true, when given) split into equal parts, their number from the error and ``degree``."""
    out = [breaks[:1]]
    for i, e in enumerate(errors):
        q = 1
        if e > tol and (split is None or split[i]):
            q = min(max(math.ceil((e / tol) ** (1.0 / (degree + 1))), 2), MAX_SPLIT)
        out.append(np.linspace(breaks[i], breaks[i + 1], q + 1)[1:])
    return np.concatenate(out)


def degree_increments(errors: np.ndarray, tol: float, degree: int) -> np.ndarray:
    """``P_i = ceil(log(e_i / tol) / log(d))`` per interval (0 at or below ``tol``): the
    collocation points interval ``i`` would need added (see the module docstring)."""
    ratio = np.maximum(np.asarray(errors, float) / tol, 1.0)
    return np.ceil(np.log(ratio) / math.log(max(degree, 2))).astype(int)


def mesh_cost(breaks: np.ndarray, degree: int) -> float:
    """Relative solve cost of a mesh: intervals times the degree squared (see :data:`MAX_DEGREE`:
    the KKT blocks of an interval are dense, so a collocation point costs about ``d^2``)."""
    return float((breaks.size - 1) * degree ** 2)


def next_mesh(breaks: np.ndarray, errors: np.ndarray, tol: float, degree: int,
              max_degree: int) -> tuple[np.ndarray, int]:
    """The next pass's breaks and degree from this pass's interval errors (module docstring)."""
    above = errors > tol
    h_mesh = refined_breaks(breaks, errors, tol, degree)
    if degree >= max_degree:
        return h_mesh, degree
    p_able = above & (degree + degree_increments(errors, tol, degree) <= max_degree)
    p_mesh = refined_breaks(breaks, errors, tol, degree + 1, split=above & ~p_able)
    smooth = 2 * int(p_able.sum()) >= int(above.sum())
    if smooth and mesh_cost(p_mesh, degree + 1) <= mesh_cost(h_mesh, degree):
        return p_mesh, degree + 1
    return h_mesh, degree


def solve_adaptive(problem: Problem, *, tol: float = DEFAULT_TOL, max_passes: int = 6,
                   max_intervals: int = 2000, intervals: int | None = None, degree: int | None = None,
                   max_degree: int = MAX_DEGREE, **kwargs: Any) -> Solution:
    """Solve on successively refined meshes until every interval error is at most ``tol``.

    Starts from the problem's mesh (or ``intervals`` and ``degree``); each pass raises the
    degree up to ``max_degree`` or splits intervals (:func:`next_mesh`; ``max_degree`` at or
    below the starting degree: splits only). Stops when the tolerance is met, after
    ``max_passes`` solves, when the next mesh would exceed ``max_intervals`` or when a solve is
    not optimal. Returns the last solution with ``mesh_history``: one entry per pass with
    ``intervals``, ``degree``, ``max_error``, ``objective``, ``iterations``, ``solve_time_s``,
    ``status`` and ``start`` (where the pass started: see :data:`OBJECTIVE_JUMP`). Other
    keyword arguments go to :func:`planner.solving.solve.solve`.
    """
    from planner.solving.solve import solve

    deg = int(degree or problem.mesh.degree)
    breaks = np.linspace(0.0, 1.0, int(intervals or problem.mesh.intervals) + 1)
    history: list[dict[str, object]] = []
    sol: Solution | None = None
    spent: dict[str, float] = {}
    for _ in range(max_passes):
        if sol is None:
            sol, start = solve(problem, degree=deg, breaks=breaks, **kwargs), "simulated guess"
        else:
            sol, start = solve_from_previous(problem, sol, breaks, degree=deg, **kwargs)
        spent = merged(spent, sol.timings)
        tr = mesh_transcription(problem, sol)
        errors = interval_errors(tr, sol) if sol.ok else np.full(breaks.size - 1, np.inf)
        history.append({"intervals": int(breaks.size - 1), "degree": deg, "max_error": float(errors.max()),
                        "objective": sol.objective, "iterations": sol.iterations,
                        "solve_time_s": sol.solve_time_s, "status": sol.status, "start": start})
        if not sol.ok or errors.max() <= tol:
            break
        new, new_deg = next_mesh(breaks, errors, tol, deg, max(max_degree, deg))
        if new.size - 1 > max_intervals:
            break
        breaks, deg = new, new_deg
    assert sol is not None
    return dataclasses.replace(sol, mesh_history=history, timings=spent)


def solve_from_previous(problem: Problem, prev: Solution, breaks: np.ndarray,
                        **kwargs: Any) -> tuple[Solution, str]:
    """Solve on the new mesh ``breaks`` warm-started from ``prev``; and where the warm start fails
    or lands in a worse optimum (:data:`OBJECTIVE_JUMP`), also from the simulated guess, keeping
    the better. Returns the solution and where it started. Keyword arguments go to ``solve``."""
    from planner.solving.solve import solve

    opts: dict[str, Any] = dict(kwargs.pop("options", None) or {})
    key = f"{kwargs.get('backend') or problem.solver.backend}.max_iter"
    limit = min(int(opts.get(key, opts.get("max_iter", WARM_MAX_ITER))), WARM_MAX_ITER)
    warm = {k: v for k, v in opts.items() if k != "max_iter"}
    sol = solve(problem, breaks=breaks, warm_start=prev, options={**warm, key: limit}, **kwargs)
    kwargs["options"] = opts
    if sol.ok and sol.objective <= prev.objective * (1 + OBJECTIVE_JUMP):
        return sol, "previous mesh"
    cold = solve(problem, breaks=breaks, **kwargs)
    both = merged(sol.timings, cold.timings)
    if cold.ok and (not sol.ok or cold.objective < sol.objective):
        return dataclasses.replace(cold, timings=both), "simulated guess (warm start reached a worse optimum)"
    return dataclasses.replace(sol, timings=both), "previous mesh"


def mesh_transcription(problem: Problem, sol: Solution) -> Transcription:
    """The transcription of ``sol``'s mesh (without building a solver)."""
    from planner.problem.initial import initial_state
    from planner.problem.reference import reference_orbit

    reference = reference_orbit(problem.orbit, problem.units)
    return Transcription(problem, initial_state(problem, reference), reference, degree=sol.degree,
                         breaks=sol.breaks_hill / sol.breaks_hill[-1], check_points=0, tension_margin=False)
