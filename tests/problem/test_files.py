"""Problem-file loader: every category of malformed input is a ProblemFileError naming its key.

The malformed inputs are built from the valid files in problems/ and tests/data/ by editing
the parsed TOML and writing it back (a minimal writer below), so each case differs from a
valid file in exactly one respect.
"""

from __future__ import annotations

import copy
import math
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tomli_w import dumps as toml_dumps

from planner.errors import InputError, ProblemFileError
from planner.problem.catalog import safe_name
from planner.problem.files import (
    check_orbit_parameters,
    check_orbit_range,
    list_problems,
    load_problem,
    parse_problem,
    problem_from_data,
    problem_path,
    shown_source,
)

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
DATA = ROOT / "tests" / "data"
NAMED = sorted(p.stem for p in PROBLEMS.glob("*.toml"))


def base(name: str = "deploy") -> dict[str, Any]:
    return tomllib.loads((PROBLEMS / f"{name}.toml").read_text())


def parse(data: dict[str, Any], source: str = "mutated.toml"):
    return parse_problem(toml_dumps(data), source)


def test_writer_round_trip() -> None:
    for name in NAMED:
        data = base(name)
        assert tomllib.loads(toml_dumps(data)) == data
        assert parse(data).name == name


def edit(path: str, value: Any = None, delete: bool = False) -> Callable[[dict[str, Any]], None]:
    """An edit of the dotted key ``path`` (``delete`` removes it)."""

    def apply(data: dict[str, Any]) -> None:
        *tables, leaf = path.split(".")
        target = data
        for t in tables:
            target = target.setdefault(t, {})
        if delete:
            del target[leaf]
        else:
            target[leaf] = value

    return apply


