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
import signal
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


def process(argv: list[str], cwd: Path, timeout: float = 60.0,
            **kwargs: object) -> subprocess.CompletedProcess:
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
    from planner.problem.reader import MAX_FILE_BYTES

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


# -- outputs ------------------------------------------------------------------------------

SOLVE_FAST = ["--intervals", "4", "--max-refinements", "0", "--quiet"]


def solve_argv(out: Path, problem: Path = MINIMAL) -> list[str]:
    return ["solve", str(problem), "--out", str(out), *SOLVE_FAST]


def leftovers(folder: Path) -> list[str]:
    """Temporary files or folders a write left behind."""
    return [str(p) for p in folder.rglob("*") if ".tmp" in p.name or p.name.startswith(".tetherplan-")]


@contextlib.contextmanager
def small_filesystem(path: Path, size: str, read_only: bool = False):  # type: ignore[no-untyped-def]
    """A tmpfs of ``size`` mounted at ``path`` (skips the test where mounting is not permitted)."""
    path.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root or CAP_SYS_ADMIN): {proc.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], capture_output=True)


def _parent_is_a_file(tmp: Path) -> Path:
    (tmp / "file").write_text("x")
    return tmp / "file" / "out"


def _dangling_symlink(tmp: Path) -> Path:
    (tmp / "link").symlink_to(tmp / "missing")
    return tmp / "link"


def _out_is_a_file(tmp: Path) -> Path:
    (tmp / "out").write_text("x")
    return tmp / "out"


def _figures_is_a_file(tmp: Path) -> Path:
    (tmp / "out").mkdir()
    (tmp / "out" / "figures").write_text("x")
    return tmp / "out"


