"""The end-to-end benchmark (benchmarks/end_to_end.py): fresh processes, medians, its section of a file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import end_to_end as e2e  # noqa: E402


@pytest.mark.slow
def test_one_fresh_solve_per_repeat_and_the_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "bench.md"
    path.write_text("# Benchmarks\n\n## Earlier\n\nkept\n")
    monkeypatch.setattr(sys, "argv", ["end_to_end.py", "--repeats", "2", "--problems", "reshape",
                                      "--markdown", str(path), "--solve-args", "--intervals", "12"])
    e2e.main()
    text = path.read_text()
    assert text.startswith("# Benchmarks\n\n## Earlier\n\nkept\n\n" + e2e.HEADING)
    rows = [line for line in text.splitlines() if line.startswith("| reshape --intervals 12 |")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    heads = ["problem", "wall_s", "min_s", "cpu_s"] + [h for _, h in e2e.STAGES]
    row = dict(zip(heads, cells, strict=False))
    # The outside wall time covers the process's own total (both medians of two runs, each
    # outside >= inside: the process starts after the clock and exits before it stops).
    assert float(row["wall_s"]) >= float(row["total"]) > float(row["solve"]) > 0.0
    assert float(row["min_s"]) <= float(row["wall_s"])
    assert float(row["cpu_s"]) > 0.0  # the child's own CPU time, from its resource usage
    assert "| True |" in rows[0]
    for command in ("`tetherplan --help`", "`tetherplan list`", "`tetherplan check problems/deploy.toml`"):
        line = next(line for line in text.splitlines() if line.startswith(f"| {command} |"))
        assert line.endswith("| 0 |")


def test_a_fresh_process_is_timed_with_its_cpu_time() -> None:
    # A child that burns CPU for about 0.3 s and exits 3: its CPU time is its own (not this
    # process's), at most its wall time (one thread) and at least most of the burn.
    burn = ("import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass\n"
            "raise SystemExit(3)")
    wall, cpu, code = e2e.timed([sys.executable, "-c", burn])
    assert code == 3
    assert 0.25 <= cpu <= wall + 0.05
