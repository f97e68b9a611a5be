"""``tetherplan solve``: exit codes, outputs, the infeasible variant, bad input, progress display."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from planner.surfaces.cli.main import main
from planner.surfaces.progress import IterationProgress

ROOT = Path(__file__).resolve().parents[3]
TOO_FAST = ROOT / "tests" / "data" / "deploy-too-fast.toml"


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_line_on_a_terminal() -> None:
    stream = _Tty()
    p = IterationProgress(stream, label="bench")
    p(0, 1.5, 2e-3, 4e-1)
    p(12, 0.0457, 1e-11, 3e-9)
    p.finish()
    text = stream.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n")
    last = text.split("\r")[-1]
    assert "iter   12" in last and "4.570000e-02" in last and "inf_pr 1.00e-11" in last and " s" in last
    # The second line is padded to overwrite the first completely.
    assert len(last.rstrip("\n")) >= len(text.split("\r")[1])


@pytest.mark.parametrize("stream, enabled", [(io.StringIO(), None), (_Tty(), False)])
def test_no_progress_when_not_a_terminal_or_quiet(stream: io.StringIO, enabled: bool | None) -> None:
    p = IterationProgress(stream, enabled=enabled)
    p(0, 1.0, 1.0, 1.0)
    p.finish()
    assert stream.getvalue() == ""
    assert p.calls == 1


@pytest.mark.parametrize("argv, fragment", [
    (["solve", "no-such-maneuver"], "no-such-maneuver"),
    (["solve", "bench-planar-deploy", "--intervals", "0"], "--intervals"),
    (["solve", "bench-planar-deploy", "--degree", "0"], "--degree"),
    (["solve", "bench-planar-deploy", "--warm-start", "{tmp}"], "--warm-start"),
    (["solve", "bench-planar-deploy", "--time-limit-s", "-1"], "--time-limit-s"),
    (["solve", "bench-planar-deploy", "--max-refinements", "-1"], "--max-refinements"),
    (["solve", "bench-planar-deploy", "--refine-tol", "0"], "--refine-tol"),
    (["solve", "bench-planar-deploy", "--refine-tol", "1e-6", "--warm-start", "{tmp}"], "--refine-tol"),
    (["solve", "bench-planar-deploy", "--refine-tol", "1e-6", "--refine-max-degree", "0"],
     "--refine-max-degree"),
    (["solve", "bench-planar-deploy", "--refine-max-degree", "10"], "--refine-max-degree"),
    (["solve", "deploy-min-time", "--backend", "fatrop", "--time-limit-s", "5"], "wall-clock"),
])
def test_bad_input_exits_2(argv: list[str], fragment: str, tmp_path: Path,
                           capsys: pytest.CaptureFixture) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main([*argv, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_infeasible_variant_exits_1_without_a_plan(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # A coarse mesh (6 intervals) lets IPOPT detect the infeasibility in ~250 iterations (~15 s);
    # the stale profile must be removed so it cannot pass for a plan of this run.
    out = tmp_path / "too-fast"
    out.mkdir()
    (out / "profile.csv").write_text("t_s,node\n0,1\n")
    code = main(["solve", str(TOO_FAST), "--intervals", "6", "--out", str(out), "--quiet"])
    assert code == 1
    data = json.loads((out / "summary.json").read_text())
    assert data["status"] == "infeasible", data["message"]
    assert data["verified"] is False
    assert data["problem"] == "deploy-too-fast"
    assert "cannot be met" in data["message"]
    assert not (out / "profile.csv").exists()
    assert "infeasible" in capsys.readouterr().out


@pytest.mark.slow
def test_solve_default_folder_then_warm_start(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["solve", "reshape", "--intervals", "20", "--quiet"]) == 0
    out = tmp_path / "tetherplan-out" / "reshape"
    data = json.loads((out / "summary.json").read_text())
    assert data["status"] == "optimal" and data["verified"] is True
    assert (out / "profile.csv").exists() and (out / "solution.npz").exists()
    text = capsys.readouterr().out
    for fragment in ("reshape: optimal", "KKT", "simulator replay", "min tension",
                     "results: tetherplan-out/reshape"):
        assert fragment in text
    # The short table of the summary's essentials closes the report.
    assert text.rstrip().endswith("output        tetherplan-out/reshape")
    # The installed copy of a named maneuver is recorded by its name, not by its file's path.
    assert data["parameters"]["source"] == "reshape"
    again = tmp_path / "again"
    assert main(["solve", "reshape", "--intervals", "20", "--warm-start", str(out), "--out", str(again),
                 "--quiet"]) == 0
    warm = json.loads((again / "summary.json").read_text())
    assert warm["iterations"] <= 5
    # Same optimum to the IPOPT tolerance on a normalised O(0.1) objective.
    assert warm["objective"] == pytest.approx(data["objective"], rel=1e-7)
    assert warm["warm_start"] == str(out)
