"""``tetherplan replay``: exit codes, the report, the figures and bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture()
def deploy(tmp_path: Path) -> Path:
    out = tmp_path / "deploy"
    out.mkdir()
    for name in ("summary.json", "solution.npz", "profile.csv"):
        shutil.copy(ROOT / "results" / "deploy" / name, out / name)
    return out


def test_replay_in_the_planning_model_repeats_the_verification(deploy: Path, capsys) -> None:
    assert main(["replay", str(deploy), "--model", "planning"]) == 0
    folder = deploy / "replay-planning"
    report = json.loads((folder / "replay.json").read_text())
    summary = json.loads((deploy / "summary.json").read_text())
    assert report["verdict"] == "keeps floor" and report["first_slack_days"] is None
    assert report["max_cm_deviation_km"] == 0.0 and report["hold_cm"] is False
    floor = summary["tension_min_N"]
    # The verification's own fine-grid minimum (the same replay, independently written there).
    assert report["min_tension_over_floor"] == pytest.approx(summary["simulation"]["tension_min_N"] / floor,
                                                             rel=1e-6)
    for name in ("tensions.png", "libration.png", "cm_deviation.png"):
        assert (folder / name).stat().st_size > 10_000
    assert "keeps floor" in capsys.readouterr().out


def test_replay_with_solar_pressure_and_a_held_cm(deploy: Path) -> None:
    # A 1 % area spread between 100 kg satellites is a differential acceleration of about 6e-10 m/s^2,
    # thirty times the 2e-11 m/s^2 a 2 nN floor gives a satellite: the slow-spin plan goes slack.
    out = deploy / "srp-held"
    assert main(["replay", str(deploy), "--model", "srp", "--hold-cm", "--out", str(out)]) == 1
    report = json.loads((out / "replay.json").read_text())
    assert report["verdict"] == "breaks floor" and report["first_slack_days"] is not None
    assert 0.0 < report["max_cm_deviation_km"] < 10.0
    assert report["hold_delta_v_mps"] > 0.0
    assert report["tethers"][0]["max_sag_over_length"] is None  # no tether pressure in this model


@pytest.mark.parametrize(("body", "fragment"), [
    ("[modle]\n", "model"),
    ("[model]\nsrp = true\n", "area_m2"),
    ("[model]\nrestitution = 2.0\n", "restitution"),
])
def test_a_bad_model_file_is_one_line_and_exit_2(deploy: Path, tmp_path: Path, capsys, body: str,
                                                 fragment: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(body)
    assert main(["replay", str(deploy), "--model", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and "\n" not in err
    assert not (deploy / "replay-bad").exists()


def test_replay_refuses_folders_without_a_verified_plan(tmp_path: Path, deploy: Path, capsys) -> None:
    assert main(["replay", str(tmp_path / "nothing"), "--model", "srp"]) == 2
    summary = json.loads((deploy / "summary.json").read_text())
    summary["verified"] = False
    (deploy / "summary.json").write_text(json.dumps(summary))
    assert main(["replay", str(deploy), "--model", "srp"]) == 2
    assert main(["replay", str(deploy), "--model", "srp", "--rtol", "1"]) == 2
    lines = [x for x in capsys.readouterr().err.splitlines() if x]
    assert len(lines) == 3


def _documented_keys() -> set[str]:
    text = (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8")
    section = text.split("## `tetherplan replay`", 1)[1].split("\n## ", 1)[0]
    return {line.split("`")[1] for line in section.splitlines() if line.startswith("| `")}


def test_every_replay_key_is_documented(deploy: Path) -> None:
    assert main(["replay", str(deploy), "--model", "planning"]) == 0
    report = json.loads((deploy / "replay-planning" / "replay.json").read_text())
    documented = _documented_keys()
    assert set(report) <= documented, set(report) - documented
    assert set(report["tethers"][0]) <= documented, set(report["tethers"][0]) - documented
