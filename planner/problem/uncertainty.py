"""Uncertainty files: the truth model, what is uncertain and by how much, and the closed loop's gains.

A TOML file, validated like problem files (every error one line naming the file and the key)::

    description = "..."              # one line, optional
    samples = 1000                   # default sample count (--samples overrides)
    seed = 20261218                  # sample i is a function of (seed, i) alone
    model = "full"                   # a shipped model or a model file; or a [model] table instead
    distribution = "normal"          # "normal": values are standard deviations; "uniform": half-widths

    [initial]                        # per axis, each independently
    cm_position_km = 1.0
    cm_velocity_mps = 1.0e-4
    satellite_position_m = 0.5       # each satellite, before the lengths are imposed
    satellite_velocity_mps = 1.0e-6
    spin_rate_fraction = 0.005       # relative error of the initial spin rate
    tether_length_m = 0.5            # each tether's deployed length

    [satellites]
    mass_fraction = 0.01             # relative, each satellite
    area_fraction = 0.01             # relative, each satellite (solar pressure)
    reflectivity = 0.02              # absolute Cr, clipped to [1, 2]

    [reels]                          # the controller of planner.simulation.closed_loop
    length_noise_m = 0.05            # length-measurement noise, each tick
    rate_noise_mps = 1.0e-6          # rate-command noise, each tick
    period_s = 21600.0               # controller tick
    length_gain_per_s = 1.0e-5       # k_l
    rate_gain_per_s = 4.0e-5         # k_r

    [station_keeping]
    mode = "continuous"              # "continuous", "impulsive" or "off" (the plan's own u_sk only)
    rate_n = 5.0                     # continuous: closed-loop eigenvalue magnitude k (multiples of n)
    interval_days = 7.0              # impulsive (required there, only there): days between burns
    execution_fraction = 0.01        # relative execution error, each axis

    [simulation]
    rtol = 1.0e-8                    # integrator tolerance of every sample

Each section may set its own ``distribution``. Every key is optional (zero uncertainty).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from planner.errors import InputError, ProblemFileError
from planner.problem.catalog import packaged_file
from planner.problem.model_files import load_model, model_section
from planner.problem.reader import Table, parse_toml, read_bounded
from planner.problem.spec import ModelSpec

DISTRIBUTIONS = ("normal", "uniform")
SK_MODES = ("continuous", "impulsive", "off")
SK_INTERVAL_DAYS = (0.1, 30.0)
"""Accepted burn intervals of impulsive station keeping (days): at least 2.4 hours (ten burns a day
at most), and short enough that every targeting span (up to two intervals) stays well
below the 91-day half-period of the out-of-plane motion about L2, where the targeting is singular
(:mod:`planner.simulation.impulsive`)."""
MAX_SAMPLES = 1_000_000
SHIPPED_UNCERTAINTY = ("default", "fast-spin", "impulsive", "planning", "srp")
"""Uncertainty files shipped in ``problems/uncertainty/`` (usable by name)."""


@dataclass(frozen=True)
class Spread:
    """One uncertain quantity: its size (a standard deviation or a half-width) and distribution."""

    size: float = 0.0
    distribution: str = "normal"

    def draw(self, rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
        """Offsets of this spread: ``size`` times a standard normal, or times a uniform on ``[-1, 1]``."""
        unit = rng.standard_normal(shape) if self.distribution == "normal" else rng.uniform(-1.0, 1.0, shape)
        return self.size * unit


@dataclass(frozen=True)
class ReelControl:
    """The reel controller (SI): gains, tick and the two noise levels."""

    length_noise_m: Spread = field(default_factory=Spread)
    rate_noise_mps: Spread = field(default_factory=Spread)
    period_s: float = 21600.0
    length_gain_per_s: float = 0.0
    rate_gain_per_s: float = 0.0


@dataclass(frozen=True)
class StationKeeping:
    """CM station keeping: ``continuous`` (the Hill tracker), ``impulsive`` (a targeting burn every
    ``interval_days``) or ``off``."""

    mode: str = "off"
    rate_n: float = 5.0
    execution_fraction: Spread = field(default_factory=Spread)
    interval_days: float | None = None


@dataclass(frozen=True)
class UncertaintySpec:
    """A validated uncertainty file (see the module docstring)."""

    model: ModelSpec
    samples: int = 100
    seed: int = 0
    cm_position_km: Spread = field(default_factory=Spread)
    cm_velocity_mps: Spread = field(default_factory=Spread)
    satellite_position_m: Spread = field(default_factory=Spread)
    satellite_velocity_mps: Spread = field(default_factory=Spread)
    spin_rate_fraction: Spread = field(default_factory=Spread)
    tether_length_m: Spread = field(default_factory=Spread)
    mass_fraction: Spread = field(default_factory=Spread)
    area_fraction: Spread = field(default_factory=Spread)
    reflectivity: Spread = field(default_factory=Spread)
    reels: ReelControl = field(default_factory=ReelControl)
    station_keeping: StationKeeping = field(default_factory=StationKeeping)
    rtol: float = 1e-8
    description: str = ""
    source: str = "<string>"


def _spread(t: Table, name: str, unit: str, dist: str, limit: float) -> Spread:
    size = t.number(name, unit, default=0.0, check=lambda x: 0.0 <= x <= limit,
                    what=f"a number in [0, {limit:g}]")
    return Spread(float(size or 0.0), dist)


def _distribution(t: Table, default: str) -> str:
    return t.choice("distribution", DISTRIBUTIONS, default) or default


def _section(top: Table, name: str) -> Table:
    return top.table(name) or Table({}, top.path, name)


def _model(top: Table, n_satellites: int) -> ModelSpec:
    if top.has("model") and isinstance(top.data["model"], dict):
        return model_section(top.table("model"), n_satellites, "uncertainty")
    name = top.string("model", default="planning") or "planning"
    try:
        return load_model(name, n_satellites)
    except ProblemFileError:
        raise
    except ValueError as exc:
        raise top.error("model", str(exc)) from None


def parse_uncertainty(text: str, source: str, n_satellites: int) -> UncertaintySpec:
    """Validate an uncertainty file's text; ``n_satellites`` broadcasts the model's per-satellite values."""
    top = Table(parse_toml(text, source, "uncertainty"), source)
    description = top.string("description", default="") or ""
    samples = top.integer("samples", 1, MAX_SAMPLES, 100)
    seed = top.integer("seed", 0, 2**63 - 1, 0)
    model = _model(top, n_satellites)
    dist = _distribution(top, "normal")
    ini = _section(top, "initial")
    d = _distribution(ini, dist)
    initial = {"cm_position_km": _spread(ini, "cm_position_km", "km", d, 1e4),
               "cm_velocity_mps": _spread(ini, "cm_velocity_mps", "m/s", d, 10.0),
               "satellite_position_m": _spread(ini, "satellite_position_m", "m", d, 100.0),
               "satellite_velocity_mps": _spread(ini, "satellite_velocity_mps", "m/s", d, 1e-2),
               "spin_rate_fraction": _spread(ini, "spin_rate_fraction", "", d, 0.5),
               "tether_length_m": _spread(ini, "tether_length_m", "m", d, 100.0)}
    ini.finish()
    sat = _section(top, "satellites")
    d = _distribution(sat, dist)
    sats = {"mass_fraction": _spread(sat, "mass_fraction", "", d, 0.5),
            "area_fraction": _spread(sat, "area_fraction", "", d, 0.5),
            "reflectivity": _spread(sat, "reflectivity", "", d, 0.5)}
    sat.finish()
    reels = _reels(_section(top, "reels"), dist)
    sk = _station_keeping(_section(top, "station_keeping"), dist)
    sim = _section(top, "simulation")
    rtol = sim.number("rtol", default=1e-8, check=lambda x: 1e-13 <= x <= 1e-4,
                      what="a tolerance in [1e-13, 1e-4]")
    sim.finish()
    top.finish()
    return UncertaintySpec(model=model, samples=samples, seed=seed, **initial, **sats, reels=reels,
                           station_keeping=sk, rtol=float(rtol or 1e-8), description=description,
                           source=source)


def _reels(t: Table, dist: str) -> ReelControl:
    d = _distribution(t, dist)
    out = ReelControl(
        length_noise_m=_spread(t, "length_noise_m", "m", d, 100.0),
        rate_noise_mps=_spread(t, "rate_noise_mps", "m/s", d, 1e-2),
        period_s=float(t.number("period_s", "s", default=21600.0, check=lambda x: 1.0 <= x <= 1e7,
                                what="a period in [1, 1e7]") or 21600.0),
        length_gain_per_s=float(t.nonnegative("length_gain_per_s", "1/s", default=0.0) or 0.0),
        rate_gain_per_s=float(t.nonnegative("rate_gain_per_s", "1/s", default=0.0) or 0.0))
    if out.rate_gain_per_s * out.period_s > 1.0:
        raise t.error("rate_gain_per_s", f"expected rate_gain_per_s * period_s <= 1 (a stable digital loop), "
                                         f"got {out.rate_gain_per_s * out.period_s:.3g}")
    t.finish()
    return out


def _station_keeping(t: Table, dist: str) -> StationKeeping:
    d = _distribution(t, dist)
    mode = t.choice("mode", SK_MODES, "off") or "off"
    low, high = SK_INTERVAL_DAYS
    interval = t.number("interval_days", "days", required=mode == "impulsive",
                        check=lambda x: low <= x <= high, what=f"a burn interval in [{low:g}, {high:g}]")
    if interval is not None and mode != "impulsive":
        raise t.error("interval_days", f'applies to mode = "impulsive" only, not {mode!r}')
    if t.has("rate_n") and mode == "impulsive":
        raise t.error("rate_n", 'applies to mode = "continuous" only; impulsive burns are set by '
                                'interval_days')
    out = StationKeeping(
        mode=mode,
        rate_n=float(t.number("rate_n", "n", default=5.0, check=lambda x: 0.0 < x <= 1e3,
                              what="a rate in (0, 1000]") or 5.0),
        execution_fraction=_spread(t, "execution_fraction", "", d, 0.5),
        interval_days=None if interval is None else float(interval))
    t.finish()
    return out


def load_uncertainty(path: str | Path, n_satellites: int) -> UncertaintySpec:
    """Read and validate an uncertainty file (one-line :class:`~planner.errors.InputError` otherwise).

    A name out of :data:`SHIPPED_UNCERTAINTY` is the installed copy of ``problems/uncertainty/NAME.toml``
    (its ``source`` is the name); any other file is read as a problem file is (a regular UTF-8 file of at
    most :data:`~planner.problem.reader.MAX_FILE_BYTES` bytes).
    """
    if str(path) in SHIPPED_UNCERTAINTY:
        resource = packaged_file(f"uncertainty/{path}")
        if resource is None:
            raise InputError(f"the shipped uncertainty file {str(path)!r} is missing from the installation")
        # Recorded by its name (montecarlo.json, summary.json), not by where the package is installed.
        return parse_uncertainty(resource.read_text("utf-8"), str(path), n_satellites)
    return parse_uncertainty(read_bounded(Path(path), str(path), "uncertainty file"), str(path), n_satellites)


def perturbed_masses(masses: tuple[float, ...], fractions: np.ndarray) -> tuple[float, ...]:
    """Masses with drawn fractional errors, ``m (1 + e)``, never below 1 % of the nominal value."""
    return tuple(float(m * max(1.0 + e, 0.01)) for m, e in zip(masses, fractions, strict=True))


def perturbed_surfaces(model: ModelSpec, area_fractions: np.ndarray,
                       reflectivity_offsets: np.ndarray) -> ModelSpec:
    """The model's Sun-facing areas ``A (1 + e_A)`` and reflectivities ``Cr + e_C`` (clipped to [1, 2]);
    unchanged without solar pressure, the only force they enter."""
    if not model.srp:
        return model
    area = tuple(float(a * (1.0 + e)) for a, e in zip(model.area_m2, area_fractions, strict=True))
    refl = tuple(float(np.clip(c + e, 1.0, 2.0)) for c, e in zip(model.reflectivity, reflectivity_offsets,
                                                                 strict=True))
    return replace(model, area_m2=area, reflectivity=refl)