def both(*edits: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    def apply(data: dict[str, Any]) -> None:
        for e in edits:
            e(data)

    return apply


# (case, problem, edit, key the error must name, words the message must contain)
CASES = [
    ("unknown key", "deploy", edit("bounds.tension_floor_N", 1.0), "bounds.tension_floor_N", "unknown"),
    ("unknown table", "deploy", edit("bound", {"x": 1}), "bound", "did you mean bounds"),
    ("unknown top-level key", "deploy", edit("version", 2), "version", "unknown key"),
    ("missing masses", "deploy", edit("formation.masses_kg", delete=True), "formation.masses_kg", "missing"),
    ("missing floor", "deploy", edit("bounds.tension_min_N", delete=True), "bounds.tension_min_N", "missing"),
    ("missing duration", "deploy", edit("horizon.duration_hill", delete=True), "horizon.duration_days",
     "duration_hill"),
    ("missing spin", "deploy", edit("formation.spin_rate_n", delete=True), "formation.spin_rate_n",
     "missing"),
    ("missing table", "deploy", edit("bounds", delete=True), "bounds", "missing"),
    ("missing name", "deploy", edit("name", delete=True), "name", "missing"),
    ("bool is not a number", "deploy", edit("formation.spin_rate_n", True), "formation.spin_rate_n",
     "boolean"),
    ("string is not a number", "deploy", edit("bounds.rate_max_mps", "4e-4"), "bounds.rate_max_mps",
     "string"),
    ("string in an array", "deploy", edit("formation.masses_kg", [100.0, "100", 100.0]),
     "formation.masses_kg[2]", "string"),
    ("float is not an integer", "deploy", edit("mesh.intervals", 30.5), "mesh.intervals", "integer"),
    ("number is not a boolean", "deploy", edit("final.taut_after_stop", 1), "final.taut_after_stop", "true"),
    ("string is not a boolean", "deploy", edit("mesh.hull_checks", "yes"), "mesh.hull_checks", "true"),
    ("margin is a boolean", "deploy", edit("mesh.tension_margin", 0.01), "mesh.tension_margin", "true"),
    ("table is not a number", "deploy", edit("formation.spin_rate_n", {"value": 1}), "formation.spin_rate_n",
     "table"),
    ("wrong array length", "deploy", edit("formation.initial_lengths_m", [1000.0, 1000.0]),
     "formation.initial_lengths_m", "3 values"),
    ("NaN", "deploy", edit("formation.initial_lengths_m", [1000.0, math.nan, 1000.0]),
     "formation.initial_lengths_m[2]", "not finite"),
    ("inf", "deploy", edit("bounds.rate_max_mps", math.inf), "bounds.rate_max_mps", "not finite"),
    ("negative mass", "deploy", edit("formation.masses_kg", [100.0, -1.0, 100.0]), "formation.masses_kg[2]",
     "positive"),
    ("zero mass", "deploy", edit("formation.masses_kg", [0.0, 100.0, 100.0]), "formation.masses_kg[1]",
     "positive"),
    ("zero length", "deploy", edit("formation.initial_lengths_m", [0.0, 1000.0, 1000.0]),
     "formation.initial_lengths_m[1]", "positive"),
    ("negative length bound", "deploy", edit("bounds.length_min_m", -900.0), "bounds.length_min_m",
     "positive"),
    ("zero duration", "deploy", edit("horizon.duration_hill", 0.0), "horizon.duration_hill", "positive"),
    ("negative duration", "deploy", edit("horizon.duration_hill", -2.0), "horizon.duration_hill", "positive"),
    ("negative floor", "deploy", edit("bounds.tension_min_N", -1e-9), "bounds.tension_min_N",
     "0 or a positive number"),
    ("triangle inequality, initial", "deploy",
     both(edit("formation.initial_lengths_m", [1000.0, 1000.0, 2100.0]), edit("bounds.triangle_margin", 0.0)),
     "formation.initial_lengths_m", "triangle inequality"),
    ("triangle margin, final", "deploy", edit("final.lengths_m", [2000.0, 1000.0, 1000.0]),
     "final.lengths_m", "margin 0.1"),
    ("length min > max", "deploy", edit("bounds.length_min_m", 3000.0), "bounds.length_min_m", "exceeds"),
    ("tension max <= min", "retrieve", edit("bounds.tension_max_N", 1e-9), "bounds.tension_max_N", "exceed"),
    ("duration min > max", "deploy-min-time", edit("horizon.duration_min_days", 200.0),
     "horizon.duration_min_days", "duration_max_hill"),
    ("duration guess outside bounds", "deploy-min-time", edit("horizon.duration_days", 500.0),
     "horizon.duration_days", "within"),
    ("duration bounds need free time", "deploy", edit("horizon.duration_min_days", 1.0),
     "horizon.duration_min_days", "free_final_time"),
    ("final length outside bounds", "deploy", edit("final.lengths_m", 2500.0), "final.lengths_m", "outside"),
    ("initial length outside bounds", "deploy", edit("bounds.length_min_m", 1200.0),
     "formation.initial_lengths_m", "outside"),
    ("initial rate above limit", "deploy", edit("formation.initial_rates_mps", [1e-3, 0.0, 0.0]),
     "formation.initial_rates_mps", "rate_max_mps"),
    ("final accel above limit", "deploy-min-time", edit("final.accels_mps2", 1e-8), "final.accels_mps2",
     "accel_max_mps2"),
    ("unknown orbit family", "deploy", edit("orbit.family", "dro"), "orbit.family", "halo"),
    ("parameter for l2", "bench-planar-deploy", edit("orbit.az_km", 1000.0), "orbit.az_km", "l2"),
    ("missing orbit parameter", "deploy", edit("orbit.az_km", delete=True), "orbit.az_km", "exactly one"),
    ("two orbit parameters", "deploy", edit("orbit.jacobi", 4.3), "orbit.jacobi", "only one"),
    ("az for a planar orbit", "deploy", edit("orbit.family", "lyapunov"), "orbit.az_km", "planar"),
    ("branch for vertical", "deploy", edit("orbit.family", "vertical"), "orbit.branch", "halo"),
    ("wrong unit suffix, duration", "deploy",
     both(edit("horizon.duration_hill", delete=True), edit("horizon.duration_hours", 48.0)),
     "horizon.duration_hours", "duration_days"),
    ("wrong unit suffix, spin", "deploy",
     both(edit("formation.spin_rate_n", delete=True), edit("formation.spin_rate_rpm", 1.0)),
     "formation.spin_rate_rpm", "spin_rate_radps"),
    ("wrong unit suffix, mass", "deploy",
     both(edit("formation.masses_kg", delete=True), edit("formation.masses_g", [1e5, 1e5, 1e5])),
     "formation.masses_g", "masses_kg"),
    ("wrong unit suffix, tension", "deploy", edit("bounds.tension_max_mN", 1.0), "bounds.tension_max_mN",
     "tension_max_N"),
    ("two spin units", "deploy", edit("formation.spin_rate_radps", 1e-5), "formation.spin_rate_radps",
     "only one"),
    ("normal and tilt", "deploy", edit("formation.normal", [0.0, 0.0, 1.0]), "formation.normal_tilt_deg",
     "not both"),
    ("zero normal", "bench-planar-deploy", edit("formation.normal", [0.0, 0.0, 0.0]), "formation.normal",
     "non-zero"),
    ("tether out of range", "deploy", edit("formation.tethers", [[2, 3], [3, 4], [1, 2]]),
     "formation.tethers", "1..3"),
    ("duplicate tether", "deploy", edit("formation.tethers", [[2, 3], [3, 2], [1, 2]]), "formation.tethers",
     "distinct"),
    ("name with a path", "deploy", edit("name", "../../etc"), "name", "[a-z0-9-]"),
    ("multi-line description", "deploy", edit("description", "a\nb"), "description", "one-line"),
    ("unknown reel law", "deploy", edit("guess.law", "__import__('os')"), "guess.law", "cosine"),
    ("solver option bool", "deploy", edit("solver.options.warm_start_init_point", True),
     "solver.options.warm_start_init_point", "string, integer or float"),
    ("solver option table", "deploy", edit("solver.options.nested", {"a": 1}), "solver.options.nested",
     "string, integer or float"),
    ("thrust bound without thrust", "bench-planar-deploy", edit("bounds.usk_max_mps2", 1e-9),
     "bounds.usk_max_mps2", "station_keeping"),
    ("final-time weight, fixed time", "deploy", edit("objective.final_time", 1.0), "objective.final_time",
     "free_final_time"),
    ("station-keeping weight without it", "bench-planar-deploy", edit("objective.station_keeping", 1.0),
     "objective.station_keeping", "station_keeping"),
    ("periods for l2", "bench-planar-deploy",
     both(edit("horizon.duration_hill", delete=True), edit("horizon.duration_periods", 1.0)),
     "horizon.duration_periods", "periodic"),
    ("units table", "deploy", edit("units.mu_E_m3ps2", -4.0e14), "units.mu_E_m3ps2", "positive"),
    ("integer too large", "deploy", edit("formation.spin_rate_n", 10**400), "formation.spin_rate_n",
     "too large"),
    ("untethered satellite", "deploy",
     both(edit("formation.masses_kg", [100.0] * 4), edit("formation.tethers", [[2, 3], [3, 1], [1, 2]])),
     "formation.tethers", "satellite 4"),
    ("solver tolerance", "deploy", edit("solver.options.tol", -1.0), "solver.options.tol",
     "a number in (0, 1]"),
    ("solver iterations", "deploy", edit("solver.options.max_iter", 1.5), "solver.options.max_iter",
     "integer"),
    ("solver linear solver", "deploy", edit("solver.options.linear_solver", "gauss"),
     "solver.options.linear_solver", "mumps"),
]


@pytest.mark.parametrize(("case", "problem", "change", "key", "words"), CASES, ids=[c[0] for c in CASES])
def test_malformed_input_names_its_key(case: str, problem: str, change, key: str, words: str) -> None:
    data = copy.deepcopy(base(problem))
    change(data)
    with pytest.raises(ProblemFileError) as info:
        parse(data, "bad.toml")
    err = info.value
    assert err.key == key, str(err)
    assert err.path == "bad.toml"
    message = str(err)
    assert message.startswith(f"bad.toml: {key}: ")
    assert "\n" not in message
    assert words in message, message


def test_mesh_check_point_options() -> None:
    data = copy.deepcopy(base("deploy"))
    assert not parse(data).mesh.hull_checks and parse(data).mesh.check_points == 1
    data["mesh"].update(hull_checks=True, check_points=3)
    mesh = parse(data).mesh
    assert mesh.hull_checks and mesh.check_points == 3
    assert mesh.tension_margin and not parse({**data, "mesh": {"tension_margin": False}}).mesh.tension_margin


def test_toml_syntax_error_has_line_number() -> None:
    text = (PROBLEMS / "deploy.toml").read_text().replace("spin_rate_n = 16.0", "spin_rate_n 16.0")
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("spin_rate_n 16.0"))
    with pytest.raises(ProblemFileError) as info:
        parse_problem(text, "deploy.toml")
    assert info.value.key == f"line {line}"
    assert "invalid TOML" in str(info.value) and "\n" not in str(info.value)


