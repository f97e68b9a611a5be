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

from planner.problem.files import list_problems, load_problem
from planner.problem.spec import Problem
from planner.solving.verified_solve import Checked

COARSE = {
    "bench-planar-deploy": 40,
    "deploy": 50,
    "retrieve": 35,
    "deploy-min-time": 20,
    "reshape": 20,
    "halo-hold": 30,
    "deploy-fast-spin": 45,
    "deploy-robust-spin": 40,
}
"""Coarse meshes (intervals, Radau degree 3). Spin phase dominates the node error, which falls as
h^5. deploy (5 revolutions), retrieve and deploy-fast-spin (which spins fastest while it is short,
W L^2 conserved) start from their own meshes, on which the first solve meets the 0.1 % state claim:
scaled error 0.47 at 50 intervals for deploy (0.79 at 45, 2.8 at 35), 0.78 at 35 for retrieve
(1.7 at 30) and 0.62 at 45 for deploy-fast-spin (1.1 at 40). halo-hold (one 179-day halo period at
10 n: scaled error 1.67 at 20 intervals, 0.04 at 40, against a 1 % claim) starts at 30, reshape
and deploy-min-time at 20. bench-planar-deploy starts from its own 40 intervals: at 20 the replay
dips to 0.86 of the floor near the end; check points at 40 intervals give 0.9955 on the plain
floor, and 1.0007 with the tension margin (planner.transcription.margins), verified without a
repair. deploy-robust-spin keeps its 40."""

OWN_MESH = ("bench-planar-deploy", "deploy", "deploy-fast-spin", "deploy-robust-spin", "reshape", "retrieve")
"""The named problems whose coarse mesh is their own ``[mesh] intervals``: ``tetherplan solve NAME``
verifies them on its first pass, without a repair."""

KKT_TOL = 1e-6


def test_every_named_problem_has_a_coarse_mesh() -> None:
    assert {name for name, _ in list_problems()} == set(COARSE)


def test_own_mesh_problems_start_from_their_own_mesh() -> None:
    own = {name for name in COARSE if load_problem(name).mesh.intervals == COARSE[name]}
    assert own == set(OWN_MESH)


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.xdist_group(f"solve-{name}"))
                                  for name in OWN_MESH])
def test_named_problem_is_verified_on_its_own_mesh_without_a_repair(
        name: str, verified_solve: Callable[[str, int], tuple[Problem, Checked]]) -> None:
    # The shared solve of test_named_problem_solves_to_a_verified_optimum: one pass, no re-solve.
    _, checked = verified_solve(name, COARSE[name])
    assert checked.verified, f"{name}: {checked.note}"
    assert checked.solution.mesh_history is None, f"{name}: {checked.solution.mesh_history}"
    assert checked.timings["repair_passes"] == 0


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
