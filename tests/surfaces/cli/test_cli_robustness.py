"""Adversarial problem files end to end through the CLI (input validation and safety).

Every file in ``tests/data/adversarial/`` (plus a missing file and an oversized one made here)
must make ``tetherplan check FILE`` and ``tetherplan solve FILE --out DIR`` exit 2 with exactly
one line on stderr, within a second, writing nothing (neither in DIR nor in the working
directory), and the line must name the file and the offending key. The CLI runs in-process
(``planner.surfaces.cli.main``) for speed, plus a few real processes of the installed console
script. Known gaps are ``xfail(strict=True)`` with the observed behaviour as the reason, so a
fix turns them into failures that ask for the marker to go.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.surfaces.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[3]
CORPUS = ROOT / "tests" / "data" / "adversarial"
FILES = sorted(p.name for p in CORPUS.iterdir())

TIME_LIMIT_S = 1.0
"""Bad input is reported within a second of CPU time (measured in-process, imports done first)."""

PROCESS_TIME_LIMIT_S = 20.0
"""Bound for a real process, which also pays interpreter start-up and the imports: 0.5-0.8 s for
``check`` on the idle 2-core machine, but 9 s for ``solve`` (it imports CasADi, SciPy and
Matplotlib first) measured with a load average of 11. The one-second rule is measured in-process;
this bound only catches a hang."""

SLOW_GAP_TIMEOUT_S = 20.0
"""Timeout of a known slow failure: long enough for a fixed version to answer, far shorter than
the failing behaviour (a solve of about a minute)."""

ESCAPES = (Path("/tmp/tetherplan-escape"), Path("/tmp/tetherplan-pwned"), Path("/tmp/escaped"))
"""Paths the adversarial files try to reach (an output folder, a file touched by injected code)."""

# The key (or "file" / "line N") each error must name after the file's path.
EXPECTED_KEY: dict[str, str | None] = {
    "a-directory.toml": "file",
    "binary-garbage.toml": "file",
    "deeply-nested-arrays.toml": None,
    "deeply-nested-inline.toml": None,
    "deeply-nested-tables.toml": "t0",
    "degenerate-triangle.toml": "formation.initial_lengths_m",
    "duration-negative.toml": "horizon.duration_days",
    "duration-zero.toml": "horizon.duration_hill",
    "empty.toml": "name",
    "final-length-outside-bounds.toml": "final.lengths_m",
    "final-rate-over-limit.toml": "final.rates_mps",
    "huge-duration.toml": "horizon.duration_days",
    "huge-float-mass.toml": "formation.masses_kg[1]",
    "huge-integer-intervals.toml": "mesh.intervals",
    "huge-intervals.toml": "mesh.intervals",
    "inf-length.toml": "formation.initial_lengths_m[1]",
    "initial-length-outside-bounds.toml": "formation.initial_lengths_m",
    "latin1-name.toml": "file",
    "min-above-max-length.toml": "bounds.length_min_m",
    "missing-bounds.toml": "bounds",
    "missing-duration.toml": "horizon.duration",
    "missing-formation.toml": "formation",
    "missing-horizon.toml": "horizon",
    "missing-masses.toml": "formation.masses_kg",
    "missing-name.toml": "name",
    "missing-spin.toml": "formation.spin_rate",
    "missing-tension-floor.toml": "bounds.tension_min_N",
    "multiline-description.toml": "description",
    "name-absolute-path.toml": "name",
    "name-backslashes.toml": "name",
    "name-dotdot.toml": "name",
    "name-path-traversal.toml": "name",
    "name-shell.toml": "name",
    "name-unicode.toml": "name",
    "nan-spin-rate.toml": "formation.spin_rate_n",
    "nan-tension-floor.toml": "bounds.tension_min_N",
    "neg-inf-duration.toml": "horizon.duration_hill",
    "negative-length-bound.toml": "bounds.length_min_m",
    "negative-mass.toml": "formation.masses_kg[2]",
    "negative-mu.toml": "units.mu_E_m3ps2",
    "negative-tension-floor.toml": "bounds.tension_min_N",
    "negative-weight.toml": "objective.libration",
    "normal-zero-vector.toml": "formation.normal",
    "nul-bytes.toml": "line 7",
    "one-satellite.toml": "formation.masses_kg",
    "orbit-amplitude-negative.toml": "orbit.az_km",
    "orbit-amplitude-out-of-range.toml": "orbit.az_km",
    "orbit-lyapunov-with-az.toml": "orbit.az_km",
    "orbit-start-phase-out-of-range.toml": "orbit.start_phase",
    "output-dir-key.toml": "output",
    "output-path-in-top.toml": "out",
    "python-code-backend.toml": "solver.backend",
    "python-code-family.toml": "orbit.family",
    "python-code-key.toml": "__class__",
    "python-code-law.toml": "guess.law",
    "syntax-duplicate-key.toml": "line 9",
    "syntax-missing-value.toml": "line 8",
    "syntax-python-dict.toml": "line 19",
    "syntax-unclosed-table.toml": "line 10",
    "syntax-unterminated-string.toml": "line 2",
    "tension-ceiling-below-floor.toml": "bounds.tension_max_N",
    "tether-index-out-of-range.toml": "formation.tethers",
    "tether-self-loop.toml": "formation.tethers",
    "triangle-inequality.toml": "formation.initial_lengths_m",
    "type-formation-array-of-tables.toml": "formation",
    "type-intervals-float.toml": "mesh.intervals",
    "type-lengths-string.toml": "formation.initial_lengths_m",
    "type-mass-strings.toml": "formation.masses_kg[1]",
    "type-name-integer.toml": "name",
    "type-solver-option-table.toml": "solver.options.max_iter",
    "type-spin-boolean.toml": "formation.spin_rate_n",
    "unicode-key.toml": "formation.mässe_kg",
    "unit-suffix-duration-hours.toml": "horizon.duration_hours",
    "unit-suffix-length-km.toml": "formation.initial_lengths_km",
    "unit-suffix-spin-rpm.toml": "formation.spin_rate_rpm",
    "unit-suffix-tension-mN.toml": "bounds.tension_min_mN",
    "unknown-orbit-family.toml": "orbit.family",
    "unknown-section.toml": "thrusters",
    "unknown-top-level-key.toml": "colour",
    "utf16-encoded.toml": "file",
    "very-long-description.toml": "formation.masses_kg[1]",
    "very-long-name.toml": "name",
    "whitespace-only.toml": "name",
    "zero-length.toml": "formation.initial_lengths_m[2]",
    "zero-mass.toml": "formation.masses_kg[3]",
    "solver-option-output-file.toml": "solver.options.output_file",
    "solver-option-file-name.toml": "solver.options.option_file_name",
    "solver-option-print-level.toml": "solver.options.print_level",
    "solver-option-unknown.toml": "solver.options.no_such_option",
    "solver-option-bad-choice.toml": "solver.options.mu_strategy",
    "solver-option-huge-integer.toml": "solver.options.max_iter",
    "fatrop-option-file.toml": "solver.options.output_file",
    "huge-integer-literal.toml": "file",
    "huge-integer-mass.toml": "formation.masses_kg[1]",
    "subnormal-mass.toml": "formation.masses_kg[1]",
    "huge-length.toml": "formation.initial_lengths_m[1]",
    "huge-spin.toml": "formation.spin_rate_n",
    "subnormal-spin.toml": "formation.spin_rate_radps",
    "subnormal-length-ref.toml": "scales.length_ref_m",
    "subnormal-duration.toml": "horizon.duration_s",
    "description-line-separator.toml": "description",
    "description-nul-escape.toml": "description",
    "description-escape-sequence.toml": "description",
    "very-long-key.toml": "bounds.k",
    "three-satellites-two-tethers.toml": "formation.tethers",
    "tension-floor-huge.toml": "bounds.tension_min_N",
    "mu-subnormal.toml": "units.mu_E_m3ps2",
}

GAPS: dict[tuple[str, str], str] = {}
"""Observed failures of the exit-2 contract (routed to the loader's owner)."""

NAMING_GAPS: dict[tuple[str, str], str] = {}
"""Errors with exit 2 and one line that do not name the file and the key."""

SLOW_FAILURES: set[tuple[str, str]] = set()
"""Gaps that take long to fail: run as a real process with a timeout instead of in-process."""


def _mark(gaps: dict[tuple[str, str], str], command: str, name: str) -> list[pytest.MarkDecorator]:
    reason = gaps.get((command, name))
    return [pytest.mark.xfail(strict=True, reason=reason)] if reason else []


def _cases(gaps: dict[tuple[str, str], str]) -> list[object]:
    return [pytest.param(c, f, id=f"{c}-{f}", marks=_mark(gaps, c, f))
            for f in FILES for c in ("check", "solve")]


def run_cli(argv: list[str]) -> tuple[int, str, str, float]:
    """Run the CLI in-process; exit code, stdout, stderr and the CPU time it took (the work the command
    does, not what other jobs on the machine take from it: wall time flaked at a load average of 15)."""
    build_parser()  # import every sub-command first: the timing below is the command itself
    out, err = io.StringIO(), io.StringIO()
    start = time.process_time()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue(), time.process_time() - start


def _argv(command: str, path: str, out: Path) -> list[str]:
    return ["check", path] if command == "check" else ["solve", path, "--out", str(out), "--quiet"]


def _run_process(argv: list[str], cwd: Path, timeout: float) -> tuple[int | None, str, str, float]:
    exe = shutil.which("tetherplan") or sys.executable
    prefix = [exe] if exe != sys.executable else [exe, "-m", "planner"]
    start = time.perf_counter()
    try:
        proc = subprocess.run(prefix + argv, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired as exc:
        return None, str(exc.stdout or ""), str(exc.stderr or ""), time.perf_counter() - start
    return proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - start


def assert_rejected(code: int | None, out: str, err: str, elapsed: float, limit: float,
                    workdir: Path) -> None:
    assert code == 2, f"exit code {code}, stderr {err[-300:]!r}"
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err[-300:])
    assert err.startswith("tetherplan: error: "), repr(err[-300:])
    assert "Traceback" not in err
    assert elapsed < limit, f"took {elapsed:.2f} s"
    assert sorted(os.listdir(workdir)) == [], "something was written"
    for path in ESCAPES:
        assert not path.exists(), f"{path} was created"


@pytest.mark.parametrize(("command", "name"), _cases(GAPS))
def test_adversarial_file_is_rejected_in_one_line(command: str, name: str, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    path = str(CORPUS / name)
    monkeypatch.chdir(tmp_path)  # a default output folder (tetherplan-out/NAME) would land here
    argv = _argv(command, path, tmp_path / "out")
    if (command, name) in SLOW_FAILURES:
        code, out, err, elapsed = _run_process(argv, tmp_path, timeout=SLOW_GAP_TIMEOUT_S)
        assert_rejected(code, out, err, elapsed, SLOW_GAP_TIMEOUT_S, tmp_path)
        return
    code, out, err, elapsed = run_cli(argv)
    assert_rejected(code, out, err, elapsed, TIME_LIMIT_S, tmp_path)


@pytest.mark.parametrize(("command", "name"), [p for p in _cases({**GAPS, **NAMING_GAPS})
                                               if (p.values[0], p.values[1]) not in GAPS])
def test_error_names_the_file_and_the_key(command: str, name: str, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    path = str(CORPUS / name)
    monkeypatch.chdir(tmp_path)
    code, _, err, _ = run_cli(_argv(command, path, tmp_path / "out"))
    assert code == 2
    key = EXPECTED_KEY[name]
    assert err.startswith(f"tetherplan: error: {path}: " + (key or "")), err


def test_every_corpus_file_has_an_expected_key() -> None:
    assert sorted(EXPECTED_KEY) == FILES
    assert len(FILES) >= 40


@pytest.mark.parametrize("command", ["check", "solve"])
def test_missing_and_oversized_files(command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.problem.reader import MAX_FILE_BYTES

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    big = tmp_path / "oversized.toml"
    big.write_text("# padding\n" * (MAX_FILE_BYTES // 10 + 1))
    for path, key in ((tmp_path / "no-such-dir" / "problem.toml", "file"), (big, "file")):
        code, out, err, elapsed = run_cli(_argv(command, str(path), work / "out"))
        assert_rejected(code, out, err, elapsed, TIME_LIMIT_S, work)
        assert err.startswith(f"tetherplan: error: {path}: {key}: ")


def test_injected_code_never_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The strings that look like Python are reported back as values, not evaluated."""
    monkeypatch.chdir(tmp_path)
    for name in ("python-code-law.toml", "python-code-backend.toml", "python-code-family.toml"):
        code, _, err, _ = run_cli(["check", str(CORPUS / name)])
        assert code == 2 and ("__import__" in err or "eval(" in err or "exec(" in err)
    assert not Path("/tmp/tetherplan-pwned").exists() and os.listdir(tmp_path) == []


@pytest.mark.slow
@pytest.mark.parametrize(("command", "name"), [
    ("check", "binary-garbage.toml"), ("solve", "name-path-traversal.toml"), ("solve", "output-dir-key.toml"),
    ("check", "deeply-nested-arrays.toml"),
])
def test_as_a_real_process(command: str, name: str, tmp_path: Path) -> None:
    argv = _argv(command, str(CORPUS / name), tmp_path / "out")
    code, out, err, elapsed = _run_process(argv, tmp_path, timeout=60)
    assert_rejected(code, out, err, elapsed, PROCESS_TIME_LIMIT_S, tmp_path)
