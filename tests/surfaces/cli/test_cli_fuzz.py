"""Fuzzing ``check`` and ``solve`` with mutated valid problem files (hypothesis).

Every input, however mangled, must end in one of the documented ways: exit 0, 1 or 2; for 2
exactly one line on stderr; never a traceback; nothing written outside ``--out``; and in
``--out`` either nothing of a result set or a complete one (``summary.json`` with every file it
lists, no temporary file). The mutations replace, delete, add or misspell keys of two valid
files with values drawn from the edges of each type (NaN, infinities, subnormal and huge
floats, integers of many digits, control characters, nested arrays and tables).

With ``TETHERPLAN_FUZZ_LOG=FILE`` every example appends one JSON line (command, exit code,
stderr lines, seconds) to ``FILE``: the figures of ``results/robustness.md`` come from there.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tomli_w import dumps

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
BASES = {"minimal": ROOT / "tests" / "data" / "minimal.toml",
         "bench-planar-deploy": ROOT / "problems" / "bench-planar-deploy.toml"}
ESCAPES = (Path("/tmp/tetherplan-escape"), Path("/tmp/tetherplan-pwned"))

FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(
    [0.0, -0.0, 5e-324, 1e-310, 1e-300, 1e300, 1.7976931348623157e308, -1.0, 1e-9, 1e9]))
INTEGERS = st.one_of(st.integers(-10, 10**6), st.sampled_from([0, -1, 2**63, 10**400]))
STRINGS = st.one_of(st.text(max_size=20), st.sampled_from(
    ["", "\x00", "a\u2028b", "\x1b[31m", "../../etc/passwd", "/tmp/tetherplan-escape", "x" * 5000]))
SCALARS = st.one_of(FLOATS, INTEGERS, STRINGS, st.booleans())
KEYS = st.text("abcxyz_", min_size=1, max_size=6)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(KEYS, inner, max_size=3)),
                      max_leaves=6)


def _paths(data: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for k, v in data.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out += _paths(v, (*prefix, k))
    return out


@st.composite
def mutated(draw: st.DrawFn) -> tuple[str, str]:
    """The TOML text of a valid problem file with one to three mutations, and the base's name."""
    name = draw(st.sampled_from(sorted(BASES)))
    data = tomllib.loads(BASES[name].read_text("utf-8"))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        parent = data
        for part in path[:-1]:
            parent = parent[part]
        kind = draw(st.sampled_from(["replace", "replace", "delete", "add", "misspell", "scale", "perturb",
                                     "perturb"]))
        if kind == "replace":
            parent[path[-1]] = draw(VALUES)
        elif kind == "delete":
            del parent[path[-1]]
        elif kind == "add":
            parent[draw(st.text(min_size=1, max_size=12))] = draw(VALUES)
        elif kind == "misspell":
            key = path[-1]
            cut = draw(st.integers(0, max(len(key) - 1, 0)))
            parent[key[:cut] + key[cut + 1:] or "x"] = parent.pop(key)
        elif isinstance(parent[path[-1]], int | float) and not isinstance(parent[path[-1]], bool):
            factors = ([0.0, -1.0, 1e-300, 1e300, 1e3, 1e-3] if kind == "scale"
                       else [0.5, 0.8, 0.95, 1.05, 1.25, 2.0])  # perturb: mostly still a valid file
            parent[path[-1]] = parent[path[-1]] * draw(st.sampled_from(factors))
    return dumps(data), name


def _log(record: dict[str, Any]) -> None:
    target = os.environ.get("TETHERPLAN_FUZZ_LOG")
    if target:
        with open(target, "a", encoding="utf-8") as stream:
            stream.write(json.dumps(record) + "\n")


def _run(argv: list[str]) -> tuple[int, str, str, float]:
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse; never expected here
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue(), time.perf_counter() - start


def _assert_outcome(code: int, err: str) -> None:
    assert code in (0, 1, 2), (code, err[-500:])
    assert "Traceback" not in err, err[-2000:]
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("tetherplan: error: "), repr(err[-500:])
    for path in ESCAPES:
        assert not path.exists(), f"{path} was created"


def _assert_complete_or_empty(out: Path) -> None:
    if not out.exists():
        return
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert not [n for n in names if ".tmp" in n or "/.tetherplan-" in f"/{n}"], names
    if not names:
        return
    summary = json.loads((out / "summary.json").read_text("utf-8"))  # a set has its summary ...
    assert sorted(summary["files"]) == names  # ... and exactly the files it lists


EXAMPLES = int(os.environ.get("TETHERPLAN_FUZZ_EXAMPLES", "0"))
"""More examples than the defaults (40 for check, 12 for solve) when set."""

SETTINGS = settings(max_examples=EXAMPLES or 40, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@SETTINGS
@given(case=mutated())
def test_check_of_a_mutated_file(case: tuple[str, str]) -> None:
    text, base = case
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
        Path("p.toml").write_text(text, "utf-8")
        code, _, err, elapsed = _run(["check", "p.toml"])
        _log({"command": "check", "base": base, "code": code, "stderr_lines": err.count("\n"), "s": elapsed})
        _assert_outcome(code, err)
        assert sorted(os.listdir(".")) == ["p.toml"]


@pytest.mark.slow
@settings(SETTINGS, max_examples=EXAMPLES or 12)
@given(case=mutated())
def test_solve_of_a_mutated_file(case: tuple[str, str]) -> None:
    text, base = case
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
        Path("p.toml").write_text(text, "utf-8")
        code, _, err, elapsed = _run(["solve", "p.toml", "--max-refinements", "0", "--intervals", "4",
                                      "--time-limit-s", "60", "--out", "out", "--quiet"])
        _log({"command": "solve", "base": base, "code": code, "stderr_lines": err.count("\n"), "s": elapsed})
        _assert_outcome(code, err)
        assert set(os.listdir(".")) <= {"p.toml", "out"}
        _assert_complete_or_empty(Path("out"))
