"""``tetherplan montecarlo``: bad input, identical tables from every executor, --resume after SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "results" / "deploy"
SMALL = """samples = 3
seed = 11
model = "planning"
[initial]
tether_length_m = 0.05
cm_position_km = 0.1
[reels]
length_noise_m = 0.01
period_s = 864000.0
length_gain_per_s = 2e-7
rate_gain_per_s = 8e-7
[simulation]
rtol = 1e-6
"""


@pytest.mark.parametrize("text", ["samples = 0\n", "[reels]\nperiod_s = -1\n", "model = 'nowhere'\n",
                                  "[initial]\ncm_position_m = 1.0\n", "seed = [\n"])
def test_bad_uncertainty_file_is_one_line_and_exit_2(tmp_path: Path, text: str,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["montecarlo", str(DEPLOY), "--uncertainty", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("tetherplan: error:")
    assert not (tmp_path / "out").exists()


def _run(out: Path, unc: Path, *extra: str) -> int:
    return main(["montecarlo", str(DEPLOY), "--uncertainty", str(unc), "--out", str(out), "--no-progress",
                 *extra])


@pytest.mark.slow
def test_every_executor_and_a_resume_after_sigint_write_the_same_table(tmp_path: Path) -> None:
    unc = tmp_path / "u.toml"
    unc.write_text(SMALL)
    assert _run(tmp_path / "serial", unc, "--executor", "serial") == 0
    table = (tmp_path / "serial" / "samples.csv").read_text()
    assert len(table.splitlines()) == 4
    for executor in ("process", "dask"):
        assert _run(tmp_path / executor, unc, "--executor", executor, "--workers", "2") == 0
        assert (tmp_path / executor / "samples.csv").read_text() == table, executor
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "planner.surfaces.cli.main", "montecarlo", str(DEPLOY),
                             "--uncertainty", str(unc), "--out", str(out), "--executor", "serial",
                             "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / "samples" / "sample-00000.json"
    deadline = time.monotonic() + 300
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert not (out / "samples.csv").exists()
    assert _run(out, unc, "--executor", "serial", "--resume") == 0
    assert (out / "samples.csv").read_text() == table
