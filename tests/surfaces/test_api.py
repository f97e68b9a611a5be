"""The Python API (:mod:`planner.surfaces.api`): cheap import, validated changes, typed errors,
samples equal to the exported rows, and one writer shared with the command line."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planner
from planner.errors import InputError, ProblemFileError, SolveError
from planner.surfaces.cli.main import main
from planner.surfaces.results_folder import load_profile

ROOT = Path(__file__).resolve().parents[2]
RESHAPE = ROOT / "results" / "reshape"


@pytest.fixture(scope="module")
def reshape() -> planner.Result:
    return planner.load_results(RESHAPE, planner.load("reshape"))


def test_import_planner_loads_no_numerical_package() -> None:
    code = ("import sys, planner; heavy = [m for m in ('numpy', 'scipy', 'casadi', 'matplotlib') "
            "if m in sys.modules]; assert not heavy, heavy; assert 'load' in dir(planner); "
            "planner.load; assert 'casadi' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    with pytest.raises(AttributeError, match="no attribute 'lod'"):
        planner.lod  # noqa: B018


def test_replace_merges_tables_and_validates_again() -> None:
    m = planner.load("reshape")
    opts = m.replace(solver={"options": {"max_iter": 50}})
    # Merged into the sub-table: the file's other options stay (values from problems/reshape.toml).
    assert opts.spec.solver.options_dict()["max_iter"] == 50
    assert opts.spec.solver.options_dict()["tol"] == 1.0e-8
    assert opts.data["solver"]["options"]["linear_solver"] == "mumps"
    assert m.data["solver"]["options"]["max_iter"] == 1000  # the original is unchanged
    opts.data["bounds"]["tension_min_N"] = 1.0  # and shares no table with the copy
    assert m.data["bounds"]["tension_min_N"] == 2.0e-9
    with pytest.raises(ProblemFileError, match="give only one|one of") as info:
        m.replace(horizon={"duration_days": 70.0})  # the file already gives duration_hill
    assert info.value.path.startswith("reshape with horizon.duration_days replaced")
    # A change that breaks a consistency rule between tables is caught too (1200 m < length_min_m).
    with pytest.raises(ProblemFileError, match="length"):
        m.replace(bounds={"length_min_m": 1300.0})
    renamed = m.replace(name="reshape-copy").replace(mesh={"intervals": 10})
    assert renamed.replaced == ("name", "mesh.intervals") and renamed.name == "reshape-copy"


def test_parse_validates_like_load() -> None:
    text = (ROOT / "problems" / "reshape.toml").read_text()
    assert planner.parse(text).spec == dataclasses.replace(planner.load("reshape").spec, source="<string>")
    with pytest.raises(ProblemFileError, match="line 1"):
        planner.parse("name = = 1")


def test_the_cli_prints_the_same_error_as_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "problems" / "reshape.toml").read_text().replace("tension_min_N = 2.0e-9",
                                                                            "tension_min_N = -2.0e-9"))
    with pytest.raises(ProblemFileError) as info:
        planner.load(bad)
    assert main(["check", str(bad)]) == 2
    assert capsys.readouterr().err.strip() == f"tetherplan: error: {info.value}"


@pytest.mark.parametrize("options, words", [({"intervals": 0}, "intervals must be a positive integer"),
                                            ({"degree": 12}, "degree must be an integer in 1..9"),
                                            ({"max_refinements": -1}, "max_refinements must be 0 or more"),
                                            ({"time_limit_s": 0.0}, "time_limit_s must be a positive"),
                                            ({"refine_tol": 2.0}, "refine_tol must lie between 0 and 1"),
                                            ({"backend": "snopt"}, "unknown solver backend 'snopt'")])
def test_solve_options_are_checked_before_solving(options: dict, words: str) -> None:
    with pytest.raises(InputError, match=words):
        planner.load("reshape").solve(**options)


def test_warm_start_of_another_formation_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no solution.npz"):
        planner.load("reshape").solve(warm_start=tmp_path)
    with pytest.raises(InputError, match="different formation or inputs"):
        planner.load("bench-planar-deploy").solve(warm_start=RESHAPE)  # reshape has station keeping


def test_load_results_refuses_another_maneuver() -> None:
    with pytest.raises(InputError, match="other parameters"):
        planner.load_results(RESHAPE, planner.load("reshape").replace(bounds={"tension_min_N": 3e-9}))
    with pytest.raises(InputError, match="other parameters"):
        planner.load_results(RESHAPE, "deploy")
    with pytest.raises(InputError, match="is not a directory"):
        planner.load_results(RESHAPE / "summary.json")


def test_samples_are_the_exported_rows(reshape: planner.Result) -> None:
    # The committed profile.csv was written by tetherplan solve; between the mesh breaks the
    # sample at a row's time is that row (at a break the CSV holds both one-sided limits).
    profile = load_profile(RESHAPE)
    breaks = np.asarray(json.loads((RESHAPE / "summary.json").read_text())["mesh"]["breaks_s"])
    t = profile["t_s"]
    inside = np.min(np.abs(t[:, None] - breaks[None, :]), axis=1) > 1e-9 * breaks[-1]
    got = reshape.samples(["tension", "length", "rate", "position", "cm_position", "tilt", "spin"], t[inside])
    for k in range(3):
        scale = np.max(np.abs(profile[f"T{k + 1}_N"]))
        assert np.allclose(got["tension"][:, k], profile[f"T{k + 1}_N"][inside], rtol=0, atol=1e-9 * scale)
        assert np.allclose(got["length"][:, k], profile[f"l{k + 1}_m"][inside], rtol=1e-12)
        assert np.allclose(got["rate"][:, k], profile[f"ldot{k + 1}_mps"][inside], rtol=1e-9, atol=1e-15)
        assert np.allclose(got["position"][:, 0, k], profile[f"x{k + 1}_m"][inside], rtol=1e-9, atol=1e-6)
    assert np.allclose(got["cm_position"][:, 2], profile["cm_z_km"][inside], rtol=1e-12)
    assert np.allclose(got["tilt"], profile["tilt_deg"][inside], rtol=1e-9)
    assert np.allclose(got["spin"], profile["spin_radps"][inside], rtol=1e-9)


def test_samples_follow_the_problem_file_and_the_geometry(reshape: planner.Result) -> None:
    n_radps = 1.9909866e-7  # the mean motion of docs/outputs.md
    assert reshape.duration_s == pytest.approx(1.0 / n_radps, rel=1e-6)  # duration_hill = 1
    start = reshape.samples(["length", "rate", "spin", "normal", "libration"], 0.0)
    assert np.allclose(start["length"], 1500.0) and np.allclose(start["rate"], 0.0, atol=1e-12)
    assert start["spin"] == pytest.approx(10.0 * n_radps, rel=1e-6)  # spin_rate_n = 10
    assert start["normal"] == pytest.approx([np.sin(np.radians(5.0)), 0.0, np.cos(np.radians(5.0))])
    assert start["libration"] == pytest.approx(0.0, abs=1e-9)
    t = np.linspace(0.0, reshape.duration_s, 41)
    r, length = reshape.sample("position", t), reshape.sample("length", t)
    masses = np.array([100.0, 100.0, 100.0])
    assert np.allclose(r @ masses, 0.0, atol=1e-6)  # positions relative to the CM
    for k, (a, b) in enumerate([(1, 2), (2, 0), (0, 1)]):  # tether k opposite satellite k
        assert np.allclose(np.linalg.norm(r[:, :, b] - r[:, :, a], axis=1), length[:, k], rtol=1e-8)
    grid = reshape.sample("tension", t.reshape(41, 1))
    assert grid.shape == (41, 1, 3)
    with pytest.raises(InputError, match="within"):
        reshape.sample("tension", [0.0, np.nan])
    with pytest.raises(InputError, match="within"):
        reshape.sample("tension", -1.0)


def test_replay_at_another_tolerance_agrees(reshape: planner.Result) -> None:
    coarse = reshape.replay(rtol=1e-8)
    t = np.linspace(0.0, reshape.duration_s, 21)
    fine = reshape.sample("position", t)
    # A relative integrator tolerance of 1e-8 over 10 spins (~60 radians of phase) keeps the
    # positions of the 1-2 km formation within ~1e-4 m; 1e-2 m leaves a wide margin.
    assert np.max(np.abs(coarse.sample("position", t) - fine)) < 1e-2
    assert coarse.duration_s == pytest.approx(reshape.duration_s, rel=1e-12)
    with pytest.raises(InputError, match="rtol"):
        reshape.replay(rtol=0.5)


def test_raise_for_status(reshape: planner.Result) -> None:
    assert reshape.raise_for_status() is reshape
    assert reshape.status == "optimal" and reshape.message == ""
    assert "reshape: optimal" in repr(reshape)


@pytest.mark.slow
def test_api_and_cli_write_the_same_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["solve", "reshape", "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    solved = planner.load("reshape").solve(progress=True)
    assert "reshape: iter" in capsys.readouterr().err  # the CLI's progress line
    folder = solved.export(tmp_path / "api")
    cli, api = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("cli", "api"))
    assert sorted(cli) == sorted(api) and cli["files"] == api["files"]
    for key in ("problem", "status", "verified", "iterations", "mesh", "parameters", "files"):
        assert cli[key] == api[key], key
    assert api["parameters"]["source"] == "reshape"
    assert cli["objective"] == pytest.approx(api["objective"], rel=1e-9)
    a, b = load_profile(tmp_path / "cli"), load_profile(folder)
    assert list(a) == list(b)
    for column in a:
        scale = max(1.0, float(np.max(np.abs(a[column]))))
        assert np.allclose(a[column], b[column], rtol=1e-9, atol=1e-12 * scale), column
    back = planner.load_results(folder)
    assert back.status == "optimal" and back.solution.iterations == solved.solution.iterations
    with pytest.raises(SolveError):
        planner.load("reshape").solve(intervals=2, max_refinements=0).raise_for_status()
