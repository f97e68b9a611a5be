"""``docs/outputs.md`` documents every column and key that the exports write.

The documentation lists the names in the first column of its tables, in backticks, section by
section; ``{k}`` and ``{i}`` stand for the tether and satellite numbers. A column the CSV writer
produces, or a key of a committed ``summary.json``, ``solution.npz``, sweep record or sweep
summary, that the documentation does not list fails here, and so does a listed CSV column that
no writer produces. The keys are checked against the committed results (what users see) and,
where a writer can run without a solve, against the code itself.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.physics.orbits import find_orbit
from planner.problem.files import load_problem
from planner.solving.solution import Solution
from planner.studies.sweep_spec import PARAMETERS
from planner.surfaces.cli.orbit import orbit_record
from planner.surfaces.export_json import parameters, summary
from planner.surfaces.sweep import METRIC_COLUMNS, RESOLVED_COLUMNS
from planner.surfaces.trajectory_csv import csv_columns

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "outputs.md"
SUMMARIES = sorted((ROOT / "results").glob("*/summary.json"))
SWEEPS = sorted(p.parent for p in (ROOT / "results").glob("**/sweep.json"))
NOT_DESCENDED = ("parameters.solver.options",)
"""Keys whose values are free-form dictionaries (solver option names), documented as a whole."""


def _section(heading: str) -> list[str]:
    """The lines below the heading ``heading`` (exact text) up to the next heading of its level or above."""
    lines = DOC.read_text(encoding="utf-8").splitlines()
    start = lines.index(heading)
    level = len(heading) - len(heading.lstrip("#"))
    out = []
    for line in lines[start + 1:]:
        depth = len(line) - len(line.lstrip("#"))
        if 0 < depth <= level and line[depth:depth + 1] == " ":
            break
        out.append(line)
    return out


def _tables(heading: str) -> dict[str, set[str]]:
    """The names in backticks in the first column of each table of a section, by the table's
    first header cell (``key``, ``column``, ``array``, ...); tables with the same header merge."""
    tables: dict[str, set[str]] = {}
    header = None
    for line in _section(heading):
        if not line.startswith("|"):
            header = None
            continue
        first = re.split(r"(?<!\\)\|", line)[1].strip()
        if header is None:
            header = first
            tables.setdefault(header, set())
        elif not set(first) <= set("-: "):
            tables[header].update(re.findall(r"`([^`]+)`", first))
    return tables


def _template(name: str) -> str:
    """A column name with its tether or satellite number replaced by ``#`` (``l3_m`` -> ``l#_m``)."""
    return re.sub(r"\{[ki]\}", "#", re.sub(r"(?<=[A-Za-z])\d+(?=_)", "#", name))


def _key_paths(value: Any, prefix: str = "") -> Iterator[str]:
    """Every key of a JSON value as a dotted path, list entries as ``[]``."""
    if isinstance(value, dict):
        for key, item in value.items():
            path = f"{prefix}.{key}" if prefix else key
            yield path
            if path not in NOT_DESCENDED:
                yield from _key_paths(item, path)
    elif isinstance(value, list):
        for item in value:
            yield from _key_paths(item, f"{prefix}[]")


def test_profile_columns_are_documented_both_ways() -> None:
    documented = {_template(c) for c in _tables("### `profile.csv`")["column"]}
    written = {_template(c) for c in csv_columns(3, 4)}
    assert written - documented == set(), "columns the CSV writer produces but docs/outputs.md omits"
    assert documented - written == set(), "columns docs/outputs.md lists but the CSV writer does not produce"


def test_committed_profiles_have_the_documented_header() -> None:
    documented = {_template(c) for c in _tables("### `profile.csv`")["column"]}
    for path in sorted((ROOT / "results").glob("*/profile.csv")):
        header = path.read_text(encoding="utf-8").split("\n", 1)[0].split(",")
        assert {_template(c) for c in header} == documented, path


def test_every_key_of_the_committed_summaries_is_documented() -> None:
    assert SUMMARIES, "no committed results/*/summary.json"
    documented = _tables("### `summary.json`")["key"]
    for path in SUMMARIES:
        keys = set(_key_paths(json.loads(path.read_text(encoding="utf-8"))))
        assert keys - documented == set(), f"{path.relative_to(ROOT)}: keys missing from docs/outputs.md"


def test_top_level_summary_keys_match_the_writer() -> None:
    # The writer itself, on a committed solution without its replay (no solve needed): every key
    # it writes is documented and every documented top-level key is one it writes.
    problem = load_problem("deploy")
    solution = Solution.load(ROOT / "results" / "deploy" / "solution.npz")
    written = set(summary(problem, solution, None, None, wall_time_s=0.0))
    documented = {k for k in _tables("### `summary.json`")["key"] if "." not in k and "[" not in k}
    assert written == documented


