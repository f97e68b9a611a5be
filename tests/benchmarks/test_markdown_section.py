"""The markdown section writer the benchmarks share (benchmarks/markdown_section.py)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from end_to_end import HEADING  # noqa: E402
from markdown_section import replace_section  # noqa: E402
from startup import HEADING as STARTUP_HEADING  # noqa: E402


def test_the_section_is_replaced_and_the_rest_kept(tmp_path: Path) -> None:
    path = tmp_path / "bench.md"
    path.write_text(f"# Title\n\nintro\n\n{HEADING}\n\nold table\n\n## Later\n\nkept\n")
    replace_section(path, HEADING, f"{HEADING}\n\nnew table\n")
    assert path.read_text() == f"# Title\n\nintro\n\n{HEADING}\n\nnew table\n\n## Later\n\nkept\n"
    replace_section(path, HEADING, f"{HEADING}\n\nnewer\n")
    assert path.read_text().count(HEADING) == 1 and "newer" in path.read_text()
    other = tmp_path / "other.md"
    other.write_text("# Other\n\ntext\n")
    replace_section(other, HEADING, f"{HEADING}\n\nt\n")
    assert other.read_text() == f"# Other\n\ntext\n\n{HEADING}\n\nt\n"


def test_the_start_up_section_is_replaced_and_the_rest_kept(tmp_path: Path) -> None:
    path = tmp_path / "bench.md"
    path.write_text(f"# Title\n\n{STARTUP_HEADING}\n\nold table\n\n## Later\n\nkept\n")
    replace_section(path, STARTUP_HEADING, f"{STARTUP_HEADING}\n\nnew table\n")
    assert path.read_text() == f"# Title\n\n{STARTUP_HEADING}\n\nnew table\n\n## Later\n\nkept\n"