def test_minimal_file_gets_defaults() -> None:
    p = load_problem(str(DATA / "minimal.toml"))
    assert p.formation.tethers == ((1, 2), (2, 0), (0, 1))  # tether k opposite satellite k, 0-based
    assert p.formation.initial_rates_mps == (0.0, 0.0, 0.0)
    assert p.formation.normal == (0.0, 0.0, 1.0)
    assert p.orbit.family == "l2" and p.mesh.intervals == 40 and p.guess.law == "cosine"
    assert p.scales.length_ref_m == 1000.0  # mean initial length
    assert p.scales.time_ref_s == pytest.approx(p.units.time_s, rel=1e-15)
    assert p.horizon.duration_s == pytest.approx(p.units.time_s, rel=1e-15)  # duration_hill = 1
    assert p.formation.spin_rate_radps == pytest.approx(11.0 * p.units.n_radps, rel=1e-15)
    assert p.bounds.length_min_m == (900.0,) * 3  # a scalar bound is broadcast per tether


def test_units_table_and_unit_conversions() -> None:
    data = base("deploy-min-time")
    data["units"] = {"mu_E_m3ps2": 4.0350e14}
    p = parse(data)
    assert p.units.mu_m3ps2 == 4.0350e14
    assert p.horizon.duration_s == 60.0 * 86400.0
    assert p.horizon.duration_min_s == 86400.0
    assert p.horizon.duration_max_s == pytest.approx(2.0 / p.units.n_radps, rel=1e-15)


