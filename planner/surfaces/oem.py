"""CCSDS Orbit Ephemeris Messages (OEM 2.0, KVN) of a results folder, for GMAT, STK or Orekit.

One message per object: the CM (``<problem>-cm.oem``) and every satellite
(``<problem>-sat<i>.oem``), one segment each, from the rows of ``profile.csv`` (the collocation
nodes and the evenly spaced rows of the simulator's replay; where a mesh break has two rows of
the same time, the first; the states are continuous there). A message holds one object: the
standard's segments are consecutive pieces of one object's ephemeris, and readers such as the
``oem`` package reject a message whose segments name different objects.

States are Earth-centred, in ``REF_FRAME = EME2000``, positions in km and velocities in km/s
(CCSDS 502.0-B-2, section 5.2.4), written with 16 significant digits. They come from the
Hill-frame states (CM in Earth-centred Hill coordinates, each satellite the CM plus its
relative position) through :class:`planner.physics.frames.UniformRotation` with the Hill frame's
+x axis placed at the epoch by the mean Sun (:func:`planner.physics.frames.hill_x_longitude_rad`)
and :func:`planner.physics.frames.ecliptic_to_equatorial`. The COMMENT lines of every message
state the mapping, its angles and what it leaves out. Epochs are the start epoch plus the
elapsed SI seconds of the model, to the microsecond.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from planner import __version__
from planner.errors import InputError
from planner.physics.frames import (
    EQUATION_OF_CENTRE_MAX_RAD,
    OBLIQUITY_J2000_RAD,
    HillToInertial,
    UniformRotation,
    ecliptic_to_equatorial,
    hill_x_longitude_rad,
)
from planner.problem.catalog import safe_name
from planner.surfaces.atomic import write_text_atomic
from planner.surfaces.results_folder import load_profile, load_summary

DEFAULT_EPOCH = datetime(2030, 1, 1, 0, 0, 0)
"""Epoch of ``t = 0`` when none is given: 2030-01-01T00:00:00 (in the message's time system)."""

TIME_SYSTEMS = ("UTC", "TAI", "TT", "TDB")
"""Time systems a message can be written in (the epoch is read in the same system)."""

REF_FRAME = "EME2000"
CENTER_NAME = "EARTH"
ORIGINATOR = "TETHERPLAN"


@dataclass(frozen=True)
class Ephemeris:
    """One object's states: ``t_s (N,)`` from the epoch, ``position_km``, ``velocity_kmps (N, 3)``."""

    name: str
    t_s: np.ndarray
    position_km: np.ndarray
    velocity_kmps: np.ndarray


def parse_epoch(text: str, time_system: str = "UTC") -> datetime:
    """An ISO 8601 epoch (``2030-01-01T00:00:00``; a UTC offset or ``Z`` only for UTC)."""
    try:
        epoch = datetime.fromisoformat(text.strip())
    except ValueError as exc:
        raise InputError(f"--epoch {text!r}: not an ISO 8601 date and time such as 2030-01-01T00:00:00") \
            from exc
    if epoch.tzinfo is not None:
        if time_system != "UTC":
            raise InputError(f"--epoch {text!r}: a UTC offset only applies to UTC epochs, not {time_system}")
        epoch = epoch.astimezone(UTC).replace(tzinfo=None)
    return epoch


def _distinct_rows(t_s: np.ndarray) -> np.ndarray:
    """Indices of the rows kept: the first of each time, times at least a microsecond apart."""
    micro = np.round(np.asarray(t_s) * 1e6).astype(np.int64)
    keep = np.concatenate([[True], np.diff(micro) > 0])
    if np.any(np.diff(micro) < 0):
        raise InputError("profile.csv: the times t_s are not in increasing order; solve again to rewrite it")
    return np.flatnonzero(keep)


def hill_ephemerides(profile: dict[str, np.ndarray]) -> list[Ephemeris]:
    """The CM and every satellite in Earth-centred Hill coordinates (km, km/s) from ``profile.csv``."""
    rows = _distinct_rows(profile["t_s"])
    t = profile["t_s"][rows]
    axes = ("x", "y", "z")
    cm_r = np.column_stack([profile[f"cm_{a}_km"][rows] for a in axes])
    cm_v = np.column_stack([profile[f"cm_v{a}_kmps"][rows] for a in axes])
    out = [Ephemeris("cm", t, cm_r, cm_v)]
    i = 1
    while f"x{i}_m" in profile:
        r = np.column_stack([profile[f"{a}{i}_m"][rows] for a in axes]) / 1e3
        v = np.column_stack([profile[f"v{a}{i}_mps"][rows] for a in axes]) / 1e3
        out.append(Ephemeris(f"sat{i}", t, cm_r + r, cm_v + v))
        i += 1
    return out


def to_eme2000(ephemeris: Ephemeris, mapping: HillToInertial) -> Ephemeris:
    """An ephemeris mapped from the Hill frame to EME2000 (see the module docstring)."""
    r, v = mapping.to_inertial(ephemeris.t_s, ephemeris.position_km, ephemeris.velocity_kmps)
    return Ephemeris(ephemeris.name, ephemeris.t_s, ecliptic_to_equatorial(r), ecliptic_to_equatorial(v))


def _frame_comments(mapping: UniformRotation, epoch: datetime, time_system: str) -> list[str]:
    theta0 = math.degrees(mapping.angle_at_epoch_rad)
    eps = OBLIQUITY_J2000_RAD / (math.pi / (180.0 * 3600.0))
    return [
        "Frame: Earth-centred EME2000 (mean equator and equinox of J2000), from the rotating Hill frame",
        "(origin the Earth, +x from the Sun to the Earth, +z the ecliptic north pole) by",
        "R = Rx(eps0) Rz(theta) R_hill, V = Rx(eps0) Rz(theta) (V_hill + n z x R_hill),",
        f"theta = theta0 + n t, n = {mapping.n_radps:.10e} rad/s (the model's sidereal mean motion),",
        f"eps0 = {eps:.3f} arcsec (IAU 1976 obliquity of the J2000 ecliptic), theta0 = {theta0:.7f} deg:",
        "the longitude of the anti-mean-Sun at the epoch in the ecliptic and equinox of J2000 (mean",
        "longitude of the Sun, Meeus, Astronomical Algorithms, eq. 25.2, less the IAU 1976 precession",
        "in longitude, plus 180 deg).",
        "Approximation of the circular model: its Hill frame turns uniformly with the mean Sun; the true",
        f"Sun-Earth line leads or trails it by the equation of centre, up to "
        f"{math.degrees(EQUATION_OF_CENTRE_MAX_RAD):.3f} deg (about 50000 km at L2).",
        "The ecliptic of date is taken as that of J2000 (47 arcsec per century); nutation and aberration",
        "are neglected; the epoch's time scale is used as TT in the mean-Sun formula.",
        f"t = 0 at {epoch:%Y-%m-%dT%H:%M:%S.%f} {time_system}; each epoch adds the model's elapsed SI seconds"
        + (" (no leap second assumed inside the span)." if time_system == "UTC" else "."),
    ]


def _number(value: float) -> str:
    return f"{value: .15e}"


def oem_text(ephemeris: Ephemeris, *, problem: str, epoch: datetime, time_system: str,
             comments: Sequence[str], frame_comments: Sequence[str], creation_date: datetime) -> str:
    """The KVN text of one OEM 2.0 message with one segment."""
    stamps = [epoch + timedelta(microseconds=int(round(t * 1e6))) for t in ephemeris.t_s]
    fmt = "%Y-%m-%dT%H:%M:%S.%f"
    lines = ["CCSDS_OEM_VERS = 2.0", *(f"COMMENT {c}" for c in comments),
             f"CREATION_DATE = {creation_date:{fmt}}", f"ORIGINATOR = {ORIGINATOR}", "",
             "META_START", *(f"COMMENT {c}" for c in frame_comments),
             f"OBJECT_NAME = {problem} {ephemeris.name.upper()}",
             f"OBJECT_ID = {problem}-{ephemeris.name.upper()}", f"CENTER_NAME = {CENTER_NAME}",
             f"REF_FRAME = {REF_FRAME}", f"TIME_SYSTEM = {time_system}",
             f"START_TIME = {stamps[0]:{fmt}}", f"STOP_TIME = {stamps[-1]:{fmt}}", "META_STOP", "",
             "COMMENT EPOCH X Y Z (km) X_DOT Y_DOT Z_DOT (km/s)"]
    for stamp, r, v in zip(stamps, ephemeris.position_km, ephemeris.velocity_kmps, strict=True):
        lines.append(f"{stamp:{fmt}} " + " ".join(_number(x) for x in (*r, *v)))
    return "\n".join(lines) + "\n"


def _header_comments(data: dict[str, Any], name: str, folder: Path) -> list[str]:
    obj = "centre of mass" if name == "cm" else f"satellite {name[3:]}"
    mu = float(data["units"]["mu_E_m3ps2"])
    return [f"Planned trajectory of the {obj} of the tethered formation {data['problem']},",
            f"from {folder.name}/profile.csv of a verified solve (tetherplan {__version__}): Hill's problem,",
            f"Earth gravitational parameter {mu:.10g} m^3/s^2, circular Earth orbit about the Sun."]


def write_oem(folder: str | Path, out_dir: str | Path | None = None, *, epoch: datetime = DEFAULT_EPOCH,
              time_system: str = "UTC", creation_date: datetime | None = None) -> list[Path]:
    """Write one OEM per object (the CM, then each satellite) of a results folder; returns the paths.

    Parameters
    ----------
    folder
        Results folder written by ``tetherplan solve`` (``profile.csv`` and ``summary.json``).
    out_dir
        Folder of the messages (default ``folder/oem``).
    epoch
        Epoch of ``t = 0`` (naive, in ``time_system``; default :data:`DEFAULT_EPOCH`).
    time_system
        One of :data:`TIME_SYSTEMS`.
    creation_date
        ``CREATION_DATE`` of the messages, UTC (default: now).
    """
    if time_system not in TIME_SYSTEMS:
        raise InputError(f"time system {time_system!r}: choose one of {', '.join(TIME_SYSTEMS)}")
    if epoch.tzinfo is not None:
        epoch = parse_epoch(epoch.isoformat(), time_system)
    src = Path(folder)
    data = load_summary(src)
    profile = load_profile(src)
    mapping = UniformRotation(float(data["units"]["n_radps"]), hill_x_longitude_rad(epoch))
    created = creation_date or datetime.now(UTC).replace(tzinfo=None)
    frame = _frame_comments(mapping, epoch, time_system)
    out = Path(out_dir) if out_dir is not None else src / "oem"
    paths = []
    for hill in hill_ephemerides(profile):
        text = oem_text(to_eme2000(hill, mapping), problem=data["problem"], epoch=epoch,
                        time_system=time_system, comments=_header_comments(data, hill.name, src),
                        frame_comments=frame, creation_date=created)
        path = out / f"{safe_name(data['problem'])}-{hill.name}.oem"
        write_text_atomic(path, text)
        paths.append(path)
    return paths
