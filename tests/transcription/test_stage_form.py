"""The stage form of the transcription (fatrop's layout) and the fatrop backend."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.errors import InputError
from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.solving.kkt import KKTReport
from planner.solving.solve import solve
from planner.transcription.nlp import Transcription
from planner.transcription.stage_form import stage_form


def _transcription(name: str, intervals: int, **kw: object) -> Transcription:
    p = load_problem(name)
    ref = reference_orbit(p.orbit, p.units)
    return Transcription(p, initial_state(p, ref), ref, intervals=intervals, **kw)


@pytest.mark.parametrize("name", ["bench-planar-deploy", "deploy", "deploy-min-time"])
def test_rows_touch_only_their_stage(name: str) -> None:
    """Every row depends on its own stage's x_k, u_k only, gap rows also on x_{k+1} with +I;
    the Lagrangian Hessian is block diagonal by stage (what fatrop's Riccati recursion needs).
    deploy-min-time: a free final time, carried as a copy in every stage's state."""
    tr = _transcription(name, 3, explicit_starts=True)
    assert tr.itf_copies.size == (3 if tr.free_time else 0)
    sf = stage_form(tr)
    st = sf.structure
    N, nx, nu, ng = st["N"], st["nx"], st["nu"], st["ng"]
    assert sum(nx) + sum(nu) == sf.lbx.size == tr.nw + nx[-1]
    assert sum(ng) + sum(nx[1:]) == sf.lbg.size == tr.ng + nx[-1]
    col0 = np.concatenate([[0], np.cumsum([a + b for a, b in zip(nx, nu, strict=True)])])
    x = sf.nlp["x"]
    jac = ca.Function("j", [x], [ca.jacobian(sf.nlp["g"], x)])(np.ones(x.numel())).sparse()
    jac = jac.tocsr()
    row = 0
    for k in range(N + 1):
        lo, hi = col0[k], col0[k + 1]
        if k < N:
            gap = jac[row:row + nx[k + 1]].toarray()
            nxt = gap[:, hi:hi + nx[k + 1]]
            np.testing.assert_array_equal(nxt, np.eye(nx[k + 1]))
            outside = np.delete(gap, np.r_[lo:hi + nx[k + 1]], axis=1)
            assert not outside.any(), f"stage {k}: a gap row reaches another stage"
            row += nx[k + 1]
        path = jac[row:row + ng[k]].toarray()
        assert not np.delete(path, np.r_[lo:hi], axis=1).any(), f"stage {k}: a path row reaches another stage"
        row += ng[k]
    assert row == sf.lbg.size
    lam = ca.SX.sym("lam", sf.lbg.size)
    hess = ca.hessian(sf.nlp["f"] + ca.dot(lam, sf.nlp["g"]), x)[0]
    blocks = np.zeros((x.numel(), x.numel()), bool)
    for k in range(N + 1):
        blocks[col0[k]:col0[k + 1], col0[k]:col0[k + 1]] = True
    pattern = np.array(hess.sparsity(), bool)
    assert not (pattern & ~blocks).any()


def test_maps_between_the_orderings_are_inverse() -> None:
    tr = _transcription("bench-planar-deploy", 4, explicit_starts=True)
    sf = stage_form(tr)
    rng = np.random.default_rng(5)
    w, lam_g, lam_x = rng.normal(size=tr.nw), rng.normal(size=tr.ng), rng.normal(size=tr.nw)
    ws = sf.primal(w)
    np.testing.assert_array_equal(ws[-tr.nxd:], w[tr.ix[-1, -1]])
    lg, lx = sf.multipliers(lam_g, lam_x)
    back = sf.back(ws, lg, lx)
    for a, b in zip(back, (w, lam_g, lam_x), strict=True):
        np.testing.assert_array_equal(a, b)
    # The same constraint values in both orderings (the appended gap vanishes at primal(w)).
    g = np.asarray(ca.Function("g", [tr.nlp["x"]], [tr.nlp["g"]])(w)).ravel()
    gs = np.asarray(ca.Function("g", [sf.nlp["x"]], [sf.nlp["g"]])(ws)).ravel()
    keep = sf.row_of >= 0
    np.testing.assert_array_equal(gs[keep], g[sf.row_of[keep]])
    np.testing.assert_array_equal(gs[~keep], 0.0)


def test_implicit_starts_and_a_time_limit_are_refused() -> None:
    with pytest.raises(InputError, match="explicit_starts"):
        stage_form(_transcription("bench-planar-deploy", 3))
    with pytest.raises(InputError, match="wall-clock"):
        solve(load_problem("bench-planar-deploy"), intervals=3, backend="fatrop", time_limit_s=10.0)


FATROP_MESHES = {"bench-planar-deploy": 40, "reshape": 20, "deploy-fast-spin": 40, "deploy": 30,
                 "retrieve": 30, "halo-hold": 40, "deploy-min-time": 30}
"""Every named problem at its own mesh, compared between the backends (intervals)."""


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(FATROP_MESHES))
def test_both_backends_reach_the_same_optimum(name: str) -> None:
    problem = load_problem(name)
    n = FATROP_MESHES[name]
    a = solve(problem, intervals=n, backend="ipopt")
    b = solve(problem, intervals=n, backend="fatrop")
    assert a.status == b.status == "optimal", (a.message, b.message)
    # Both stop at a scaled KKT tolerance of 1e-8; the issue asks for 1e-6 relative agreement.
    assert abs(a.objective - b.objective) <= 1e-6 * abs(a.objective)
    assert KKTReport(**b.kkt).passes(1e-6), b.kkt
    # Same point: the states agree to the solver tolerance in the NLP scales.
    # deploy-min-time: objectives equal to 7e-7 relative, its reel rates near the end of the
    # coast 1.8e-4 of their scale apart (measured; a flat direction of the time-optimal plan).
    tol = 1e-3 if problem.horizon.free_final_time else 1e-4
    np.testing.assert_allclose(b.X / a.x_scale, a.X / a.x_scale, atol=tol)


def test_a_fatrop_failure_names_fatrop() -> None:
    """An iteration limit under fatrop is a failed solve whose message names the backend that ran."""
    sol = solve(load_problem("bench-planar-deploy"), intervals=4, backend="fatrop",
                options={"fatrop.max_iter": 1})
    assert sol.status == "failed" and sol.solver_status == "Maximum_Iterations_Exceeded"
    assert "fatrop did not converge" in sol.message and "IPOPT did not" not in sol.message
