"""``tetherplan solve --robust``: bad input is one line and exit 2; a floor backoff and a scenario plan end to
end."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from planner.problem.files import load_problem
from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
MINIMAL = (ROOT / "tests" / "data" / "minimal.toml").read_text()


def _file(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(("files", "argv", "fragment"), [
    ({}, ["solve", "deploy", "--robust", "{tmp}/absent.toml"], "absent.toml: file: cannot be read"),
    ({"r.toml": "[robust]\nmethod = 3\n"}, ["solve", "deploy", "--robust", "{tmp}/r.toml"],
     "r.toml: robust.method: expected a string"),
    ({"r.toml": '[robust]\nmethod = "backoff"\nfloor_max_N = 1e-9\n'},
     ["solve", "deploy", "--robust", "{tmp}/r.toml"], "robust.floor_max_N: expected a floor above"),
    ({"r.toml": '[robust]\nmethod = "scenarios"\nselection = "worst"\nscenarios = 18\n'},
     ["solve", "deploy", "--robust", "{tmp}/r.toml"], "ask for at most 17 scenarios, not 18"),
    ({"r.toml": '[robust]\nmethod = "scenarios"\n'},
     ["solve", "deploy", "--robust", "{tmp}/r.toml", "--backend", "fatrop"], "solved with IPOPT"),
    ({"r.toml": '[robust]\nmethod = "backoff"\nuncertainty = "u.toml"\n', "u.toml": "samples = -1\n"},
     ["solve", "deploy", "--robust", "{tmp}/r.toml"], "u.toml: samples: expected an integer"),
    ({"r.toml": '[robust]\nmethod = "backoff"\n'},
     ["solve", "deploy", "--robust", "{tmp}/r.toml", "--workers", "0"], "--workers"),
    ({"r.toml": '[robust]\nmethod = "backoff"\n'},
     ["solve", "deploy", "--robust", "{tmp}/r.toml", "--warm-start", str(ROOT / "results" / "deploy")],
     "--warm-start does not apply"),
    ({"p.toml": MINIMAL + '\n[robust]\nmethod = "backoff"\nsamples = 0\n'}, ["solve", "{tmp}/p.toml"],
     "p.toml: robust.samples: expected an integer in [1, 1000000]"),
])
def test_bad_robust_input_exits_2(files: dict[str, str], argv: list[str], fragment: str, tmp_path: Path,
                                  capsys: pytest.CaptureFixture) -> None:
    for name, text in files.items():
        _file(tmp_path, name, text)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main([*argv, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_backoff_raises_the_floor_of_bench_planar_deploy(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    # Under planning.toml bench-planar-deploy's samples dip to 0.35-0.74 times the floor (measured with
    # tetherplan montecarlo, 8 samples), never below zero: with criterion = "floor" the nominal plan
    # fails and a raised floor is needed. 6 samples can pass at <= 0.4 (z^2 / (6 + z^2) = 0.39).
    robust = _file(tmp_path, "r.toml", '[robust]\nmethod = "backoff"\nuncertainty = "planning"\n'
                                       'criterion = "floor"\nsamples = 6\nmax_slack_probability = 0.4\n'
                                       'max_steps = 2\n')
    out = tmp_path / "out"
    code = main(["solve", "bench-planar-deploy", "--robust", robust, "--out", str(out), "--quiet",
                 "--executor", "serial"])
    text = capsys.readouterr().out
    assert code == 0, text
    data = json.loads((out / "summary.json").read_text())
    rob = data["robust"]
    floor0 = rob["problem_floor_N"]
    steps = rob["steps"]
    assert len(steps) == 3 and [s["phase"] for s in steps] == ["nominal", "bracket", "bisect"]
    assert sum(line.startswith("  step ") for line in text.splitlines()) == 3
    assert steps[0]["floor_N"] == floor0 and not steps[0]["passed"]
    assert steps[0]["montecarlo"]["below_floor_samples"] > 0 and steps[0]["montecarlo"]["slack_samples"] == 0
    assert steps[1]["floor_N"] == pytest.approx(2 * floor0) and steps[1]["passed"]
    assert steps[2]["floor_N"] == pytest.approx(2**0.5 * floor0)
    assert rob["robust"] and rob["stop"] == "passed"
    chosen = steps[rob["chosen_step"]]
    assert chosen["passed"] and chosen["floor_N"] > floor0
    assert data["tension_min_N"] == pytest.approx(chosen["floor_N"]) and data["verified"]
    assert data["objective"] == pytest.approx(chosen["objective"], rel=1e-12)
    assert rob["price"] == pytest.approx(chosen["objective"] / steps[0]["objective"] - 1.0)
    assert rob["price"] > 0.0
    # The chosen plan's Monte Carlo run separately, from the written folder: the same samples.
    again = tmp_path / "mc"
    assert main(["montecarlo", str(out), "--uncertainty", "planning", "--samples", "6", "--out", str(again),
                 "--executor", "serial", "--no-progress"]) == 0
    mc = json.loads((again / "montecarlo.json").read_text())
    assert mc["tension_floor_N"] == pytest.approx(chosen["floor_N"])
    with (again / "samples.csv").open() as f:
        rows = list(csv.DictReader(f))
    least = [float(r["min_tension_over_floor"]) * chosen["floor_N"] for r in rows]
    assert len(least) == 6
    assert sum(t < floor0 for t in least) == chosen["montecarlo"]["below_floor_samples"] == 0
    assert min(least) == pytest.approx(chosen["montecarlo"]["least_tension_N"], rel=1e-9)


@pytest.mark.slow
def test_a_scenario_plan_of_deploy_robust_spin_end_to_end(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    # Two scenarios (the nominal and one drawn from fast-spin.toml's spreads) at 30 intervals, where the
    # single-scenario plan of deploy-robust-spin verifies; 3 samples can pass at <= 0.6 with no slack
    # (z^2 / (3 + z^2) = 0.56).
    robust = _file(tmp_path, "r.toml", '[robust]\nmethod = "scenarios"\nuncertainty = "fast-spin"\n'
                                       'scenarios = 2\nsamples = 3\nmax_slack_probability = 0.6\n')
    out = tmp_path / "out"
    code = main(["solve", "deploy-robust-spin", "--robust", robust, "--intervals", "30", "--out", str(out),
                 "--quiet", "--executor", "serial"])
    text = capsys.readouterr().out
    assert code == 0, text
    data = json.loads((out / "summary.json").read_text())
    rob = data["robust"]
    assert rob["method"] == "scenarios" and rob["scenarios"] == 2 and rob["robust"] and rob["verified"]
    rows = rob["scenario_list"]
    assert [r["scenario"] for r in rows] == [0, 1] and all(r["verified"] for r in rows)
    nominal = load_problem("deploy-robust-spin")
    assert rows[0]["masses_kg"] == list(nominal.formation.masses_kg)
    assert rows[1]["masses_kg"] != rows[0]["masses_kg"]  # a drawn scenario: other masses, another spin
    assert rows[1]["spin_rate_radps"] != rows[0]["spin_rate_radps"]
    # The folder holds the nominal scenario's plan; the NLP's objective is the mean of the scenarios'.
    assert data["objective"] == pytest.approx(rows[0]["objective"], rel=1e-12)
    mean = (rows[0]["objective"] + rows[1]["objective"]) / 2
    assert rob["mean_objective"] == pytest.approx(mean, rel=1e-12)
    # The price against the nominal problem solved alone on the same mesh: a shared plan costs at least that.
    alone = rob["nominal_objective"]
    assert alone is not None and rob["chosen_objective"] >= alone * (1 - 1e-6)
    assert rob["price"] == pytest.approx(rob["chosen_objective"] / rob["nominal_objective"] - 1.0)
    for r in rows:  # each scenario's replay keeps the floor
        assert r["least_tension_N"] >= 0.999 * rob["problem_floor_N"]
    # The Monte Carlo of the written plan, run again from the folder: the same samples and verdict.
    mc = rob["montecarlo"]
    assert mc["samples"] == 3 and mc["slack_samples"] == 0
    again = tmp_path / "mc"
    assert main(["montecarlo", str(out), "--uncertainty", "fast-spin", "--samples", "3", "--out", str(again),
                 "--executor", "serial", "--no-progress"]) == 0
    with (again / "samples.csv").open() as f:
        least = [float(r["min_tension_over_floor"]) * rob["problem_floor_N"] for r in csv.DictReader(f)]
    assert min(least) == pytest.approx(mc["least_tension_N"], rel=1e-9)
    assert (out / rob["folder"] / "samples.csv").is_file()