def test_python_in_strings_is_never_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    text = (DATA / "code-in-string.toml").read_text("utf-8")
    p = parse_problem(text.split("[solver.options]")[0], "code-in-string.toml")
    assert p.description == "__import__('os').system('touch tetherplan-pwned')"
    with pytest.raises(ProblemFileError) as info:  # a solver option's value is checked, never run
        load_problem(str(DATA / "code-in-string.toml"))
    assert info.value.key == "solver.options.mu_strategy"
    with pytest.raises(ProblemFileError) as info:
        load_problem(str(DATA / "code-injection.toml"))
    assert info.value.key == "guess.law"
    assert not (tmp_path / "tetherplan-pwned").exists()


def test_names_and_paths() -> None:
    assert load_problem("deploy").name == "deploy"
    assert load_problem(str(PROBLEMS / "deploy.toml")).name == "deploy"
    with pytest.raises(InputError, match="unknown problem"):
        load_problem("no-such-problem")
    with pytest.raises(InputError, match="neither a problem file nor a problem name"):
        load_problem("Bad Name!")
    with pytest.raises(ProblemFileError, match="cannot be read"):
        load_problem("missing/file.toml")
    assert [n for n, _ in list_problems()] == NAMED


def test_shown_source_is_a_name_or_a_relative_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A named maneuver is recorded by its name wherever it is installed (never a site-packages path).
    assert shown_source(problem_path("deploy")) == "deploy"
    assert shown_source(load_problem("deploy").source) == "deploy"
    copy_ = tmp_path / "work" / "deploy.toml"  # a user's edited copy keeps its path
    copy_.parent.mkdir()
    copy_.write_text(Path(problem_path("deploy")).read_text())
    monkeypatch.chdir(tmp_path)
    assert shown_source(str(copy_)) == str(Path("work") / "deploy.toml")
    assert shown_source("work/deploy.toml") == "work/deploy.toml"
    monkeypatch.chdir(copy_.parent)
    assert shown_source(str(tmp_path / "elsewhere" / "my.toml")) == str(Path("..") / "elsewhere" / "my.toml")
    assert shown_source("<string>") == "<string>"


