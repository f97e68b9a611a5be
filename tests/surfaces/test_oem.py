"""CCSDS OEM export: written here, read back by the ``oem`` package (an independent KVN parser)."""

from __future__ import annotations

import math
import shutil
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from planner.errors import InputError
from planner.physics.frames import OBLIQUITY_J2000_RAD, UniformRotation, hill_x_longitude_rad
from planner.surfaces.cli.main import main
from planner.surfaces.oem import DEFAULT_EPOCH, hill_ephemerides, to_eme2000, write_oem
from planner.surfaces.results_folder import load_profile, load_summary

oem = pytest.importorskip("oem")

# astropy's ERFA warns of a "dubious year" for UTC epochs past its leap-second table (2030).
pytestmark = pytest.mark.filterwarnings("ignore:ERFA function:Warning")

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "results" / "deploy"

DIGITS = 16
"""Significant digits the messages print (``%.15e``)."""


def _read(path: Path) -> list:
    return list(oem.OrbitEphemerisMessage.open(path))


def _printed(value: np.ndarray) -> np.ndarray:
    """Half a unit in the last printed digit of each value, plus one double ulp of the parse."""
    mag = np.where(value == 0.0, 1.0, np.abs(value))
    return 0.5 * 10.0 ** (np.floor(np.log10(mag)) - (DIGITS - 1)) + np.spacing(mag)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_oem(DEPLOY, tmp_path_factory.mktemp("oem"))


def test_one_message_per_object_with_the_standard_metadata(written: list[Path]) -> None:
    assert [p.name for p in written] == ["deploy-cm.oem", "deploy-sat1.oem", "deploy-sat2.oem",
                                         "deploy-sat3.oem"]
    for path in written:
        text = path.read_text()
        assert text.startswith("CCSDS_OEM_VERS = 2.0\n")
        (segment,) = _read(path)
        meta = segment.metadata
        assert (meta["REF_FRAME"], meta["CENTER_NAME"], meta["TIME_SYSTEM"]) == ("EME2000", "EARTH", "UTC")
        assert meta["START_TIME"].isot == "2030-01-01T00:00:00.000000"
        # The approximation and the mapping are stated in the message itself.
        for phrase in ("equation of centre", "Rz(theta)", "EME2000", "mean Sun", "theta0 = "):
            assert phrase in text


def test_states_read_back_equal_ours_to_the_printed_precision(written: list[Path]) -> None:
    profile = load_profile(DEPLOY)
    n = float(load_summary(DEPLOY)["units"]["n_radps"])
    mapping = UniformRotation(n, hill_x_longitude_rad(DEFAULT_EPOCH))
    ours = [to_eme2000(e, mapping) for e in hill_ephemerides(profile)]
    for path, mine in zip(written, ours, strict=True):
        (segment,) = _read(path)
        states = list(segment.states)
        assert len(states) == mine.t_s.size
        pos = np.array([s.position for s in states])
        vel = np.array([s.velocity for s in states])
        assert np.all(np.abs(pos - mine.position_km) <= _printed(mine.position_km))
        assert np.all(np.abs(vel - mine.velocity_kmps) <= _printed(mine.velocity_kmps))
        # Epochs: astropy's own arithmetic (TT, no leap second in 2030 either way); the file keeps
        # microseconds, so each epoch is within 0.5 us, plus the resolution of a double at the
        # largest elapsed time (1.9e-9 s at 1e7 s; the difference of two epochs carries a few ulp).
        elapsed = np.array([(s.epoch.tt - states[0].epoch.tt).sec for s in states])
        ulp = float(np.spacing(np.max(mine.t_s)))
        np.testing.assert_allclose(elapsed, mine.t_s, rtol=0.0, atol=0.5e-6 + 4.0 * ulp)


