"""Independent KKT check: textbook NLPs with known solutions, and the benchmark."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import cast

import casadi as ca
import numpy as np
import pytest

from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.solving.kkt import KKTReport, kkt_check, kkt_functions, violations_by_family
from planner.solving.solution import Solution
from planner.solving.solve import ACCEPTABLE_KKT_TOL
from planner.solving.verified_solve import KKT_TOL, is_verified
from planner.solving.verify import Verification
from planner.transcription.nlp import Transcription

ROOT = Path(__file__).resolve().parents[2]


def _transcription(problem: Problem, sol: Solution) -> Transcription:
    ref = reference_orbit(problem.orbit, problem.units)
    return Transcription(problem, initial_state(problem, ref), ref, degree=sol.degree,
                         breaks=sol.breaks_hill / sol.breaks_hill[-1], check_points=sol.check_points,
                         extra_checks=sol.extra_checks, hull_checks=sol.hull_checks,
                         reduce=bool(sol.reduced_states), explicit_starts=bool(sol.explicit_starts))

# Hock & Schittkowski (1981), problem 71, as distributed with IPOPT (examples/hs071):
# min x1 x4 (x1 + x2 + x3) + x3  s.t.  x1 x2 x3 x4 >= 25,  sum x_i^2 = 40,  1 <= x_i <= 5.
HS071_X = np.array([1.00000000, 4.74299963, 3.82114998, 1.37940829])
HS071_F = 17.0140173


def _hs071() -> tuple[dict, dict]:
    x = ca.SX.sym("x", 4)
    nlp = {"x": x, "f": x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
           "g": ca.vertcat(x[0] * x[1] * x[2] * x[3], ca.sumsqr(x))}
    bounds = {"lbx": np.ones(4), "ubx": np.full(4, 5.0), "lbg": np.array([25.0, 40.0]),
              "ubg": np.array([np.inf, 40.0])}
    return nlp, bounds


def _solve(nlp: dict, bounds: dict, x0: np.ndarray) -> dict:
    solver = ca.nlpsol("s", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                            "ipopt.tol": 1e-12, "ipopt.bound_relax_factor": 0.0})
    res = solver(x0=x0, **bounds)
    return {k: np.asarray(v).ravel() for k, v in res.items()}


def test_hs071_known_solution_and_sign_convention() -> None:
    nlp, bounds = _hs071()
    res = _solve(nlp, bounds, np.array([1.0, 5.0, 5.0, 1.0]))
    # Published solution to the 8 digits given in the IPOPT distribution.
    np.testing.assert_allclose(res["x"], HS071_X, atol=1e-7)
    assert abs(res["f"][0] - HS071_F) < 1e-6
    # IPOPT's default bound relaxation is switched off in _solve, so the point is exactly feasible.
    # CasADi convention: L = f + lam_g' g + lam_x' x, lam <= 0 at an active lower bound.
    assert res["lam_x"][0] < 0.0  # x1 = 1 at its lower bound
    assert res["lam_g"][0] < 0.0  # the product constraint at its lower bound 25
    rep = kkt_check(nlp, res["x"], res["lam_g"], res["lam_x"], **bounds)
    # IPOPT converged to tol 1e-12 on an O(10) problem: residuals at round-off level.
    assert rep.passes(1e-8), rep


def test_hs071_check_detects_wrong_multipliers_and_points() -> None:
    nlp, bounds = _hs071()
    res = _solve(nlp, bounds, np.array([1.0, 5.0, 5.0, 1.0]))
    flipped = kkt_check(nlp, res["x"], res["lam_g"], -res["lam_x"], **bounds)
    assert flipped.stationarity > 1.0  # |lam_x[0]| ~ 1.09, doubled by the flip
    moved = kkt_check(nlp, res["x"] + 1e-3, res["lam_g"], res["lam_x"], **bounds)
    assert moved.primal_g > 1e-3 and moved.stationarity > 1e-4


def test_upper_bound_sign_and_wrong_sign_detection() -> None:
    # min -x s.t. x <= 2: x* = 2, lam_x = +1 (upper-active bounds take positive multipliers).
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": -x, "g": ca.SX(0, 1)}
    b = {"lbx": np.array([-np.inf]), "ubx": np.array([2.0]), "lbg": np.zeros(0), "ubg": np.zeros(0)}
    res = _solve(nlp, b, np.array([0.0]))
    assert abs(res["x"][0] - 2.0) < 1e-7 and res["lam_x"][0] > 0.99
    rep = kkt_check(nlp, res["x"], res["lam_g"], res["lam_x"], **b)
    assert rep.passes(1e-7)
    # A negative multiplier would need a finite lower bound: reported as a sign violation.
    bad = kkt_check(nlp, res["x"], res["lam_g"], -res["lam_x"], **b)
    assert bad.sign_violation > 0.99


def test_complementarity_detects_multiplier_on_inactive_bound() -> None:
    # min (x - 1)^2 s.t. 0 <= x <= 3: interior optimum, any bound multiplier is wrong.
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": (x - 1) ** 2, "g": ca.SX(0, 1)}
    b = {"lbx": np.array([0.0]), "ubx": np.array([3.0]), "lbg": np.zeros(0), "ubg": np.zeros(0)}
    rep = kkt_check(nlp, np.array([1.0]), np.zeros(0), np.array([-0.5]), **b)
    assert rep.complementarity == pytest.approx(0.5)  # |lam| * gap to the lower bound (1)


def test_violations_grouped_by_family() -> None:
    g = np.array([0.0, 2.0, -1.0])
    fams = violations_by_family(g, np.zeros(3), np.ones(3), ["a", "b", "b"], np.array([6.0]),
                                np.array([0.0]), np.array([4.0]), ["c"])
    assert [f.family for f in fams] == ["c", "b"]
    assert fams[1].violation == 1.0 and fams[1].index in (1, 2)


FIELDS = ("stationarity", "primal_g", "primal_x", "complementarity", "sign_violation")


@pytest.mark.parametrize("field", FIELDS)
def test_every_residual_counts_in_the_verdict(field: str) -> None:
    # docs/model.md section 13: the largest of the five residuals must be at most 1e-6; a report
    # that left one of them out of worst() or passes() would accept this point.
    values = dict.fromkeys(FIELDS, 0.0) | {field: 1e-3}
    rep = KKTReport(**values, max_multiplier=1.0)
    assert rep.worst() == 1e-3
    assert not rep.passes(1e-6)
    assert KKTReport(**dict.fromkeys(FIELDS, 1e-9), max_multiplier=1.0).passes(1e-6)


def test_complementarity_of_a_constraint_row() -> None:
    # min (x - 1)^2 s.t. -1 <= 2 x <= 5 (inactive at x = 1, gaps 3 and 3): a row multiplier of
    # -0.5 (lower side) gives |lam| * gap = 1.5; the stationarity residual is 2 (x - 1) + 2 lam_g = -1.
    x = ca.SX.sym("x")
    nlp = {"x": x, "f": (x - 1) ** 2, "g": 2 * x}
    b = {"lbx": np.array([-np.inf]), "ubx": np.array([np.inf]),
         "lbg": np.array([-1.0]), "ubg": np.array([5.0])}
    rep = kkt_check(nlp, np.array([1.0]), np.array([-0.5]), np.zeros(1), **b)
    assert rep.complementarity == pytest.approx(1.5)
    assert rep.stationarity == pytest.approx(1.0)
    assert not rep.passes(1e-6)
    # On the upper side (positive multiplier) the gap is ubg - g = 3.
    up = kkt_check(nlp, np.array([1.0]), np.array([0.25]), np.zeros(1), **b)
    assert up.complementarity == pytest.approx(0.75)


def test_a_verified_solve_needs_the_kkt_check_within_1e_6() -> None:
    # docs/model.md section 13 and README: verified = optimal, replay passed and KKT <= 1e-6.
    assert KKT_TOL == 1e-6 and ACCEPTABLE_KKT_TOL == 1e-6
    sol = cast("Solution", SimpleNamespace(status="optimal"))
    ver = cast("Verification", SimpleNamespace(passed=True))
    for worst, ok in ((1e-7, True), (1e-5, False), (1e-3, False)):
        rep = KKTReport(**dict.fromkeys(FIELDS, 0.0) | {"complementarity": worst}, max_multiplier=1.0)
        assert is_verified(sol, ver, rep) is ok


def test_the_benchmark_solution_and_a_planted_multiplier() -> None:
    # The committed bench-planar-deploy optimum passes the check rebuilt from its own mesh; the
    # same point with a multiplier of 1e-3 on a length bound that is not active (the lengths stay
    # inside [900, 2200] m away from the ends) fails it on complementarity.
    problem = load_problem("bench-planar-deploy")
    sol = Solution.load(ROOT / "results" / "bench-planar-deploy" / "solution.npz")
    tr = _transcription(problem, sol)
    fn = kkt_functions(tr.nlp)
    rep = kkt_check(fn, sol.x, sol.lam_g, sol.lam_x, tr.lbx, tr.ubx, tr.lbg, tr.ubg)
    assert rep.passes(1e-6), rep
    gap = np.minimum(sol.x - tr.lbx, tr.ubx - sol.x)
    k = int(np.flatnonzero(np.isfinite(gap) & (gap > 0.05))[0])
    lam_x = sol.lam_x.copy()
    lam_x[k] -= 1e-3
    bad = kkt_check(fn, sol.x, sol.lam_g, lam_x, tr.lbx, tr.ubx, tr.lbg, tr.ubg)
    assert bad.complementarity >= 1e-3 * 0.05
    assert not bad.passes(1e-6)