def test_problem_from_data_validates_like_the_text() -> None:
    text = Path(problem_path("reshape")).read_text()
    data = tomllib.loads(text)
    assert problem_from_data(data, "reshape.toml") == parse_problem(text, "reshape.toml")
    data["bounds"]["tension_min_N"] = -1.0
    with pytest.raises(ProblemFileError, match="bounds.tension_min_N"):
        problem_from_data(data, "reshape.toml")
    assert data["bounds"]["tension_min_N"] == -1.0  # not consumed


def test_binary_file_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ProblemFileError, match="UTF-8"):
        load_problem(str(path))


def test_parsing_is_fast() -> None:
    texts = [(PROBLEMS / f"{n}.toml").read_text() for n in NAMED]
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for text in texts:
            parse_problem(text, "x.toml")
        best = min(best, (time.perf_counter() - start) / len(texts))
    assert best < 0.05  # the brief's budget per file; measured ~1 ms


def test_orbit_range_checked_on_request() -> None:
    data = base("deploy")
    data["orbit"]["az_km"] = 5.0e6  # far beyond the halo family (ends near 1.1e6 km)
    text = toml_dumps(data)
    assert parse_problem(text, "far.toml").orbit.value == 5.0e6  # plain parsing does not solve orbits
    with pytest.raises(ProblemFileError) as info:
        parse_problem(text, "far.toml", check_orbit=True)
    assert info.value.key == "orbit.az_km" and "\n" not in str(info.value)
    load_problem("deploy", check_orbit=True)
    start = time.perf_counter()
    load_problem("deploy", check_orbit=True)
    assert time.perf_counter() - start < 0.05  # cached: no orbit solve the second time


@pytest.mark.parametrize(("family", "parameter", "value", "inside"), [
    ("halo", "az_km", 5.0e6, False), ("halo", "ax_km", 5.0e6, False), ("halo", "jacobi", 20.0, False),
    ("lyapunov", "ax_km", 9.0e6, False), ("halo", "az_km", 120000.0, True),
    ("lyapunov", "ax_km", 300000.0, True),
    ("vertical", "az_km", 9.0e6, True),  # the vertical family grows without bound (orbits module docstring)
])
def test_the_tabulated_range_check_agrees_with_the_orbit_solver(family: str, parameter: str, value: float,
                                                               inside: bool) -> None:
    # The range check from the family tables against the check that computes the orbit itself:
    # the same verdict and the same message, for values outside and inside a family.
    data = base("deploy")
    data["orbit"] = {"family": family, parameter: value}
    problem = parse_problem(toml_dumps(data), "orbit.toml")
    outcomes = []
    for check in (check_orbit_range, check_orbit_parameters):
        try:
            check(problem)
            outcomes.append(None)
        except ProblemFileError as exc:
            outcomes.append((exc.key, str(exc)))
    assert outcomes[0] == outcomes[1]
    assert (outcomes[0] is None) == inside


