"""``tetherplan montecarlo`` with impulsive station keeping: a bad burn interval is one line and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.surfaces.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
SK = "[station_keeping]\nmode = 'impulsive'\n"


@pytest.mark.parametrize(("text", "says"), [
    (SK, "station_keeping.interval_days: missing required key"),
    (SK + "interval_days = 0\n", "expected a burn interval in [0.1, 30] (days), got 0"),
    (SK + "interval_days = -2.0\n", "expected a burn interval in [0.1, 30] (days), got -2.0"),
    (SK + "interval_days = 45.0\n", "expected a burn interval in [0.1, 30] (days), got 45.0"),
    (SK + "interval_days = nan\n", "not finite"),
    (SK + "interval_days = '7'\n", "got a string"),
    (SK + "sk_interval_days = 7.0\n", "unknown key; did you mean interval_days?"),
    (SK + "interval_s = 7.0\n", "unknown unit suffix; expected interval_days"),
    (SK + "interval_days = 7.0\nrate_n = 5.0\n", "rate_n: applies to mode = \"continuous\" only"),
    ("[station_keeping]\nmode = 'continuous'\ninterval_days = 7.0\n", "applies to mode = \"impulsive\" only"),
    ("[station_keeping]\nmode = 'impulse'\n", "expected one of continuous, impulsive, off"),
])
def test_a_bad_burn_interval_is_one_line_and_exit_2(tmp_path: Path, text: str, says: str,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["montecarlo", str(ROOT / "results" / "deploy"), "--uncertainty", str(path),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("tetherplan: error:") and says in err, err
    assert not (tmp_path / "out").exists()


def test_an_interval_longer_than_the_plan_is_one_line_and_exit_2(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    # deploy-robust-spin lasts one day: a burn every two days would never fly.
    path = tmp_path / "long.toml"
    path.write_text(SK + "interval_days = 2.0\n")
    code = main(["montecarlo", str(ROOT / "results" / "deploy-robust-spin"), "--uncertainty", str(path),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "station_keeping.interval_days = 2 is longer than the plan (1 days)" in err, err
    assert not (tmp_path / "out").exists()