@pytest.mark.parametrize(("make", "words"), [
    (_parent_is_a_file, "a parent of it is a file"), (_dangling_symlink, "does not exist"),
    (_out_is_a_file, "not a directory"), (_figures_is_a_file, "figures exists and is not a directory"),
])
def test_an_unusable_out_is_refused_before_the_solve(make, words: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = make(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    start = time.perf_counter()
    code, stdout, err = run(solve_argv(out))
    one_line_refusal(code, err, "--out", words)
    assert stdout == "" and time.perf_counter() - start < READ_LIMIT_S  # refused before any solving
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_a_read_only_out_is_refused_before_the_solve(tmp_path: Path) -> None:
    with small_filesystem(tmp_path / "ro", "64k", read_only=True) as ro:
        code, _, err = run(solve_argv(ro))
        one_line_refusal(code, err, "--out", "not writable", "Read-only file system")


def test_a_busy_out_is_refused(tmp_path: Path) -> None:
    from planner.surfaces.output_set import locked, probe

    out = tmp_path / "out"
    probe(out)
    with locked(out):
        code, _, err = run(solve_argv(out))
    one_line_refusal(code, err, "in use by another tetherplan command")
    assert os.listdir(out) == []


def test_a_write_failure_leaves_no_partial_set(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.solving.solution import Solution

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device", "solution.npz")

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}")  # an earlier run's set stays complete or goes as a whole
    monkeypatch.setattr(Solution, "save", full_disk)
    code, _, err = run(solve_argv(out))
    one_line_refusal(code, err, "cannot write the results", "No space left on device", exit_code=1)
    assert sorted(os.listdir(out)) == ["summary.json"] and leftovers(out) == []


def test_a_figure_failure_leaves_the_results_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.surfaces import plots

    real = plots.draw  # what every drawer calls, in this process or in the figure process forked from it

    def draw_then_fail(folder: Path, *args: object, **kwargs: object) -> list[Path]:
        real(folder, *args, **kwargs)  # type: ignore[arg-type]
        raise OSError(28, "No space left on device", "figures/cm_path.png")

    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "reels.png").write_bytes(b"an earlier run's figure")
    monkeypatch.setattr(plots, "draw", draw_then_fail)
    code, _, err = run(solve_argv(out))
    one_line_refusal(code, err, f"the results are written to {out}", "figures could not be drawn",
                     "No space left on device", f"tetherplan plot {out}", exit_code=1)
    import json

    summary = json.loads((out / "summary.json").read_text("utf-8"))
    assert summary["problem"] == "minimal" and not any(f.startswith("figures/") for f in summary["files"])
    assert sorted(summary["files"]) == sorted(p.name for p in out.iterdir() if p.is_file())
    assert list((out / "figures").iterdir()) == [] and leftovers(out) == []
    monkeypatch.setattr(plots, "draw", real)
    assert main(["plot", str(out)]) == 0  # the results written are enough to draw the figures
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(plots.FIGURES)


@pytest.mark.slow
def test_a_full_disk_keeps_the_results_without_partial_figures(tmp_path: Path) -> None:
    # 128 KiB hold the probe and solution.npz (29 KB at 4 intervals) but not the four figures (~250 KB).
    with small_filesystem(tmp_path / "small", "128k") as small:
        proc = process(solve_argv(small / "out"), tmp_path, timeout=300.0)
        one_line_refusal(proc.returncode, proc.stderr, "No space left on device", exit_code=1)
        # The results fit and are kept; the figures do not, and none is left half written.
        assert "figures could not be drawn" in proc.stderr
        written = sorted(p.name for p in (small / "out").rglob("*") if p.is_file())
        assert "solution.npz" in written and "summary.json" in written
        assert not any(p.suffix == ".png" for p in (small / "out").rglob("*"))
        assert leftovers(small / "out") == []


@pytest.mark.slow
def test_two_solves_into_one_out_never_mix(tmp_path: Path) -> None:
    text = MINIMAL.read_text("utf-8")
    problems = []
    for name, spin in (("run-a", "11.0"), ("run-b", "12.0")):
        path = tmp_path / f"{name}.toml"
        text_of_run = text.replace('name = "minimal"', f'name = "{name}"')
        path.write_text(text_of_run.replace("spin_rate_n = 11.0", f"spin_rate_n = {spin}"))
        problems.append(path)
    out = tmp_path / "out"
    exe = shutil.which("tetherplan")
    prefix = [exe] if exe else [sys.executable, "-m", "planner"]
    procs = [subprocess.Popen(prefix + solve_argv(out, p), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=tmp_path) for p in problems]
    results = [(p.wait(timeout=300), p.communicate()[1]) for p in procs]
    for code, err in results:
        assert code in (0, 1) or (code == 2 and "in use by another tetherplan command" in err), err
        assert "Traceback" not in err
    import json

    import numpy as np

    summary = json.loads((out / "summary.json").read_text("utf-8"))
    with np.load(out / "solution.npz") as data:
        meta = json.loads(str(data["meta"]))
    assert summary["problem"] == meta["problem"] and leftovers(out) == []


# -- damaged warm starts ------------------------------------------------------------------


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder written by a real solve of the minimal problem (4 intervals, no repairs)."""
    out = tmp_path_factory.mktemp("solved") / "minimal"
    code, _, err = run(solve_argv(out))
    assert code in (0, 1) and (out / "solution.npz").is_file(), err
    return out


def _rewrite(src: Path, dst: Path, change) -> None:  # type: ignore[no-untyped-def]
    import json

    import numpy as np

    with np.load(src / "solution.npz") as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    meta = json.loads(str(arrays.pop("meta")))
    change(meta, arrays)
    dst.mkdir()
    np.savez(dst / "solution.npz", meta=np.array(json.dumps(meta)), **arrays)


def _truncated(src: Path, dst: Path) -> None:
    dst.mkdir()
    data = (src / "solution.npz").read_bytes()
    (dst / "solution.npz").write_bytes(data[: len(data) // 2])


def _empty(src: Path, dst: Path) -> None:
    dst.mkdir()
    (dst / "solution.npz").write_bytes(b"")


def _crc_corrupt(src: Path, dst: Path) -> None:
    dst.mkdir()
    data = bytearray((src / "solution.npz").read_bytes())
    start = data.index(b"X.npy") + 200  # inside the stored data of the state array
    data[start:start + 8] = bytes(b ^ 0xFF for b in data[start:start + 8])
    (dst / "solution.npz").write_bytes(bytes(data))


def _set(key: str, value: object):  # type: ignore[no-untyped-def]
    return lambda src, dst: _rewrite(src, dst, lambda meta, arrays: meta.__setitem__(key, value))


def _array(key: str, fn):  # type: ignore[no-untyped-def]
    return lambda src, dst: _rewrite(src, dst, lambda meta, arrays: arrays.__setitem__(key, fn(arrays[key])))


def _drop(key: str):  # type: ignore[no-untyped-def]
    return lambda src, dst: _rewrite(src, dst, lambda meta, arrays: arrays.pop(key))


@pytest.mark.parametrize(("damage", "words"), [
    (_truncated, "cannot read solution.npz"), (_empty, "cannot read solution.npz"),
    (_crc_corrupt, "cannot read solution.npz"), (_drop("lam_g"), "cannot read solution.npz"),
    (_set("degree", "3"), "degree is str"), (_set("n_sat", 3.5), "n_sat is float"),
    (_set("problem", ["minimal"]), "problem is list"),
    (_array("X", lambda x: x[:, :, :12]), "X has shape"), (_array("U", lambda u: u[:-1]), "U has shape"),
    (_array("x", lambda x: x * float("nan")), "x is not an array of finite floats"),
    (_array("breaks_hill", lambda b: b[::-1].copy()), "not increasing"),
    (_array("Z", lambda z: z.astype(int)), "Z is not an array of finite floats"),
    (_set("problem", "deploy"), "of another maneuver"), (_set("station_keeping", True), "U has shape"),
    (_set("n_radps", 1.0), "other units"),
])
def test_a_damaged_warm_start_is_refused(damage, words: str, solved: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    warm = tmp_path / "warm"
    damage(solved, warm)
    out = tmp_path / "out"
    code, _, err = run([*solve_argv(out), "--warm-start", str(warm)])
    one_line_refusal(code, err, "--warm-start", words)
    assert not out.exists()


def test_a_sound_warm_start_is_accepted(solved: Path, tmp_path: Path) -> None:
    from planner.problem.files import load_problem
    from planner.solving.warm_start import read_warm_start

    sol = read_warm_start(solved / "solution.npz", load_problem(str(MINIMAL)), "w")
    assert sol.problem == "minimal" and sol.intervals == 4


# -- signals ------------------------------------------------------------------------------

HEAVY = ("casadi", "scipy", "matplotlib")

STOP_LIMIT_S = 5.0
"""How soon an interrupted solve must exit: the solve and every repair pass stop within about two
seconds (measured 1.7-2.3 s after the signal on the shared 2-core machine at a load average of
10, /proc/loadavg); the bound leaves room for the load, far below the minute the remaining repair
passes took when they still ran."""


def _cli() -> list[str]:
    return [sys.executable, "-m", "planner"]


def _maps(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return ""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_the_imports_is_one_line(sig: signal.Signals, tmp_path: Path) -> None:
    # The signal is sent as soon as CasADi's library is mapped into the process: the command is
    # importing its numerical stack (the window where a raw traceback or a silent exit happened).
    for attempt in range(3):
        out = tmp_path / f"out-{attempt}"
        proc = subprocess.Popen([*_cli(), "solve", "deploy", "--out", str(out), "--quiet"], cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120.0
        while "casadi" not in _maps(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 128 + sig, stderr
        assert stderr.count("\n") == 1 and stderr.startswith(f"tetherplan: interrupted by {sig.name}"), stderr
        assert "Traceback" not in stderr and stdout == ""
        assert not out.exists() or os.listdir(out) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_stops_every_repair_pass(sig: signal.Signals, tmp_path: Path) -> None:
    # bench-planar-deploy on 80 intervals runs IPOPT for seconds, and the default two repairs
    # (probing oracle, doubled meshes) would follow a stopped solve; the interrupt must end them all.
    import pty

    out = tmp_path / "out"
    master, slave = pty.openpty()
    proc = subprocess.Popen([*_cli(), "solve", "bench-planar-deploy", "--intervals", "80", "--out", str(out)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 300.0
    while b"iter    2 " not in seen and proc.poll() is None and time.monotonic() < deadline:
        seen += os.read(master, 4096)
    sent = time.monotonic()
    proc.send_signal(sig)
    proc.wait(timeout=120)
    stopped = time.monotonic() - sent
    with contextlib.suppress(OSError):
        while chunk := os.read(master, 4096):
            seen += chunk
    os.close(master)
    text = seen.decode("utf-8", "replace")
    assert proc.returncode == 128 + sig, text[-500:]
    assert f"tetherplan: interrupted by {sig.name} during the solve of bench-planar-deploy" in text
    assert "Traceback" not in text and "solving again" not in text
    assert stopped < STOP_LIMIT_S, f"stopped {stopped:.1f} s after the signal"
    assert leftovers(out) == [] and not (out / "summary.json").exists()


@pytest.mark.parametrize("argv", [["--help"], ["list"], ["nonsense"], [], ["solv"], ["list", "--jsn"]])
def test_help_list_and_usage_errors_import_no_numerical_stack(argv: list[str], tmp_path: Path) -> None:
    code = ("import sys\nfrom planner.surfaces.cli.main import main\n"
            "try:\n    rc = main(sys.argv[1:])\nexcept SystemExit as exc:\n    rc = exc.code\n"
            f"print(rc, [m for m in {HEAVY!r} if m in sys.modules])\n")
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=tmp_path,
                          timeout=60)
    assert proc.stdout.strip().endswith("[]"), (proc.stdout[-300:], proc.stderr[-300:])


def test_the_short_help_of_every_command_matches_its_module() -> None:
    from planner.surfaces.cli.main import COMMAND_HELP, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    helps = {action.dest: action.help for action in sub._choices_actions}  # type: ignore[attr-defined]
    assert helps == COMMAND_HELP


# -- the code-generation cache ------------------------------------------------------------


def test_an_unwritable_cache_falls_back_with_a_warning(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(tmp_path / "file" / "cache"))  # its parent is a file
    out = tmp_path / "out"
    code, stdout, err = run([*solve_argv(out), "--codegen"])
    assert code in (0, 1), err
    assert "Traceback" not in err
    warnings = [line for line in err.splitlines()
                if line.startswith("tetherplan: warning: code generation off")]
    assert len(warnings) == 1 and "TETHERPLAN_CACHE_DIR" in warnings[0], err
    import json

    summary = json.loads((out / "summary.json").read_text("utf-8"))
    assert summary["derivatives"] != "compiled"


def test_the_cache_check_names_the_cause(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from planner.transcription.codegen import cache_problem

    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(tmp_path / "cache"))
    assert cache_problem() is None and (tmp_path / "cache").is_dir()
    with small_filesystem(tmp_path / "ro", "64k", read_only=True) as ro:
        monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(ro))
        why = cache_problem()
        assert why is not None and "Read-only file system" in why