def test_duration_in_periods_uses_the_orbit() -> None:
    data = base("halo-hold")
    del data["horizon"]["duration_days"]
    data["horizon"]["duration_periods"] = 1.0
    p = parse(data)
    # halo-hold.toml states one period as 179.0993 d (4 decimals); the solver's period must agree.
    assert p.horizon.duration_periods == 1.0
    assert p.horizon.duration_s / 86400.0 == pytest.approx(179.0993, abs=1e-4)


@pytest.mark.parametrize(("text", "expected"), [
    ("../../etc/passwd", "passwd"), ("a/b\\c", "c"), ("Deploy Fast!", "deploy-fast"), ("", "problem"),
    ("..", "problem"), ("/", "problem"), ("deploy.toml", "deploy"), ("-x-", "x"), ("a" * 100, "a" * 64),
])
def test_safe_name_examples(text: str, expected: str) -> None:
    assert safe_name(text) == expected


@given(st.text(max_size=200))
def test_safe_name_never_leaves_the_output_directory(text: str) -> None:
    name = safe_name(text)
    out = Path("/results")
    assert (out / name).parent == out and name not in ("", ".", "..")
    assert len(name) <= 64 and name[0] != "-" and set(name) <= set("abcdefghijklmnopqrstuvwxyz0123456789-")


# -- property tests: malformed inputs generated from the valid files -------------------------------

BASES = {name: base(name) for name in NAMED}
POSITIVE_ONLY = {"masses_kg", "initial_lengths_m", "length_min_m", "length_max_m", "tension_max_N",
                 "rate_max_mps", "accel_max_mps2", "cm_box_km", "usk_max_mps2", "az_km", "ax_km",
                 "length_ref_m", "time_ref_s", "usk_ref_mps2", "intervals", "degree", "lengths_m",
                 "duration_days", "duration_s", "duration_hill", "duration_min_days", "duration_max_hill"}
NONNEGATIVE = {"tension_min_N", "libration", "spin_deviation", "station_keeping", "reel_effort",
               "final_time", "triangle_margin"}
DURATION_KEYS = ("duration_days", "duration_s", "duration_hill", "duration_periods")
REQUIRED = [("name",), ("description",), ("formation",), ("horizon",), ("bounds",),
            ("formation", "masses_kg"), ("formation", "initial_lengths_m"), ("bounds", "tension_min_N"),
            ("bounds", "length_min_m"), ("bounds", "length_max_m")]


