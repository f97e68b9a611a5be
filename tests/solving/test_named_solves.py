"""Every named maneuver solves from a coarse mesh to a verified optimum, the
way ``tetherplan solve`` does (planner.solving.verified_solve: repairs included).

Verified means: IPOPT status optimal, the independent KKT residuals <= 1e-6 (scaled NLP), and
the simulator replay of the collocated controls agreeing with the collocation (scaled state
error <= 1 at rtol = atol / x_ref = 1e-3, see planner.solving.verify.STATE_RTOL), its
fine-grid minimum tension at least 99.9 % of the floor, no slack and, where set, the ceiling
kept within 0.1 %.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from planner.problem.files import list_problems
from planner.problem.spec import Problem
from planner.solving.verified_solve import Checked

COARSE = {
    "bench-planar-deploy": 40,
    "deploy": 30,
    "retrieve": 30,
    "deploy-min-time": 20,
    "reshape": 20,
    "halo-hold": 30,
    "deploy-fast-spin": 40,
    "deploy-robust-spin": 40,
}
"""Coarse meshes (intervals, Radau degree 3). Spin phase dominates the node error, which falls as
h^5: deploy (5 revolutions), retrieve and halo-hold (one 179-day halo period at 10 n: scaled error
1.67 at 20 intervals, 0.04 at 40, against a 1 % claim) need 30 intervals for a 1 % claim (the
0.1 % one the repair loop's doubling reaches), reshape and deploy-min-time pass at 20.
bench-planar-deploy starts from its own 40 intervals: at 20 the replay dips to 0.86 of the
floor near the end; check points at 40 intervals give 0.9955 on the plain floor, and 1.0007
with the tension margin (planner.transcription.margins), verified without a repair.
deploy-fast-spin spins fastest while it is short (W L^2 conserved) and keeps its default 40
(scaled error 0.11 against a 1 % claim, 1.1 against 0.1 %: refined to 80); deploy-robust-spin keeps
its 40 too."""

KKT_TOL = 1e-6


def test_every_named_problem_has_a_coarse_mesh() -> None:
    assert {name for name, _ in list_problems()} == set(COARSE)


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.xdist_group(f"solve-{name}"))
                                  for name in sorted(COARSE)])
def test_named_problem_solves_to_a_verified_optimum(
        name: str, verified_solve: Callable[[str, int], tuple[Problem, Checked]]) -> None:
    # The solve (tests/conftest.py, IPOPT capped at 200 iterations) is shared with the other tests of
    # the same problem and mesh; its KKT report and replay are the ones the verified solve made of its
    # last pass (planner.solving.verified_solve.check: solution_kkt and verify of that solution).
    problem, checked = verified_solve(name, COARSE[name])
    sol = checked.solution
    assert sol.status == "optimal", f"{name}: {sol.status} ({sol.solver_status}): {sol.message}"
    kkt = checked.kkt
    assert kkt is not None and kkt.passes(KKT_TOL), f"{name}: {kkt}"
    check = checked.verification
    assert check is not None, f"{name}: {checked.note}"
    figures = check.as_dict()
    assert check.checks["state_agreement"], f"{name}: scaled state error {check.agreement.scaled_error:.3g}"
    assert check.checks["no_slack"], f"{name}: slack at {check.first_slack_time_s} s"
    assert check.checks["tension_floor"], (
        f"{name}: replay minimum tension {check.tension_min.tension_N:.4g} N on tether "
        f"{check.tension_min.tether} at {check.tension_min.time_s:.6g} s, "
        f"floor {check.tension_floor_N:.4g} N")
    assert check.checks.get("tension_ceiling", True), f"{name}: max tension {figures['tension_max_N']:.4g} N"
    assert check.passed
