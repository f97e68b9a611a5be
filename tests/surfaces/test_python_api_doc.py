"""Every code block of ``docs/python-api.md`` runs, in order, as the page promises.

The blocks run in one namespace in a scratch folder whose ``results`` and ``problems`` are the
repository's (so the page's relative paths read as from the repository's root, and its exports
land in the scratch folder's ``tetherplan-out/``). A block preceded by ``<!-- slow -->`` solves or
sweeps: the fast test runs the others (which never depend on a slow block's names), the slow test
runs them all. The page's table of quantities is checked against :data:`planner.QUANTITIES`.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "python-api.md"


def blocks(page: Path = DOC) -> list[tuple[bool, int, str]]:
    """``(slow, line number, code)`` of every ```python block, in page order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            slow = i > 0 and lines[i - 1].strip() == "<!-- slow -->"
            end = lines.index("```", i + 1)
            out.append((slow, i + 1, "\n".join(lines[i + 1:end]) + "\n"))
            i = end
        i += 1
    return out


def _run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, with_slow: bool) -> int:
    for name in ("results", "problems"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "python_api_doc"}
    ran = 0
    for slow, line, code in blocks():
        if slow and not with_slow:
            continue
        exec(compile(code, f"{DOC}:{line}", "exec"), namespace)  # noqa: S102 - the page's own examples
        ran += 1
    return ran


def test_the_page_has_fast_and_slow_blocks() -> None:
    found = blocks()
    assert sum(not slow for slow, _, _ in found) >= 6 and sum(slow for slow, _, _ in found) >= 2


def test_fast_blocks_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run(tmp_path, monkeypatch, with_slow=False) == sum(not slow for slow, _, _ in blocks())
    assert (tmp_path / "tetherplan-out" / "reshape-again" / "profile.csv").is_file()


@pytest.mark.slow
def test_every_block_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run(tmp_path, monkeypatch, with_slow=True) == len(blocks())
    assert (tmp_path / "tetherplan-out" / "reshape" / "summary.json").is_file()
    assert (tmp_path / "tetherplan-out" / "sweeps" / "reshape-spin" / "sweep.csv").is_file()


@pytest.mark.slow
def test_the_readme_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (only,) = blocks(ROOT / "README.md")
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    exec(compile(only[2], f"README.md:{only[1]}", "exec"), namespace)  # noqa: S102 - the README's example
    assert namespace["tension_N"].shape == (200, 3)  # type: ignore[union-attr]
    assert (tmp_path / "tetherplan-out" / "reshape" / "oem" / "reshape-cm.oem").is_file()


def test_quantity_table_lists_every_quantity_with_its_unit_and_shape() -> None:
    import planner

    text = DOC.read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([a-z_]+)` \| ([^|]+) \| ([^|]+) \|", text, flags=re.MULTILINE)
    table = {name: (unit.strip(), shape.strip()) for name, unit, shape in rows}
    assert {name: unit for name, (unit, _) in table.items()} == {
        name: unit for name, (unit, _) in planner.QUANTITIES.items()}
    result = planner.load_results(ROOT / "results" / "reshape", planner.load("reshape"))
    for name, (_, shape) in table.items():
        expected = eval(shape.replace("K", "3").replace("S", "3"))  # noqa: S307 - "(3, S)" and the like
        assert result.sample(name, 0.0).shape == expected, name
        assert result.sample(name, [0.0, 1.0]).shape == (2, *expected), name