def test_read_back_states_keep_the_hill_geometry(written: list[Path]) -> None:
    """Independent of the mapping's code: a rotation keeps distances from the Earth, the
    component along the ecliptic pole (the Hill +z; in EME2000 (0, -sin eps, cos eps)) and the
    inertial speed |V + n z x R|; and the satellites keep their positions about the CM."""
    profile = load_profile(DEPLOY)
    n = float(load_summary(DEPLOY)["units"]["n_radps"])
    _, first = np.unique(np.round(profile["t_s"] * 1e6), return_index=True)
    pole = np.array([0.0, -math.sin(OBLIQUITY_J2000_RAD), math.cos(OBLIQUITY_J2000_RAD)])
    cm = np.column_stack([profile[f"cm_{a}_km"][first] for a in "xyz"])
    cm_v = np.column_stack([profile[f"cm_v{a}_kmps"][first] for a in "xyz"])
    segments = [_read(p)[0] for p in written]
    read = [np.array([s.position for s in seg.states]) for seg in segments]
    read_v = [np.array([s.velocity for s in seg.states]) for seg in segments]
    for i, (pos, vel) in enumerate(zip(read, read_v, strict=True)):
        rel = np.zeros_like(cm) if i == 0 else np.column_stack([profile[f"{a}{i}_m"][first] for a in "xyz"])
        rel_v = np.zeros_like(cm) if i == 0 else np.column_stack(
            [profile[f"v{a}{i}_mps"][first] for a in "xyz"])
        R, V = cm + rel / 1e3, cm_v + rel_v / 1e3
        inertial_v = V + n * np.column_stack([-R[:, 1], R[:, 0], np.zeros(len(R))])
        # 16 printed digits and a few roundings of 1.7e6 km: 1e-14 relative.
        np.testing.assert_allclose(np.linalg.norm(pos, axis=1), np.linalg.norm(R, axis=1), rtol=1e-14)
        np.testing.assert_allclose(pos @ pole, R[:, 2], rtol=0.0, atol=1e-14 * np.linalg.norm(R[0]))
        np.testing.assert_allclose(np.linalg.norm(vel, axis=1), np.linalg.norm(inertial_v, axis=1),
                                   rtol=1e-13)
        if i:
            # Satellite minus CM, each printed to 1e-9 km: the 1-2 km triangle to a micrometre.
            np.testing.assert_allclose(np.linalg.norm(pos - read[0], axis=1) * 1e3,
                                       np.linalg.norm(rel, axis=1), rtol=0.0, atol=1e-5)


def test_epoch_and_time_system_options(tmp_path: Path) -> None:
    epoch = datetime(2031, 6, 1, 12, 30, 0)
    (cm, *_) = write_oem(ROOT / "results" / "bench-planar-deploy", tmp_path, epoch=epoch, time_system="TT",
                         creation_date=datetime(2030, 1, 1))
    (segment,) = _read(cm)
    assert segment.metadata["TIME_SYSTEM"] == "TT"
    assert segment.metadata["START_TIME"].isot == "2031-06-01T12:30:00.000000"
    assert "CREATION_DATE = 2030-01-01T00:00:00.000000" in cm.read_text()
    # A planar maneuver at L2: every state lies in the ecliptic (Hill z = 0 for CM and satellites).
    pole = np.array([0.0, -math.sin(OBLIQUITY_J2000_RAD), math.cos(OBLIQUITY_J2000_RAD)])
    pos = np.array([s.position for s in segment.states])
    assert np.max(np.abs(pos @ pole)) <= 1e-9


def test_a_folder_without_a_plan_is_bad_input(tmp_path: Path) -> None:
    shutil.copy(DEPLOY / "summary.json", tmp_path / "summary.json")
    with pytest.raises(InputError, match="no profile.csv"):
        write_oem(tmp_path)
    with pytest.raises(InputError, match="time system"):
        write_oem(DEPLOY, tmp_path, time_system="GMT")


def test_cli_export_writes_the_messages(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "oem"
    bench = ROOT / "results" / "bench-planar-deploy"
    code = main(["export", str(bench), "--format", "oem", "--out", str(out),
                 "--epoch", "2030-03-20T12:00:00Z"])
    assert code == 0
    printed = capsys.readouterr().out.split()
    objects = ("cm", "sat1", "sat2", "sat3")
    assert [Path(p).name for p in printed] == [f"bench-planar-deploy-{o}.oem" for o in objects]
    start = _read(out / "bench-planar-deploy-cm.oem")[0].metadata["START_TIME"]
    assert start.isot == "2030-03-20T12:00:00.000000"


@pytest.mark.parametrize("extra, fragment", [(["--epoch", "yesterday"], "--epoch"),
                                             (["--epoch", "2030-01-01T00:00:00+01:00", "--time-system", "TT"],
                                              "UTC offset")])
def test_cli_export_rejects_bad_epochs(extra: list[str], fragment: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["export", str(DEPLOY), "--format", "oem", "--out", str(tmp_path), *extra])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_cli_choices_are_the_writers() -> None:
    # The command keeps its own copies so that --help does not import the writer.
    from planner.surfaces import oem as writer
    from planner.surfaces.cli import export

    assert export.TIME_SYSTEMS == writer.TIME_SYSTEMS
    assert writer.parse_epoch(export.DEFAULT_EPOCH_TEXT) == writer.DEFAULT_EPOCH
