"""Sweeps end to end: identical tables on every executor, failures recorded, resume, the CLI."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import pytest

from planner.studies.sweep_spec import load_sweep
from planner.surfaces.cli.main import main
from planner.surfaces.sweep import run_sweep
from planner.surfaces.sweep_executors import Task, TaskResult, run_task

# reel_rate 1e-5 m/s needs 231 d > horizon_days: that run fails, deliberately.
SWEEP = """
name = "tiny"
description = "two spins x three reel rates, one of them too slow for the horizon"
base_problem = "base.toml"
export_trajectories = true
export_rows = 50
[parameters]
spin_rate_n = [12.0, 16.0]
reel_rate_mps = [2.0e-4, 1.0e-4, 1.0e-5]
[simulate]
horizon_days = 30.0
"""


@pytest.fixture()
def spec_path(tmp_path: Path, write_sweep_base: Callable[..., Path]) -> Path:
    write_sweep_base(tmp_path)
    path = tmp_path / "tiny.toml"
    path.write_text(SWEEP)
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_executors_give_identical_tables(spec_path: Path, tmp_path: Path) -> None:
    spec = load_sweep(spec_path)
    serial = run_sweep(spec, tmp_path / "serial", executor="serial")
    process = run_sweep(spec, tmp_path / "process", executor="process", workers=2)
    dask = run_sweep(spec, tmp_path / "dask", executor="dask", workers=2)
    text = serial.table_path.read_text()
    assert process.table_path.read_text() == text
    assert dask.table_path.read_text() == text
    rows = _rows(serial.table_path)
    assert [r["run_id"] for r in rows] == [f"run-{i:04d}" for i in range(6)]
    failed = [r for r in rows if r["status"] != "ok"]
    assert [r["run_id"] for r in failed] == ["run-0002", "run-0005"]
    assert all("horizon_days" in r["error"] and r["min_tension_N"] == "" for r in failed)
    ok = [r for r in rows if r["status"] == "ok"]
    assert all(float(r["min_tension_N"]) > 0.0 and r["error"] == "" for r in ok)
    assert rows[0]["cm_dev_baseline_max_m"] == "0"  # the baseline against itself
    exported = (tmp_path / "serial" / "runs" / "run-0000.csv").read_text().splitlines()
    assert len(exported) == 51 and exported[0].startswith("t_s,node,l1_m,")
    assert not (tmp_path / "serial" / "runs" / "run-0002.csv").exists()  # failed run: nothing to export
    assert float(rows[1]["cm_dev_baseline_max_m"]) > 0.0


_calls: list[int] = []


def _interrupting(task: Task) -> TaskResult:
    """Runs two tasks, then behaves like Ctrl-C."""
    _calls.append(task.run.index)
    if len(_calls) > 2:
        raise KeyboardInterrupt
    return run_task(task)


def test_resume_runs_only_the_missing(spec_path: Path, tmp_path: Path) -> None:
    spec = load_sweep(spec_path)
    out = tmp_path / "out"
    _calls.clear()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor="serial", task_fn=_interrupting)
    assert sorted(p.name for p in (out / "runs").glob("*.json")) == ["run-0000.json", "run-0001.json"]
    first = (out / "runs" / "run-0000.json").read_text()
    resumed = run_sweep(spec, out, executor="serial", resume=True)
    assert resumed.executed == 4
    assert (out / "runs" / "run-0000.json").read_text() == first  # kept, not re-run
    (out / "runs" / "run-0004.json").unlink()
    again = run_sweep(spec, out, executor="serial", resume=True)
    assert again.executed == 1
    fresh = run_sweep(spec, tmp_path / "fresh", executor="serial")
    assert again.table_path.read_text() == fresh.table_path.read_text()


def test_cli_sweep(spec_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    code = main(["sweep", str(spec_path), "--executor", "serial", "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1  # two runs failed, and the table says so
    assert "6 runs (6 executed, 2 failed)" in captured.out
    assert "run-0002" in captured.err
    assert len(_rows(out / "sweep.csv")) == 6
    code = main(["sweep", str(spec_path), "--executor", "serial", "--out", str(out), "--resume",
                 "--no-progress"])
    assert code == 1 and "0 executed" in capsys.readouterr().out


def test_cli_bad_input(tmp_path: Path, spec_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SWEEP.replace("reel_rate_mps = [", "reel_speed_mps = ["))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "parameters.reel_speed_mps" in err
    assert main(["sweep", str(spec_path), "--executor", "serial", "--scheduler", "127.0.0.1:1",
                 "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "y").exists()  # nothing written for a bad option


OPT_SWEEP = """
name = "opt"
description = "bench deployment optimized at three spin rates, one continuation chain"
base_problem = "bench-planar-deploy"
mode = "optimize"
[parameters]
spin_rate_n = [11.0, 12.0, 13.0]
[optimize]
intervals = 20
horizon_days = 130.0
"""


@pytest.mark.slow
def test_optimized_sweep_continuation_and_resume(tmp_path: Path) -> None:
    """One chain of three solves, each warm-started from the one before; deleting the middle
    run and resuming re-solves it from the stored solution of the first, so the table is
    identical to the uninterrupted one (bit for bit: deterministic solves, exact .npz round trip)."""
    path = tmp_path / "opt.toml"
    path.write_text(OPT_SWEEP)
    spec = load_sweep(path)
    assert spec.chains() == ((0, 1, 2),)
    first = run_sweep(spec, tmp_path / "out", executor="serial")
    rows = _rows(first.table_path)
    assert [r["solution_status"] for r in rows] == ["optimal"] * 3
    assert all(float(r["kkt_worst"]) <= 1e-6 and int(r["iterations"]) > 0 for r in rows)
    # Judged over a 130-day window: the plans end at 2/n = 116.26 d with W L^2 conserved, so the
    # 11 n formation is left at 2.75 n < sqrt(10) n (docs/model.md, section 6) and goes slack once the
    # reels stop, while 13 n (3.25 n at the end) stays taut.
    assert float(rows[0]["first_slack_days"]) > 116.26
    assert rows[2]["first_slack_days"] == "" and float(rows[2]["min_tension_N"]) > 0.0
    assert (tmp_path / "out" / "runs" / "run-0001.npz").is_file()
    text = first.table_path.read_text()
    for suffix in (".json", ".npz"):
        (tmp_path / "out" / "runs" / f"run-0001{suffix}").unlink()
    resumed = run_sweep(spec, tmp_path / "out", executor="serial", resume=True)
    assert resumed.executed == 1
    assert resumed.table_path.read_text() == text


@pytest.mark.slow
def test_optimized_run_is_refined_until_verified(tmp_path: Path) -> None:
    """[optimize] max_refinements: the benchmark at 20 intervals replays below the floor between
    the nodes (tests/solving/test_verified_solve.py: 20 -> 40 -> 80 and one exchange pass), is
    repaired and recorded as verified; its iterations are summed over the passes and the stored
    solution is the repaired one."""
    from planner.solving.solution import Solution

    path = tmp_path / "opt.toml"
    path.write_text(OPT_SWEEP.replace("[11.0, 12.0, 13.0]", "[11.0]").replace(
        "horizon_days = 130.0", "max_refinements = 2"))
    spec = load_sweep(path)
    assert spec.optimize.max_refinements == 2
    rows = _rows(run_sweep(spec, tmp_path / "out", executor="serial").table_path)
    assert rows[0]["solution_status"] == "optimal" and rows[0]["verified"] == "1"
    sol = Solution.load(tmp_path / "out" / "runs" / "run-0000.npz")
    hist = sol.mesh_history
    assert hist[0]["intervals"] == 20 and not hist[0]["verified"] and hist[-1]["verified"]
    assert sol.intervals == hist[-1]["intervals"] > 20 and len(hist) >= 2
    assert int(rows[0]["iterations"]) == sum(int(h["iterations"]) for h in sol.mesh_history)


def _record(spin: float, rate: float, slack: bool) -> dict:
    metrics = {"spin_rate_n": spin, "reel_rate_mps": rate, "first_slack_days": 50.0 if slack else None,
               "min_tension_N": 1e-10 if slack else 5e-9, "max_libration_deg": 5.0}
    return {"status": "ok", "run_id": f"{spin}-{rate}",
            "parameters": {"spin_rate_n": spin, "reel_rate_mps": rate}, "metrics": metrics}


def test_slack_boundary_is_the_midpoint_above_the_last_slack_run(tmp_path: Path) -> None:
    # A slack run's metrics stop at its slack time, so the boundary comes from which runs went
    # slack: above the highest slack spin, midway to the next (taut) one; a rate where the
    # highest spin went slack has no boundary.
    from planner.surfaces.sweep_plots import slack_boundary, stability_map

    recs = [_record(s, 1e-4, s <= 12.0) for s in (10.0, 12.0, 14.0, 16.0)]
    recs += [_record(s, 2e-4, s in (10.0, 14.0)) for s in (10.0, 12.0, 14.0, 16.0)]
    recs += [_record(s, 3e-4, True) for s in (10.0, 12.0, 14.0, 16.0)]
    assert slack_boundary(recs) == [(1e-4, 13.0), (2e-4, 15.0)]
    out = stability_map(recs, tmp_path / "map.png")
    assert out.is_file() and out.stat().st_size > 0
