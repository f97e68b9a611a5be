"""The README's main command leaves a fresh clone clean, and the committed examples are refreshed
only on purpose (``benchmarks/refresh_results.py``)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
MAIN_COMMAND = "tetherplan solve deploy"
"""The main job of the README's set-up section (checked against the README below)."""


def _git(cwd: Path, *args: str) -> str:
    done = subprocess.run(["git", "-c", "user.name=test", "-c", "user.email=test@example.org",
                           "-c", "commit.gpgsign=false", *args], cwd=cwd, check=True,
                          capture_output=True, text=True)
    return done.stdout


def _fresh_clone(target: Path) -> Path:
    """A repository holding the tracked files of this checkout as they are now, committed."""
    files = _git(ROOT, "ls-files", "-z").split("\0")
    for name in filter(None, files):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    _git(target, "init", "-q")
    _git(target, "add", "-A")
    _git(target, "commit", "-q", "-m", "fresh clone")
    return target


def test_the_readme_names_the_main_command() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"python3 -m pip install . && {MAIN_COMMAND}" in readme
    assert "tetherplan-out/deploy/" in readme


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_main_command_leaves_a_fresh_clone_clean(tmp_path: Path) -> None:
    clone = _fresh_clone(tmp_path / "clone")
    assert _git(clone, "status", "--porcelain") == ""
    argv = MAIN_COMMAND.split()[1:]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-m", "planner", *argv], cwd=clone, env=env, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    out = clone / "tetherplan-out" / "deploy"
    assert (out / "profile.csv").is_file()
    assert _git(clone, "status", "--porcelain", "--untracked-files=all") == ""
    data = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert data["parameters"]["source"] == "deploy"
    assert not any(str(clone) in line for line in (out / "summary.json").read_text().splitlines())


def test_refresh_script_solves_each_named_maneuver_into_results(capsys: pytest.CaptureFixture) -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import refresh_results
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    from planner.problem.files import list_problems

    assert refresh_results.main(["--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [name for name, _ in list_problems()]
    assert lines == [f"tetherplan solve {name} --out results/{name} --quiet" for name in names]
    with pytest.raises(SystemExit) as exc:
        refresh_results.main(["no-such-problem", "--dry-run"])
    assert exc.value.code == 2
