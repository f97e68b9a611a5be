"""``tetherplan check`` and ``tetherplan list``: exit codes, one-line errors, JSON listing."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tomli_w import dumps as toml_dumps

from planner.surfaces.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "tests" / "data"
NAMED = sorted(p.stem for p in (ROOT / "problems").glob("*.toml"))
MALFORMED = {  # file -> dotted key its error must name
    "bad-syntax.toml": "line 8",
    "bad-unit-suffix.toml": "horizon.duration_hours",
    "negative-mass.toml": "formation.masses_kg[2]",
    "degenerate-triangle.toml": "formation.initial_lengths_m",
    "unknown-family.toml": "orbit.family",
    "code-injection.toml": "guess.law",
}


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", NAMED)
def test_check_accepts_named_problems(name: str) -> None:
    code, out, err = run(["check", str(ROOT / "problems" / f"{name}.toml"), "--no-orbit"])
    assert (code, err) == (0, "")
    assert out.startswith(f"ok: {name} (") and out.count("\n") == 1


def test_check_with_orbit_and_by_name() -> None:
    code, out, err = run(["check", "deploy"])
    assert (code, err) == (0, "") and "halo az_km=120000" in out


@pytest.mark.parametrize("filename", sorted(MALFORMED))
def test_check_rejects_malformed_files_in_one_line(filename: str) -> None:
    path = str(DATA / filename)
    build_parser()  # import every sub-command first: the timing below is the check itself
    start = time.perf_counter()
    code, out, err = run(["check", path])
    elapsed = time.perf_counter() - start
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"tetherplan: error: {path}: {MALFORMED[filename]}: ")
    assert elapsed < 1.0  # bad input is reported within a second


def test_check_as_a_process_exits_2_with_one_line() -> None:
    path = str(DATA / "negative-mass.toml")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "planner", "check", path], capture_output=True,
                          text=True, timeout=60, cwd=ROOT)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "formation.masses_kg[2]" in proc.stderr
    assert "Traceback" not in proc.stderr
    # Measured 0.5-0.8 s on the 2-core machine, mostly interpreter and library imports; the
    # bound is loose because other test processes share the cores.
    assert elapsed < 5.0


def test_check_of_a_missing_file_and_an_unknown_name() -> None:
    code, _, err = run(["check", "nowhere/problem.toml"])
    assert code == 2 and err.count("\n") == 1 and "cannot be read" in err
    code, _, err = run(["check", "no-such-problem"])
    assert code == 2 and err.count("\n") == 1 and "unknown problem" in err


def test_check_reports_an_out_of_range_amplitude(tmp_path: Path) -> None:
    text = (ROOT / "problems" / "deploy.toml").read_text().replace("az_km = 120000.0", "az_km = 9.0e6")
    path = tmp_path / "far.toml"
    path.write_text(text)
    assert run(["check", str(path), "--no-orbit"])[0] == 0
    code, _, err = run(["check", str(path)])
    assert code == 2 and err.count("\n") == 1 and "orbit.az_km" in err


def test_check_validates_sweep_files(tmp_path: Path) -> None:
    pytest.importorskip("planner.studies.sweep_spec")
    sweep = ('name = "spin"\ndescription = "x"\nbase_problem = "deploy"\n'
             '[parameters]\nspin_rate_n = [8.0, 16.0]\n')
    path = tmp_path / "sweep.toml"
    path.write_text(sweep)
    code, out, err = run(["check", str(path)])
    assert (code, err) == (0, "") and out.startswith("ok: spin (sweep of 2 runs")
    path.write_text(sweep.replace("spin_rate_n", "spin_rate_rpm"))
    code, out, err = run(["check", str(path)])
    assert code == 2 and out == "" and err.count("\n") == 1 and "parameters.spin_rate_rpm" in err


def test_list_text_and_json() -> None:
    code, out, _ = run(["list"])
    assert code == 0
    lines = out.splitlines()
    assert [line.split()[0] for line in lines] == NAMED
    code, out, _ = run(["list", "--json"])
    rows = json.loads(out)
    assert code == 0 and [r["name"] for r in rows] == NAMED
    for row in rows:
        assert set(row) == {"name", "description", "file"}
        assert row["description"] and Path(row["file"]).is_file()
        assert tomllib.loads(Path(row["file"]).read_text())["description"] == row["description"]


# -- property test: malformed variants of the valid files through the CLI -------------------------

BASES = {name: tomllib.loads((ROOT / "problems" / f"{name}.toml").read_text()) for name in NAMED}


@st.composite
def variant(draw: st.DrawFn) -> tuple[str, str, str]:
    """(TOML text, start of the dotted key the error names, word it shows): one defect."""
    data = copy.deepcopy(BASES[draw(st.sampled_from(NAMED))])
    table = draw(st.sampled_from(["formation", "horizon", "bounds"]))
    kind = draw(st.sampled_from(["drop", "unknown", "nan", "string"]))
    durations = ("duration_days", "duration_s", "duration_hill")
    required = {"formation": ["masses_kg", "initial_lengths_m"],
                "bounds": ["tension_min_N", "length_min_m", "length_max_m"],
                "horizon": [k for k in data["horizon"] if k in durations]}
    if kind == "drop":
        key = draw(st.sampled_from(required[table]))
        del data[table][key]
        return toml_dumps(data), f"{table}.", key  # a unit group names its first unit
    if kind == "unknown":
        key = "zz_" + draw(st.text("abcdefghij", min_size=1, max_size=6))
        data[table][key] = 1.0
        return toml_dumps(data), f"{table}.{key}", key
    key = draw(st.sampled_from(required[table]))
    value = data[table][key]
    bad: Any = math.nan if kind == "nan" else "oops"
    data[table][key] = [bad] * len(value) if isinstance(value, list) else bad
    return toml_dumps(data), f"{table}.{key}", key


@settings(max_examples=60, deadline=None)
@given(variant())
def test_check_rejects_generated_variants(case: tuple[str, str, str]) -> None:
    text, key, word = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "variant.toml"
        path.write_text(text)
        code, out, err = run(["check", str(path), "--no-orbit"])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and f"{path}: {key}" in err and word in err, err


def test_check_runs_the_solvers_precheck() -> None:
    # deploy-too-fast asks for 1000 m of reel in 1 day at |ldot| <= 4e-4 m/s: 4e-4 * 86400 = 34.56 m
    # is the most any tether can change, so the request is infeasible before any solve.
    code, out, err = run(["check", str(DATA / "deploy-too-fast.toml")])
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "infeasible (found before the solve)" in err and "34.56 m" in err


def test_check_and_solve_agree_on_a_chain_of_three(tmp_path: Path) -> None:
    text = (DATA / "minimal.toml").read_text("utf-8").replace(
        "initial_lengths_m = [1000.0, 1000.0, 1000.0]",
        "tethers = [[1, 2], [2, 3]]\ninitial_lengths_m = [1000.0, 1000.0]")
    path = tmp_path / "chain.toml"
    path.write_text(text, "utf-8")
    lines = []
    for argv in (["check", str(path)], ["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]):
        code, out, err = run(argv)
        assert code == 2 and out == "" and err.count("\n") == 1
        lines.append(err)
    assert lines[0] == lines[1] and "formation.tethers" in lines[0]
    assert not (tmp_path / "out").exists()
