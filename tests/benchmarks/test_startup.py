"""The start-up benchmark (benchmarks/startup.py): fresh processes, CPU time, its section of a file."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import startup  # noqa: E402


def test_every_case_is_timed_and_the_light_commands_import_nothing_heavy(tmp_path: Path) -> None:
    path = tmp_path / "bench.md"
    path.write_text("# Benchmarks\n\n## Earlier\n\nkept\n")
    startup.main(["--repeats", "1", "--write", str(path)])
    text = path.read_text()
    assert text.startswith("# Benchmarks\n\n## Earlier\n\nkept\n\n" + startup.HEADING + "\n")
    rows = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells[1:]
    assert list(rows) == [label for label, _ in startup.CASES] + [startup.NUMPY[0]]
    for label, (wall, low, cpu, code, heavy) in rows.items():
        assert float(wall) == float(low) > 0.0 and float(cpu) > 0.0  # one run: median = minimum
        assert heavy == "-", label
        assert code == ("2" if "argument error" in label else "0"), label
