"""Hardening of the command line: reads, arguments, outputs, warm starts, signals and the cache.

Each test reproduces a way a hostile or unlucky input made the CLI write a traceback, hang,
touch a file outside ``--out`` or leave a partial result set, and checks the one-line refusal
(exit 2 for an input the user can change, 1 for a failure while writing). Real processes where
the behaviour depends on the process (signals, FIFOs, concurrent runs, a full disk).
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

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "tests" / "data"
MINIMAL = DATA / "minimal.toml"
SWEEP = DATA / "sweep-interrupt.toml"

READ_LIMIT_S = 5.0
"""A refused read must answer at once; the bound is loose for a loaded 2-core machine (a hang
would reach the timeout)."""


def run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def process(argv: list[str], cwd: Path, timeout: float = 60.0, **kwargs: object) -> subprocess.CompletedProcess:
    exe = shutil.which("tetherplan")
    prefix = [exe] if exe else [sys.executable, "-m", "planner"]
    return subprocess.run(prefix + argv, capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          **kwargs)  # type: ignore[call-overload]


def one_line_refusal(code: int, err: str, *words: str, exit_code: int = 2) -> None:
    assert code == exit_code, err
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err[-300:])
    assert "Traceback" not in err
    for word in words:
        assert word in err, err


# -- bounded reads ------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["check", "solve"])
def test_a_fifo_is_refused_without_waiting(command: str, tmp_path: Path) -> None:
    fifo = tmp_path / "problem.toml"
    os.mkfifo(fifo)
    start = time.perf_counter()
    proc = process([command, str(fifo), "--out", str(tmp_path / "out")] if command == "solve"
                   else [command, str(fifo)], tmp_path, timeout=30.0)
    one_line_refusal(proc.returncode, proc.stderr, "not a regular file")
    assert time.perf_counter() - start < 30.0
    assert not (tmp_path / "out").exists()


def test_dev_zero_is_refused_at_once() -> None:
    start = time.perf_counter()
    code, _, err = run(["check", "/dev/zero"])
    one_line_refusal(code, err, "/dev/zero", "not a regular file")
    assert time.perf_counter() - start < READ_LIMIT_S


def test_a_file_over_the_size_limit_is_refused(tmp_path: Path) -> None:
    from planner.problem.files import MAX_FILE_BYTES

    path = tmp_path / "big.toml"
    path.write_text(MINIMAL.read_text("utf-8") + "#" * MAX_FILE_BYTES, "utf-8")
    code, _, err = run(["check", str(path)])
    one_line_refusal(code, err, f"larger than {MAX_FILE_BYTES} bytes")


# -- bounded arguments --------------------------------------------------------------------


@pytest.mark.parametrize(("argv", "words"), [
    (["solve", "deploy", "--intervals", "100000000000000000000000"], ("--intervals", "1..5000")),
    (["solve", "deploy", "--intervals", "1000000000"], ("--intervals", "1..5000")),
    (["solve", "deploy", "--intervals", "0"], ("--intervals",)),
    (["solve", "deploy", "--degree", "99"], ("--degree", "1..9")),
    (["solve", "deploy", "--max-refinements", "1000000"], ("--max-refinements", "0..10")),
    (["solve", "deploy", "--time-limit-s", "inf"], ("--time-limit-s",)),
    (["solve", "deploy", "--time-limit-s", "nan"], ("--time-limit-s",)),
    (["simulate", "--samples", "100000000000"], ("--samples",)),
    (["animate", str(ROOT / "results" / "deploy"), "--frames", "100000000"], ("--frames",)),
    (["sweep", str(SWEEP), "--workers", "100000"], ("--workers", "1..256")),
])
def test_arguments_are_bounded(argv: list[str], words: tuple[str, ...], tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run(argv)
    one_line_refusal(code, err, *words)
    assert out == "" and os.listdir(tmp_path) == []


@pytest.mark.parametrize("address", ["not-an-address", "tls://127.0.0.1:8786", "inproc://x", "tcp://host",
                                     "tcp://127.0.0.1:99999", "tcp://:8786", "127.0.0.1:8786"])
def test_dask_scheduler_must_be_a_tcp_address(address: str, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["sweep", str(SWEEP), "--executor", "dask", "--scheduler", address,
                        "--out", str(tmp_path / "out")])
    one_line_refusal(code, err, "--scheduler", "tcp://HOST:PORT")
    assert not (tmp_path / "out").exists()


def test_a_tcp_scheduler_address_is_accepted() -> None:
    from planner.surfaces.sweep_executors import check_scheduler

    for address in ("tcp://127.0.0.1:8786", "tcp://scheduler.example.org:1", "tcp://[::1]:8786"):
        check_scheduler(address)
