"""The figure process of ``tetherplan solve`` (planner/surfaces/figure_process.py): the figures
drawn beside the command, the same bytes as in the command's own process, every file in place,
a failure as one line, and no process left behind."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from planner.surfaces import figure_process, plots
from planner.surfaces.cli.main import main
from planner.surfaces.figure_files import FIGURES
from planner.surfaces.results_folder import load_results

ROOT = Path(__file__).resolve().parents[2]
MINIMAL = ROOT / "tests" / "data" / "minimal.toml"
SOLVE_FAST = ["--intervals", "4", "--max-refinements", "0", "--quiet"]

needs_fork = pytest.mark.skipif(not figure_process.available(), reason="no fork or a single CPU here")


def _solve(out: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["solve", str(MINIMAL), "--out", str(out), *SOLVE_FAST])
    return code, err.getvalue()


def _children() -> set[int]:
    """Processes whose parent is this one (a command leaves none it started)."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == os.getpid():
                found.add(int(stat.parent.name))
    return found


@pytest.fixture
def no_new_children() -> Iterator[None]:
    """Fail the test if a process started during it (directly by this one) is still running."""
    before = _children()
    yield
    assert _children() - before == set()


def _leftovers(folder: Path) -> list[str]:
    return [str(p) for p in folder.rglob("*") if ".tmp" in p.name or p.name.startswith(".tetherplan-")]


def _record_drawers(monkeypatch: pytest.MonkeyPatch, log: Path) -> None:
    """Make every drawer append its process id and figures to ``log`` (inherited by the forks)."""
    real = plots.draw

    def draw(folder: Path, *args: object, **kwargs: object) -> list[Path]:
        paths = real(folder, *args, **kwargs)  # type: ignore[arg-type]
        with log.open("a") as stream:
            stream.write(json.dumps([os.getpid(), [p.name for p in paths]]) + "\n")
        return paths

    monkeypatch.setattr(plots, "draw", draw)


def _drawers_of_a_solve(out: Path, log: Path, monkeypatch: pytest.MonkeyPatch) -> list[list]:
    """Solve into ``out`` with every drawer recorded in ``log``: ``[pid, figure names]`` per drawer."""
    _record_drawers(monkeypatch, log)
    code, err = _solve(out)
    assert code in (0, 1) and "figures could not be drawn" not in err, err
    return [json.loads(line) for line in log.read_text().splitlines()]


@needs_fork
@pytest.mark.usefixtures("no_new_children")
def test_the_figures_are_drawn_by_two_other_processes_as_this_one_draws_them(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    drawers = _drawers_of_a_solve(out, tmp_path / "drawers.log", monkeypatch)
    pids = {pid for pid, _ in drawers}
    assert os.getpid() not in pids and len(pids) == len(figure_process.GROUPS)
    assert sorted(name for _, names in drawers for name in names) == sorted(FIGURES)
    # Every file of the set is in place and listed, figures in the order of FIGURES; nothing else.
    summary = json.loads((out / "summary.json").read_text("utf-8"))
    listed = [f for f in summary["files"] if f.startswith("figures/")]
    assert listed == [f"figures/{name}" for name in FIGURES]
    on_disk = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert on_disk == sorted(summary["files"]) and _leftovers(out) == []
    assert summary["timings"]["figures_s"] > 0.0
    # The same bytes as drawn here from the written results.
    monkeypatch.undo()
    here = tmp_path / "here"
    plots.draw_all(here, *load_results(out))
    for name in FIGURES:
        assert (out / "figures" / name).read_bytes() == (here / name).read_bytes(), name


@needs_fork
@pytest.mark.usefixtures("no_new_children")
@pytest.mark.parametrize(("dies", "group"), [("helper", 1), ("figure process", 0)])
def test_a_drawer_that_dies_is_one_line_and_leaves_the_results_without_figures(
        dies: str, group: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = figure_process._drawn
    doomed = figure_process.GROUPS[group]

    def drawn(out: Path, curves: plots.Curves, data: dict[str, object], names: tuple[str, ...]) -> object:
        if tuple(names) == doomed:
            os._exit(3)
        time.sleep(0.5)  # the survivor draws after the death: its figures must go too
        return real(out, curves, data, names)

    monkeypatch.setattr(figure_process, "_drawn", drawn)
    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "cm_path.png").write_bytes(b"an earlier run's figure")
    code, err = _solve(out)
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"the results are written to {out}, but the figures could not be drawn" in err
    assert f"tetherplan plot {out}" in err
    which = f"the process drawing {', '.join(doomed)}" if dies == "helper" else "the figure process"
    assert f"({which} ended (exit code 3))" in err
    summary = json.loads((out / "summary.json").read_text("utf-8"))
    assert not any(f.startswith("figures/") for f in summary["files"])
    assert "solution.npz" in summary["files"] and (out / "solution.npz").is_file()
    assert list((out / "figures").iterdir()) == [] and _leftovers(out) == []


@needs_fork
@pytest.mark.usefixtures("no_new_children")
def test_a_drawing_error_in_the_figure_process_is_its_cause(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    def no_tensions(*args: object, **kwargs: object) -> list[Path]:
        raise ValueError("tensions not finite")

    monkeypatch.setattr(plots, "draw", no_tensions)
    out = tmp_path / "out"
    code, err = _solve(out)
    assert code == 1 and err.count("\n") == 1, err
    assert "the figures could not be drawn (tensions not finite)" in err
    assert not (out / "figures").exists() or list((out / "figures").iterdir()) == []


def test_without_a_second_cpu_the_command_draws_the_figures_itself(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert not figure_process.available()
    out = tmp_path / "out"
    drawers = _drawers_of_a_solve(out, tmp_path / "drawers.log", monkeypatch)
    assert drawers == [[os.getpid(), list(FIGURES)]]
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(FIGURES)


@needs_fork
def test_an_unused_figure_process_is_stopped_at_once() -> None:
    before = _children()
    start = time.perf_counter()
    with figure_process.started() as process:
        assert process is not None and len(_children() - before) == 1
    assert _children() - before == set() and time.perf_counter() - start < 5.0
    with pytest.raises(RuntimeError), figure_process.started():
        raise RuntimeError("the solve failed")
    assert _children() - before == set()


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie waiting for its new parent counts)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state == "Z"


@needs_fork
def test_a_figure_process_outlives_no_command_that_dies() -> None:
    # The command's end of the pipe closes when the command dies: the idle process then exits.
    code = ("import os\nfrom planner.surfaces import figure_process\n"
            "p = figure_process.FigureProcess()\nprint(p._process.pid, flush=True)\nos._exit(0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          check=True)
    pid = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 60.0
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _gone(pid)


@needs_fork
def test_the_command_itself_never_imports_matplotlib(tmp_path: Path) -> None:
    code = ("import sys\nfrom planner.surfaces.cli.main import main\n"
            f"code = main(['solve', {str(MINIMAL)!r}, '--out', {str(tmp_path / 'out')!r}, *{SOLVE_FAST!r}])\n"
            "print(code, 'matplotlib' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.stdout.split()[-2:] in (["0", "False"], ["1", "False"]), proc.stdout + proc.stderr
    assert sorted(p.name for p in (tmp_path / "out" / "figures").iterdir()) == sorted(FIGURES)
