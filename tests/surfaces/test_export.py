"""Exports of a solve (docs/outputs.md): profile.csv rows, summary.json, solution.npz round trip, figures."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from planner.physics.constants import DEFAULT_UNITS
from planner.problem.spec import Problem
from planner.simulation.simulator import tension_on_grid
from planner.solving.solution import Solution
from planner.solving.solve import solve
from planner.solving.verified_solve import Checked
from planner.solving.verify import Verification, kkt_report
from planner.surfaces.cli.main import main
from planner.surfaces.export import ROWS_PER_INTERVAL, write_results

INTERVALS = 40
"""bench-planar-deploy as the verified solve leaves it: verified on its own 40 intervals (the
tension margin of docs/model.md keeps its replay above the floor)."""
DEGREE = 3
Solved = tuple[Problem, Solution, Verification]

# docs/outputs.md, header names exactly (K = 3 tethers, S = 3 satellites); `node` follows `t_s`.
HEADER = (["t_s", "node"]
          + [f"{q}{k}_{u}" for k in (1, 2, 3) for q, u in (("l", "m"), ("ldot", "mps"), ("lddot", "mps2"),
                                                            ("T", "N"))]
          + [f"{q}{i}_{u}" for i in (1, 2, 3) for q, u in (("x", "m"), ("y", "m"), ("z", "m"), ("vx", "mps"),
                                                            ("vy", "mps"), ("vz", "mps"))]
          + ["cm_x_km", "cm_y_km", "cm_z_km", "cm_vx_kmps", "cm_vy_kmps", "cm_vz_kmps",
             "usk_x_mps2", "usk_y_mps2", "usk_z_mps2", "tilt_deg", "spin_radps"])


pytestmark = pytest.mark.xdist_group("solve-bench-planar-deploy")
"""The verified solve is the one tests/solving/test_named_solves.py checks (shared, tests/conftest.py)."""


@pytest.fixture(scope="module")
def solved(verified_solve: Callable[[str, int], tuple[Problem, Checked]]) -> Solved:
    problem, checked = verified_solve("bench-planar-deploy", 40)
    assert checked.verified and checked.solution.intervals == INTERVALS, checked.solution.message
    assert checked.solution.degree == DEGREE and checked.verification is not None
    return problem, checked.solution, checked.verification


@pytest.fixture(scope="module")
def out(solved: Solved, tmp_path_factory: pytest.TempPathFactory) -> Path:
    problem, sol, ver = solved
    folder = tmp_path_factory.mktemp("results") / "bench"
    write_results(folder, problem, sol, ver, kkt_report(problem, sol), wall_time_s=1.0)
    return folder


def _csv(folder: Path) -> tuple[list[str], np.ndarray]:
    lines = (folder / "profile.csv").read_text().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in line.split(",")] for line in lines[1:]])


def test_files_are_written_without_leftovers(out: Path) -> None:
    names = {p.name for p in out.iterdir()}
    assert names == {"profile.csv", "summary.json", "solution.npz", "figures"}
    figs = {p.name for p in (out / "figures").iterdir()}
    assert figs == {"reels.png", "tensions.png", "attitude.png", "cm_path.png"}
    for p in (out / "figures").iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_profile_header_and_rows(out: Path, solved: Solved) -> None:
    _, sol, _ = solved
    header, table = _csv(out)
    assert header == HEADER
    t, node = table[:, 0], table[:, 1]
    assert np.all(np.diff(t) >= 0.0)
    assert int(node.sum()) == INTERVALS * DEGREE + 1  # every collocation point and the initial point
    node_t = np.concatenate([[0.0], sol.t_s[:, 1:].ravel()])
    assert np.allclose(t[node == 1], node_t, rtol=1e-15, atol=0.0)
    breaks = sol.breaks_hill / sol.n_radps
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        inside = (t > a) & (t < b) & (node == 0)
        assert inside.sum() >= 10
        h = np.diff(t[inside])
        assert np.allclose(h, (b - a) / (ROWS_PER_INTERVAL + 1), rtol=1e-9)


def test_lddot_jumps_get_two_rows_left_limit_first(out: Path, solved: Solved
                                                   ) -> None:
    _, sol, _ = solved
    header, table = _csv(out)
    t = table[:, 0]
    col = [header.index(f"lddot{k}_mps2") for k in (1, 2, 3)]
    polys = sol.lddot_ppoly()
    n2 = sol.n_radps**2
    dup = np.flatnonzero(np.diff(t) == 0.0)
    assert dup.size == INTERVALS - 1  # the collocated lddot jumps at every interior break
    for i in dup:
        # the break itself (undo the round-off of seconds back to Hill time)
        th = sol.breaks_hill[np.argmin(np.abs(sol.breaks_hill - t[i] * sol.n_radps))]
        left = np.array([p(np.nextafter(th, -np.inf)) for p in polys]) * n2
        right = np.array([p(th) for p in polys]) * n2
        assert table[i, 1] == 1 and table[i + 1, 1] == 0
        assert table[i, col] == pytest.approx(left, rel=1e-12)
        assert table[i + 1, col] == pytest.approx(right, rel=1e-12)


def test_profile_values_are_the_replay(out: Path, solved: Solved) -> None:
    problem, sol, ver = solved
    header, table = _csv(out)
    n = sol.n_radps
    th = table[:, 0] * n
    # Rows at a break (seconds back to Hill time to round-off) are left limits unless they are the
    # second of a pair; those are evaluated one ulp before the break, as the export does.
    nearest = sol.breaks_hill[np.argmin(np.abs(th[:, None] - sol.breaks_hill[None, 1:]), axis=1) + 1]
    at_break = np.abs(th - nearest) <= 1e-12 * sol.breaks_hill[-1]
    second = np.r_[False, np.diff(table[:, 0]) == 0.0]
    t_eval = np.where(at_break & ~second, np.nextafter(nearest, -np.inf), np.where(at_break, nearest, th))
    l, ldot, _ = ver.trajectory.reel.profile(t_eval)
    assert table[:, [header.index(f"l{k}_m") for k in (1, 2, 3)]] == pytest.approx(l, rel=1e-14)
    assert table[:, [header.index(f"ldot{k}_mps") for k in (1, 2, 3)]] == pytest.approx(ldot * n, rel=1e-12,
                                                                                         abs=1e-20)
    T = tension_on_grid(ver.trajectory, t_eval)
    # Written with 17 digits, so the file holds the replay's tensions to round-off.
    assert table[:, [header.index(f"T{k}_N") for k in (1, 2, 3)]] == pytest.approx(T, rel=1e-13)
    x1 = ver.trajectory.sample(t_eval).r[:, 0, 0]
    assert table[:, header.index("x1_m")] == pytest.approx(x1, rel=1e-13, abs=1e-9)
    del problem


def test_summary_keys_and_values(out: Path, solved: Solved) -> None:
    problem, sol, ver = solved
    text = (out / "summary.json").read_text()
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    for key in ("problem", "status", "solver_status", "iterations", "objective", "masses_kg", "tethers",
                "tension_min_N", "units", "kkt", "simulation", "solve_time_s", "build_time_s", "wall_time_s",
                "mesh", "parameters", "versions", "message", "station_keeping_delta_v_mps"):
        assert key in data, key
    assert data["problem"] == "bench-planar-deploy"
    assert data["status"] == "optimal"
    assert data["iterations"] == sol.iterations
    assert data["objective"] == sol.objective
    assert data["masses_kg"] == [100.0, 100.0, 100.0]
    # 1-based, in the tether order of the CSV columns (the spec's 0-based pairs plus one).
    assert data["tethers"] == [[a + 1, b + 1] for a, b in problem.formation.tethers]
    assert data["tension_min_N"] == problem.bounds.tension_min_N
    assert data["units"] == DEFAULT_UNITS.as_dict()
    assert data["kkt"]["stationarity"] <= 1e-6
    assert data["simulation"]["scaled_state_error"] == ver.agreement.scaled_error
    assert data["simulation"]["checks"] == ver.checks
    assert data["verified"] == (ver.passed and data["kkt"]["stationarity"] <= 1e-6)
    assert data["mesh"]["intervals"] == INTERVALS and data["mesh"]["degree"] == DEGREE
    assert data["parameters"]["bounds"]["rate_max_mps"] == problem.bounds.rate_max_mps
    assert data["parameters"]["objective"]["libration"] == problem.objective.libration
    assert set(data["versions"]) >= {"tetherplan", "casadi", "numpy", "scipy"}


def test_solution_round_trip_and_warm_start(out: Path, solved: Solved) -> None:
    problem, sol, _ = solved
    back = Solution.load(out / "solution.npz")
    for f in dataclasses.fields(Solution):
        a, b = getattr(sol, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        elif isinstance(a, list):
            assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), f.name
        else:
            assert a == b, f.name
    # On its own mesh and check points the saved point is reused as it is.
    again = solve(problem, intervals=INTERVALS, degree=DEGREE, warm_start=back,
                  check_points=back.check_points, extra_checks=back.extra_checks)
    assert again.status == "optimal"
    # Same optimum to the IPOPT tolerance on a normalised O(0.05) objective, in a few iterations.
    assert again.objective == pytest.approx(sol.objective, rel=1e-7)
    assert again.iterations <= 5


def test_a_failed_solve_writes_no_profile(tmp_path: Path, solved: Solved) -> None:
    problem, sol, _ = solved
    (tmp_path / "profile.csv").write_text("stale plan from an earlier run\n")
    failed = dataclasses.replace(sol, status="infeasible", message="tension floor on tether 2 cannot be met")
    write_results(tmp_path, problem, failed, None, None, wall_time_s=1.0, figures=False)
    assert not (tmp_path / "profile.csv").exists()
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["status"] == "infeasible"
    assert data["verified"] is False
    assert data["message"].startswith("tension floor")
    assert data["simulation"] is None
    assert (tmp_path / "solution.npz").exists()


def test_plot_command_redraws_the_figures(out: Path, tmp_path: Path) -> None:
    for p in (out / "figures").iterdir():
        p.unlink()
    assert main(["plot", str(out)]) == 0
    assert {p.name for p in (out / "figures").iterdir()} == {"reels.png", "tensions.png", "attitude.png",
                                                             "cm_path.png"}
    assert main(["plot", str(tmp_path / "missing")]) == 2
    assert main(["plot", str(tmp_path)]) == 2  # a folder without solution.npz / summary.json