def test_the_source_is_recorded_as_documented(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # docs/outputs.md: a named maneuver's name, else the file's path relative to the current
    # directory; never an absolute (site-packages) path.
    doc = next(line for line in _section("### `summary.json`") if line.startswith("| `parameters.source`"))
    assert "name" in doc and "relative to the current directory" in doc
    for path in SUMMARIES:
        source = json.loads(path.read_text(encoding="utf-8"))["parameters"]["source"]
        assert not Path(source).is_absolute(), path
    monkeypatch.chdir(tmp_path)
    copy = tmp_path / "mine" / "deploy.toml"
    copy.parent.mkdir()
    copy.write_text((ROOT / "problems" / "deploy.toml").read_text())
    assert parameters(load_problem("deploy"))["source"] == "deploy"
    assert parameters(load_problem(str(copy)))["source"] == str(Path("mine") / "deploy.toml")


def test_the_two_tension_minima_are_told_apart() -> None:
    text = "\n".join(_section("#### Which `tension_min_N` is which"))
    assert "**tension floor**" in text and "**least tension the plan reaches**" in text


def test_solution_archive_is_documented() -> None:
    tables = _tables("### `solution.npz`")
    with np.load(ROOT / "results" / "deploy" / "solution.npz") as data:
        arrays = set(data.files)
        meta = set(json.loads(str(data["meta"])))
    assert tables["array"] == arrays
    # Every field of a Solution that is not an array is a key of the JSON metadata.
    assert tables["meta key"] == {f.name for f in dataclasses.fields(Solution)} - arrays
    assert meta <= tables["meta key"]


def test_sweep_table_columns_are_documented_both_ways() -> None:
    documented = _tables("### `sweep.csv`")["column"]
    produced = {"run_id", "status", "error", *PARAMETERS, *RESOLVED_COLUMNS}
    produced |= {c for group in METRIC_COLUMNS.values() for c in group}
    assert produced - documented == set()
    assert documented - produced == set()
    for folder in SWEEPS:
        header = (folder / "sweep.csv").read_text(encoding="utf-8").split("\n", 1)[0].split(",")
        assert set(header) <= documented, folder


def test_sweep_records_and_summaries_are_documented() -> None:
    assert SWEEPS, "no committed sweep"
    record_keys = _tables("### `runs/run-NNNN.json`")["key"]
    columns = _tables("### `sweep.csv`")["column"]
    summary_keys = _tables("### `sweep.json`")["key"]
    for folder in SWEEPS:
        assert set(json.loads((folder / "sweep.json").read_text(encoding="utf-8"))) == summary_keys, folder
        first = sorted((folder / "runs").glob("run-*.json"))[0]
        record = json.loads(first.read_text(encoding="utf-8"))
        assert set(record) <= record_keys, first
        metrics = set(record["metrics"]) - {"_cm_dev_m"}
        assert metrics <= columns, first
        assert "metrics._cm_dev_m" in record_keys


def test_orbit_json_keys_are_documented() -> None:
    # A small Lyapunov orbit: the quickest family to continue (about 2 s).
    record = orbit_record(find_orbit("lyapunov", "ax_km", 1.0e4))
    documented = _tables("## `tetherplan orbit`")["key"]
    # ``note`` is added by the command only when the value lies on several segments of the family.
    assert set(record) <= documented and documented - set(record) == {"note"}


def test_montecarlo_outputs_are_documented_both_ways(tmp_path: Path) -> None:
    # One sample of deploy in the planning model with every quantity uncertain (about 3 s).
    from planner.problem.uncertainty import parse_uncertainty
    from planner.studies.montecarlo import OUTCOMES, MonteCarloStudy
    from planner.surfaces.montecarlo import run_montecarlo

    deploy = ROOT / "results" / "deploy"
    text = ("[initial]\ncm_position_km = 0.1\ntether_length_m = 0.01\n[satellites]\nmass_fraction = 0.01\n"
            "[station_keeping]\nmode = 'continuous'\n[simulation]\nrtol = 1e-6\n")
    study = MonteCarloStudy(parse_uncertainty(text, "<doc>", 3), (deploy / "solution.npz").read_bytes(),
                            (deploy / "summary.json").read_text(encoding="utf-8"), "deploy")
    summary, records, _ = run_montecarlo(study, tmp_path, 1, executor="serial", progress=False)
    header = (tmp_path / "samples.csv").read_text(encoding="utf-8").split("\n", 1)[0].split(",")
    documented = {_template(c) for c in _tables("### `samples.csv`")["column"]}
    assert {_template(c) for c in header} == documented
    record_keys = _tables("### `samples/sample-NNNNN.json`")["key"]
    assert set(records[0]) <= record_keys and record_keys - set(records[0]) == {"error"}
    keys = _tables("### `montecarlo.json`")["key"]
    assert set(summary) == {k for k in keys if "." not in k}
    assert {f"model.{k}" for k in summary["model"]} <= keys
    assert set(summary["quantiles"]) == set(OUTCOMES)