def leaves(data: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Dotted paths of every non-table value outside [solver.options]."""
    out = []
    for k, v in data.items():
        if isinstance(v, dict):
            if prefix + (k,) != ("solver", "options"):
                out.extend(leaves(v, prefix + (k,)))
        else:
            out.append(prefix + (k,))
    return out


def required_paths(data: dict[str, Any]) -> list[tuple[str, ...]]:
    found = [p for p in REQUIRED if p[0] in data and (len(p) == 1 or p[1] in data[p[0]])]
    found += [("formation", k) for k in data["formation"] if k in ("spin_rate_n", "spin_rate_radps")]
    found += [("horizon", k) for k in data["horizon"] if k in DURATION_KEYS]
    found += [("orbit", k) for k in data.get("orbit", {}) if k in ("ax_km", "az_km", "jacobi")]
    return found


def get(data: dict[str, Any], path: tuple[str, ...]) -> Any:
    for k in path:
        data = data[k]
    return data


def put(data: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    get(data, path[:-1])[path[-1]] = value


@st.composite
def malformed(draw: st.DrawFn) -> tuple[dict[str, Any], str, str]:
    """A valid problem with one defect: (data, dotted key the error must name, word it must show)."""
    data = copy.deepcopy(BASES[draw(st.sampled_from(NAMED))])
    kind = draw(st.sampled_from(["drop", "unknown", "nan", "negative", "wrong-type"]))
    if kind == "drop":
        path = draw(st.sampled_from(required_paths(data)))
        del get(data, path[:-1])[path[-1]]
        return data, ".".join(path[:-1]), path[-1]
    if kind == "unknown":
        tables = [()] + [(k,) for k, v in data.items() if isinstance(v, dict)]
        table = draw(st.sampled_from(tables))
        key = "x_" + draw(st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10))
        put(data, table + (key,), draw(st.sampled_from([1, 2.5, "text", True, [1, 2]])))
        return data, ".".join(table + (key,)), key
    numeric = [p for p in leaves(data) if isinstance(get(data, p), int | float | list)
               and not isinstance(get(data, p), bool)]
    if kind == "negative":
        numeric = [p for p in numeric if p[-1] in POSITIVE_ONLY | NONNEGATIVE]
    path = draw(st.sampled_from(numeric))
    value = get(data, path)
    if kind == "nan":
        bad: Any = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif kind == "wrong-type":
        bad = draw(st.sampled_from(["12", True, {"a": 1}]))
    elif path[-1] in ("intervals", "degree"):
        bad = draw(st.integers(-100, 0))
    elif path[-1] in NONNEGATIVE:
        bad = -draw(st.floats(min_value=1e-6, max_value=1e6))
    else:
        bad = -draw(st.floats(min_value=0.0, max_value=1e6))  # -0.0 included: zero is not positive
    if isinstance(value, list) and kind != "wrong-type":
        index = draw(st.integers(0, len(value) - 1))
        value[index] = bad
        return data, ".".join(path), ".".join(path)
    put(data, path, bad)
    return data, ".".join(path), ".".join(path)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(malformed())
def test_malformed_variants_raise_one_line_naming_the_key(case: tuple[dict[str, Any], str, str]) -> None:
    data, table_or_key, word = case
    with pytest.raises(ProblemFileError) as info:
        parse(data, "variant.toml")
    message = str(info.value)
    assert "\n" not in message and message.startswith("variant.toml: ")
    assert info.value.key.startswith(table_or_key), message
    assert word in message, message


@pytest.mark.parametrize("scale", [1e300, 1e-300, 5e-324])
def test_huge_and_tiny_normals_are_normalised(scale: float) -> None:
    # A normal [1, 1, 0] at any scale is the unit vector [1, 1, 0] / sqrt(2) (exact up to rounding).
    data = base("deploy")
    data["formation"].pop("normal_tilt_deg", None)
    data["formation"].pop("normal_azimuth_deg", None)
    data["formation"]["normal"] = [scale, scale, 0.0]
    normal = parse_problem(toml_dumps(data), "n.toml").formation.normal
    assert normal == pytest.approx((2 ** -0.5, 2 ** -0.5, 0.0), rel=1e-15)


@pytest.mark.parametrize("char", ["\x00", "\t", "\x1b", "\u2028", "\u2029", "\u202e", "\x85"])
def test_control_characters_are_refused_in_strings(char: str) -> None:
    data = base("deploy")
    data["description"] = f"one{char}two"
    with pytest.raises(ProblemFileError) as info:
        parse_problem(toml_dumps(data), "c.toml")
    assert info.value.key == "description" and f"U+{ord(char):04X}" in info.value.expected


def test_a_long_key_is_cut_in_the_message() -> None:
    data = base("deploy")
    data["bounds"]["x" * 100_000] = 1.0
    with pytest.raises(ProblemFileError) as info:
        parse_problem(toml_dumps(data), "k.toml")
    assert len(info.value.key) == 100_007 and len(str(info.value)) < 400
