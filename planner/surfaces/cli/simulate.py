"""``tetherplan simulate``: forward-simulate a formation on a reference orbit under a reel law.

    tetherplan simulate [--problem NAME|FILE] [--law constant|exponential|cosine]
                        [--from-m L0] [--to-m L1] [--rate-mps R] [--duration-days D]
                        [--spin-n W | --spin-radps W] [--tilt-deg A] [--mass-kg M]
                        [--orbit l2|lyapunov|halo|vertical] [--ax-km A] [--az-km A]
                        [--ramp-days D] [--rtol R] [--samples N] [--csv FILE]

Defaults are the founding paper's regime: three 100 kg satellites in an equilateral triangle
reeled from 1000 m to 2000 m, inertial spin 16 n about an axis tilted 5 deg from +z, CM at
L2, over 2 Hill time units (116.3 days). Prints a summary; ``--csv`` writes the trajectory in
the column format of ``profile.csv`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics.constants import DEFAULT_UNITS, Units
from planner.physics.formation import DegenerateFormationError
from planner.problem import reels
from planner.problem.files import load_problem
from planner.problem.initial import triangle_state
from planner.problem.reference import reference_orbit
from planner.problem.spec import FormationSpec, OrbitSpec, Problem, tilt_azimuth_normal
from planner.simulation.simulator import simulate
from planner.simulation.trajectory import Trajectory
from planner.surfaces.trajectory_csv import write_trajectory_csv

_HELP = """Simulate the coupled CM and formation motion with the forward simulator. The reel law
takes every tether from --from-m to --to-m: 'constant' at --rate-mps (default: the rate that
finishes at the end of the run; the rate is on from t = 0 and stops impulsively unless
--ramp-days gives smooth ramps), 'exponential'
l0 exp(c t) (c = rate / l0 with --rate-mps, else the rate that finishes at the end), 'cosine'
with zero end rates over the whole run. With --problem the formation, orbit and duration come
from a problem file (name or path); the reel goes from its initial to its final lengths."""

_DEFAULTS = {"from_m": 1000.0, "to_m": 2000.0, "duration_days": None, "spin_n": 16.0, "tilt_deg": 5.0,
             "mass_kg": 100.0, "orbit": "l2"}
_FORMATION_OPTIONS = ("from_m", "spin_n", "spin_radps", "tilt_deg", "mass_kg", "orbit", "ax_km", "az_km")


def register(subparsers: Any) -> None:
    """Add the ``simulate`` sub-command."""
    p = subparsers.add_parser("simulate", help="forward-simulate a reel law", description=_HELP,
                              epilog="The CSV columns: docs/outputs.md; the equations integrated: "
                                     "docs/model.md.")
    p.add_argument("--problem", metavar="NAME|FILE", help="take formation, orbit and duration from a problem")
    p.add_argument("--law", choices=("constant", "exponential", "cosine"), help="reel law (default constant)")
    p.add_argument("--from-m", type=float, metavar="L0", help="initial side length, m (default 1000)")
    p.add_argument("--to-m", type=float, metavar="L1", help="final side length, m (default 2000)")
    p.add_argument("--rate-mps", type=float, metavar="R", help="reel speed, m/s (constant/exponential laws)")
    p.add_argument("--ramp-days", type=float, metavar="D",
                   help="constant law: smooth rate ramps of D days at start and stop (default: impulsive)")
    p.add_argument("--duration-days", type=float, metavar="D", help="simulated time, days (default 2/n)")
    spin = p.add_mutually_exclusive_group()
    spin.add_argument("--spin-n", type=float, metavar="W", help="inertial spin, multiples of n (default 16)")
    spin.add_argument("--spin-radps", type=float, metavar="W", help="inertial spin, rad/s")
    p.add_argument("--tilt-deg", type=float, metavar="A", help="spin axis tilt from +z, deg (default 5)")
    p.add_argument("--mass-kg", type=float, metavar="M", help="mass of each satellite, kg (default 100)")
    p.add_argument("--orbit", choices=("l2", "lyapunov", "halo", "vertical"),
                   help="CM reference orbit (default l2)")
    p.add_argument("--ax-km", type=float, metavar="A", help="Ax of a Lyapunov orbit, km")
    p.add_argument("--az-km", type=float, metavar="A", help="Az of a halo or vertical orbit, km")
    p.add_argument("--rtol", type=float, default=1e-12, help="integrator relative tolerance (default 1e-12)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    p.add_argument("--samples", type=int, metavar="N",
                   help="output N evenly spaced times (default: the integrator's steps)")
    p.add_argument("--csv", metavar="FILE", help="write the trajectory as CSV (the columns of profile.csv)")
    p.set_defaults(handler=run)


def _value(args: argparse.Namespace, name: str) -> Any:
    value = getattr(args, name)
    return _DEFAULTS.get(name) if value is None else value


def _check_finite(args: argparse.Namespace) -> None:
    for name in ("from_m", "to_m", "rate_mps", "duration_days", "spin_n", "spin_radps", "tilt_deg", "mass_kg",
                 "ax_km", "az_km", "rtol", "ramp_days"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise InputError(f"--{name.replace('_', '-')} must be a finite number, not {value!r}")
    for name in ("from_m", "to_m", "rate_mps", "duration_days", "mass_kg", "ax_km", "az_km", "ramp_days"):
        value = getattr(args, name)
        if value is not None and value <= 0.0:
            raise InputError(f"--{name.replace('_', '-')} must be positive, not {value!r}")
    if args.samples is not None and not 2 <= args.samples <= 10_000_000:
        raise InputError(f"--samples must be an integer from 2 to 10000000, not {args.samples!r}")
    if not 0.0 < args.rtol < 1e-2:
        raise InputError(f"--rtol must lie in (0, 0.01), not {args.rtol!r}")


def _orbit_spec(args: argparse.Namespace) -> OrbitSpec:
    family = _value(args, "orbit")
    if family == "l2":
        if args.ax_km is not None or args.az_km is not None:
            raise InputError("--ax-km/--az-km need --orbit lyapunov, halo or vertical")
        return OrbitSpec("l2")
    if family == "lyapunov":
        if args.ax_km is None or args.az_km is not None:
            raise InputError("--orbit lyapunov needs --ax-km (and no --az-km)")
        return OrbitSpec("lyapunov", "ax_km", float(args.ax_km))
    if args.az_km is None or args.ax_km is not None:
        raise InputError(f"--orbit {family} needs --az-km (and no --ax-km)")
    return OrbitSpec(family, "az_km", float(args.az_km))


def _command_line_problem(args: argparse.Namespace, units: Units) -> tuple[FormationSpec, OrbitSpec, float]:
    """Formation, orbit and duration (s) from the command-line options."""
    tilt = float(_value(args, "tilt_deg"))
    if not 0.0 <= tilt < 180.0:
        raise InputError(f"--tilt-deg must lie in [0, 180), not {tilt!r}")
    spin = args.spin_radps if args.spin_radps is not None else units.rate_to_radps(_value(args, "spin_n"))
    L0 = float(_value(args, "from_m"))
    mass = float(_value(args, "mass_kg"))
    spec = FormationSpec(masses_kg=(mass,) * 3, tethers=((1, 2), (2, 0), (0, 1)), initial_lengths_m=(L0,) * 3,
                         initial_rates_mps=(0.0,) * 3, spin_rate_radps=float(spin),
                         normal=tilt_azimuth_normal(tilt, 0.0))
    days = args.duration_days
    duration_s = units.time_to_s(2.0) if days is None else days * 86400.0
    return spec, _orbit_spec(args), duration_s


def _from_problem(args: argparse.Namespace) -> tuple[Problem, np.ndarray]:
    given = [f"--{n.replace('_', '-')}" for n in _FORMATION_OPTIONS if getattr(args, n) is not None]
    if given:
        raise InputError(f"{', '.join(given)} cannot be combined with --problem (the problem file sets them)")
    problem = load_problem(args.problem)
    final = problem.final.lengths_m
    l1 = np.asarray(final if final is not None else problem.formation.initial_lengths_m, float)
    if args.to_m is not None:
        l1 = np.full(problem.n_tethers, float(args.to_m))
    return problem, l1


def _reel(law: str, l0: np.ndarray, l1: np.ndarray, args: argparse.Namespace, duration_hill: float,
          units: Units) -> reels.ReelProfile:
    moving = np.abs(l1 - l0) > 0.0
    rate_mps = args.rate_mps
    if law == "cosine" or not np.any(moving):
        return reels.CosineReel(l0, l1, duration_hill)
    if law == "constant":
        ramp = 0.0 if args.ramp_days is None else units.days_to_hill(args.ramp_days)
        if ramp >= 0.5 * duration_hill:
            raise InputError("--ramp-days must be shorter than half of the simulated time")
        rate = (units.speed_mps_to_rel(rate_mps) if rate_mps is not None
                else np.max(np.abs(l1 - l0)) / (duration_hill - ramp))
        if ramp == 0.0:
            return reels.ConstantRateReel(l0, l1, rate)
        try:
            return reels.ramped_constant_rate(l0, l1, rate, ramp)
        except ValueError as exc:
            raise InputError(f"--ramp-days: {exc}") from exc
    if rate_mps is not None:
        return reels.ExponentialReel(l0, l1, units.speed_mps_to_rel(rate_mps) / l0)
    return reels.ExponentialReel.over_duration(l0, l1, duration_hill)


def _setup(args: argparse.Namespace) -> tuple[FormationSpec, OrbitSpec, Units, float, np.ndarray, str]:
    """Formation spec, orbit, units, duration (s), target lengths and law of the run."""
    if args.problem:
        problem, l1 = _from_problem(args)
        days = args.duration_days
        duration_s = problem.horizon.duration_s if days is None else days * 86400.0
        return problem.formation, problem.orbit, problem.units, duration_s, l1, args.law or problem.guess.law
    units = DEFAULT_UNITS
    spec, orbit, duration_s = _command_line_problem(args, units)
    return spec, orbit, units, duration_s, np.full(3, float(_value(args, "to_m"))), args.law or "constant"


def _lengths_text(lengths: np.ndarray) -> str:
    if np.allclose(lengths, lengths[0], rtol=1e-9, atol=0.0):
        return f"{lengths[0]:.6g} m"
    return "(" + ", ".join(f"{x:.6g}" for x in lengths) + ") m"


def _summary(tr: Trajectory, reference: Any, units: Units, law: str) -> list[str]:
    days = units.hill_to_days
    dev = np.linalg.norm(tr.R - reference.state(tr.t)[:, 0:3], axis=1)
    slack = "none" if tr.first_slack_time is None else f"{days(tr.first_slack_time):.6g} d"
    spin = tr.derived.spin_n
    return [
        f"simulated {days(float(tr.t[-1])):.6g} d ({float(tr.t[-1]):.6g} Hill time) with the {law} reel law, "
        f"lengths {_lengths_text(tr.l[0])} -> {_lengths_text(tr.l[-1])}",
        f"min tension: {tr.min_tension_N:.6g} N at {days(tr.min_tension_time):.6g} d "
        f"(tether {tr.min_tension_tether + 1})",
        f"first slack: {slack}",
        f"max tilt: {float(np.max(tr.derived.tilt_deg)):.6g} deg; "
        f"max libration: {float(np.max(tr.derived.libration_deg)):.6g} deg",
        f"spin: {spin[0]:.6g} n -> {spin[-1]:.6g} n",
        f"CM deviation from the reference: max {units.hill_to_km(float(dev.max())):.6g} km",
        f"max constraint drift: {float(np.max(tr.derived.drift)):.3g} (relative to the length)",
    ] + [f"reel impulse at {days(imp.t):.6g} d: {', '.join(f'{j:.3g}' for j in imp.impulse_Ns)} N s"
         + (" (negative: the tether would push, counted as slack)" if np.any(imp.impulse_Ns < 0) else "")
         for imp in tr.impulses]


def summary_record(tr: Trajectory, reference: Any, units: Units, law: str) -> dict[str, Any]:
    """The figures of :func:`_summary` as one JSON-ready object (SI units and days)."""
    days = units.hill_to_days
    dev = np.linalg.norm(tr.R - reference.state(tr.t)[:, 0:3], axis=1)
    spin = tr.derived.spin_n
    return {"law": law, "duration_days": days(float(tr.t[-1])), "duration_s": days(float(tr.t[-1])) * 86400.0,
            "lengths_start_m": tr.l[0].tolist(), "lengths_end_m": tr.l[-1].tolist(),
            "tension_min_N": tr.min_tension_N, "tension_min_time_days": days(tr.min_tension_time),
            "tension_min_tether": tr.min_tension_tether + 1,
            "first_slack_days": None if tr.first_slack_time is None else days(tr.first_slack_time),
            "max_tilt_deg": float(np.max(tr.derived.tilt_deg)),
            "max_libration_deg": float(np.max(tr.derived.libration_deg)),
            "spin_start_n": float(spin[0]), "spin_end_n": float(spin[-1]),
            "cm_deviation_max_km": units.hill_to_km(float(dev.max())),
            "max_constraint_drift": float(np.max(tr.derived.drift)),
            "impulses": [{"time_days": days(imp.t), "impulse_Ns": np.asarray(imp.impulse_Ns).tolist()}
                         for imp in tr.impulses]}


def run(args: argparse.Namespace) -> int:
    """Handler of ``tetherplan simulate``."""
    _check_finite(args)
    spec, orbit, units, duration_s, l1, law = _setup(args)
    duration_hill = units.time_to_hill(duration_s)
    l0 = np.asarray(spec.initial_lengths_m, float)
    if l1.size != l0.size:
        raise InputError(f"--to-m gives {l1.size} lengths for {l0.size} tethers")
    reel = _reel(law, l0, l1, args, duration_hill, units)
    reference = reference_orbit(orbit, units)
    formation = spec.formation(units)
    # The satellites start moving at the reel's initial rates (no impulse at t = 0).
    spin_n = units.rate_to_hill(spec.spin_rate_radps)
    state0 = triangle_state(formation, spec.initial_lengths_m, spec.normal, spec.phase_rad, spin_n,
                            reel.profile(0.0)[1], reference.state(0.0))
    try:
        t_eval = None if args.samples is None else np.linspace(0.0, duration_hill, args.samples)
        tr = simulate(formation, state0, reel, duration_hill, rtol=args.rtol, t_eval=t_eval)
    except DegenerateFormationError as exc:
        raise SolveError(f"simulation stopped: {exc}") from exc
    if not args.json:
        print("\n".join(_summary(tr, reference, units, law)))
    path = None
    if args.csv:
        try:
            path = write_trajectory_csv(args.csv, tr, units)
        except OSError as exc:
            raise InputError(f"cannot write {args.csv}: {exc.strerror or exc}") from exc
        if not args.json:
            print(f"wrote {path} ({tr.t.size} rows)")
    if args.json:
        record = summary_record(tr, reference, units, law)
        record["csv"] = None if path is None else str(path)
        print(json.dumps(record, indent=2, allow_nan=False))
    return 0

