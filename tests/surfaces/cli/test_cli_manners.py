"""The command line as a new user meets it: usage, suggestions, one flag name, --json, stage lines."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
MINIMAL = ROOT / "tests" / "data" / "minimal.toml"
SWEEP = ROOT / "tests" / "data" / "sweep-interrupt.toml"


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()


def test_no_arguments_print_the_usage_and_the_commands() -> None:
    code, out, err = run([])
    assert code == 2 and out == ""
    assert err.startswith("usage: tetherplan")
    for command in ("solve", "check", "list", "simulate", "sweep", "orbit", "plot", "export", "animate"):
        assert command in err


@pytest.mark.parametrize(("argv", "hint"), [
    (["solv", "deploy"], "did you mean solve?"), (["lsit"], "did you mean list?"),
    (["list", "--jsn"], "did you mean --json?"),
    (["check", "deploy", "--no-orbt"], "did you mean --no-orbit?"),
])
def test_a_misspelt_command_or_flag_gets_a_suggestion(argv: list[str], hint: str) -> None:
    code, _, err = run(argv)
    assert code == 2 and err.count("\n") == 1 and err.rstrip().endswith(hint), err


@pytest.mark.parametrize(("old", "new", "key"), [
    ("masses_kg", "mases_kg", "formation.mases_kg"), ("tension_min_N", "tension_mn_N", "bounds.tension_mn_N"),
    ("initial_lengths_m", "inital_lengths_m", "formation.inital_lengths_m"),
])
def test_a_misspelt_required_key_is_named_with_a_suggestion(old: str, new: str, key: str,
                                                            tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text(MINIMAL.read_text("utf-8").replace(old, new), "utf-8")
    code, _, err = run(["check", str(path)])
    assert code == 2 and err.count("\n") == 1
    assert f": {key}: unknown key; did you mean {old}? ({old} is required)" in err, err


def test_sweep_says_quiet_and_still_accepts_no_progress() -> None:
    code, out, _ = run(["sweep", "--help"])
    assert code == 0 and "--quiet" in out and "--no-progress" not in out
    from planner.surfaces.cli.main import build_parser

    args = build_parser(["sweep"]).parse_args(["sweep", str(SWEEP), "--no-progress"])
    assert args.quiet is True


def test_check_json() -> None:
    code, out, err = run(["check", str(MINIMAL), "--json"])
    data = json.loads(out)
    assert code == 0 and err == ""
    # minimal.toml: three 100 kg satellites at L2 for duration_hill = 1, i.e. 1/n = 58.13 days.
    assert data["ok"] is True and data["name"] == "minimal" and data["satellites"] == 3
    assert data["orbit"]["family"] == "l2" and data["duration_days"] == pytest.approx(58.13, abs=0.01)


def test_simulate_json(tmp_path: Path) -> None:
    code, out, _ = run(["simulate", "--duration-days", "2", "--json", "--csv", str(tmp_path / "run.csv")])
    data = json.loads(out)
    assert code == 0 and data["duration_days"] == pytest.approx(2.0, rel=1e-12)
    assert data["duration_s"] == pytest.approx(2.0 * 86400.0, rel=1e-12)
    assert data["law"] == "constant" and data["csv"] == str(tmp_path / "run.csv")


def test_solve_json_report_and_stage_lines(tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = ["solve", str(MINIMAL), "--intervals", "4", "--max-refinements", "0", "--out", str(out)]
    code, stdout, err = run([*argv, "--json"])
    assert code in (0, 1)
    written = json.loads((out / "summary.json").read_text("utf-8"))
    assert json.loads(stdout) == written
    assert written["duration_days"] == pytest.approx(written["duration_s"] / 86400.0, rel=1e-15)
    sim = written["simulation"]
    assert sim["tension_min_time_days"] == pytest.approx(sim["tension_min_time_s"] / 86400.0, rel=1e-15)
    # Standard error is not a terminal here: one line per stage instead of the progress display.
    stages = [line for line in err.splitlines() if line.startswith("tetherplan: minimal: ")]
    for word in ("building", "solving", "verifying", "writing"):
        assert any(word in line for line in stages), err
    code, stdout, _ = run([*argv, "--quiet"])
    assert "vs floor" in stdout and ">= 99.9 % of the floor]" in stdout
    assert "(1 x libration)" in stdout.splitlines()[0]  # the file's only weight: the default libration = 1
