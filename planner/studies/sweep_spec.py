"""Sweep specifications: the founding paper's parametric studies as data (TOML in, dataclasses out).

A sweep names a base problem, the parameters to vary (each key carries its unit), the mode
(``simulate`` under a prescribed reel law, or ``optimize``) and the metrics to record. The
runs are the Cartesian product of the parameter values (``combine = "grid"``, last key
varying fastest) or their element-wise pairing (``combine = "zip"``). Loading validates
everything that can be checked without simulating; every failure is a
:class:`planner.errors.ProblemFileError` naming the file and the dotted key.

Schema (``*`` = required)::

    name*          string of [a-z0-9-]
    description*   one-line string
    base_problem*  a named problem (``tetherplan list``) or a path to a problem file,
                   relative to the sweep file
    mode           "simulate" (default) | "optimize"
    combine        "grid" (default) | "zip"
    metrics        subset of METRICS (default: all of the mode)
    export_trajectories = false   per-run trajectory CSV (the columns of profile.csv), at most
                   export_rows = 2001 evenly spaced rows of the metric grid
    [parameters]*  NAME = [v1, v2, ...] | { start = a, stop = b, num = n, spacing = "linear"|"log" }
                   with NAME one of PARAMETERS (units in the names)
    [baseline]     parameter values of the run that CM deviations are compared with
                   (default: the first run)
    [simulate]     reel_law = "constant" (default, the paper's) | "exponential" | "cosine"
                   reel_rate_mps | duration_days   (mean reel speed |l1 - l0| / duration, or the
                                                    duration; default: the base problem's horizon)
                   hold_days = 0      (simulate on with the reels stopped)
                   horizon_days       (or: a fixed simulated span for every run, >= the maneuver)
                   rtol = 1e-10       (integrator relative tolerance)
                   samples_per_spin = 100  (metric grid: samples per inertial spin period)
                   cm_sample_days = 1.0    (spacing of the stored CM deviation history)
    [optimize]     intervals, degree  (default: the base problem's mesh)
                   continuation = true (warm-start each run from its solved predecessor in its chain)
                   continuation_along = NAME (the parameter a chain varies; default: the last one)
                   horizon_days       (measure the plan over this window: after the maneuver the
                                       reels and the station keeping stop and the formation spins
                                       freely, as in a simulate-mode run with horizon_days)
                   samples_per_spin = 100
                   max_refinements = 0 (re-solve on a doubled mesh while the replay disagrees, as
                                       tetherplan solve does; planner.solving.verified_solve)
"""

from __future__ import annotations

import difflib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from planner.errors import InputError, ProblemFileError
from planner.problem.files import NAME_PATTERN, load_problem
from planner.problem.reader import Table, parse_toml, read_bounded, show
from planner.problem.spec import Problem

Mode = Literal["simulate", "optimize"]

PARAMETERS: dict[str, str] = {
    "spin_rate_n": "initial inertial spin rate, multiples of n",
    "spin_rate_radps": "initial inertial spin rate, rad/s",
    "orbit_az_km": "Az of the reference orbit (halo or vertical), km",
    "orbit_ax_km": "Ax of the reference orbit (Lyapunov), km",
    "initial_length_m": "initial length of every tether, m",
    "final_length_m": "final length of every tether, m",
    "reel_rate_mps": "mean reel speed |l1 - l0| / duration, m/s",
    "duration_days": "maneuver duration, days",
    "rtol": "integrator relative tolerance (simulate; measures the noise floor)",
}
"""Parameters a sweep can vary and their meaning (the unit is the key's suffix)."""

POSITIVE = frozenset(PARAMETERS) - {"spin_rate_n", "spin_rate_radps"}

SIMULATE_METRICS = ("min_tension", "first_slack", "max_libration", "spin_range", "cm_deviation_baseline",
                    "cm_deviation_reference", "station_keeping_dv")
OPTIMIZE_METRICS = (*SIMULATE_METRICS, "objective", "status", "iterations", "verification")
METRICS = OPTIMIZE_METRICS
"""Metric groups; each maps to one or more table columns (see :mod:`planner.studies.sweep_run`)."""

REEL_LAWS = ("constant", "exponential", "cosine")
EXECUTORS = ("serial", "process", "dask")
"""Where a sweep's runs can execute (``tetherplan sweep --executor``)."""
MAX_RUNS = 10_000


@dataclass(frozen=True)
class ParameterAxis:
    """One swept parameter and its values, in the unit of its name."""

    name: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class SimulateSettings:
    """How a simulate-mode run turns a problem into a forward simulation."""

    reel_law: str = "constant"
    reel_rate_mps: float | None = None
    duration_days: float | None = None
    hold_days: float = 0.0
    horizon_days: float | None = None
    rtol: float = 1e-10
    samples_per_spin: int = 100
    cm_sample_days: float = 1.0


@dataclass(frozen=True)
class OptimizeSettings:
    """Mesh and continuation of optimize-mode runs."""

    intervals: int | None = None
    degree: int | None = None
    continuation: bool = True
    horizon_days: float | None = None
    samples_per_spin: int = 100
    continuation_along: str | None = None
    max_refinements: int = 0


@dataclass(frozen=True)
class RunSpec:
    """One run: its 0-based index in the sweep, its id and its parameter values."""

    index: int
    run_id: str
    values: tuple[tuple[str, float], ...]

    def value(self, name: str) -> float | None:
        """The value of ``name`` in this run, ``None`` if it is not swept."""
        return dict(self.values).get(name)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep. ``problem`` is the loaded base problem."""

    name: str
    description: str
    base_problem: str
    problem: Problem
    mode: Mode
    combine: str
    axes: tuple[ParameterAxis, ...]
    metrics: tuple[str, ...]
    baseline: tuple[tuple[str, float], ...] | None = None
    simulate: SimulateSettings = field(default_factory=SimulateSettings)
    optimize: OptimizeSettings = field(default_factory=OptimizeSettings)
    source: str = "<memory>"
    export_trajectories: bool = False
    export_rows: int = 2001

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Swept parameter names in file order."""
        return tuple(a.name for a in self.axes)

    def runs(self) -> tuple[RunSpec, ...]:
        """Every run in sweep order (grid: the last parameter varies fastest)."""
        names = self.parameter_names
        if self.combine == "zip":
            combos: list[tuple[float, ...]] = list(zip(*(a.values for a in self.axes), strict=True))
        else:
            combos = list(itertools.product(*(a.values for a in self.axes)))
        return tuple(RunSpec(i, f"run-{i:04d}", tuple(zip(names, c, strict=True)))
                     for i, c in enumerate(combos))

    def baseline_index(self) -> int:
        """Index of the baseline run (the first run unless ``[baseline]`` names another)."""
        if self.baseline is None:
            return 0
        want = dict(self.baseline)
        for run in self.runs():
            if all(math.isclose(run.value(k) or math.nan, v, rel_tol=1e-12) for k, v in want.items()):
                return run.index
        raise ProblemFileError(self.source, "baseline", "names no run of the sweep")

    def chains(self) -> tuple[tuple[int, ...], ...]:
        """Continuation chains: runs that differ only in the continuation parameter, in its file order.

        The parameter is ``optimize.continuation_along`` (default: the last one). In simulate
        mode (or without continuation) every run is its own chain.
        """
        runs = self.runs()
        if self.mode != "optimize" or not self.optimize.continuation or self.combine == "zip":
            return tuple((r.index,) for r in runs)
        along = self.optimize.continuation_along or self.parameter_names[-1]
        groups: dict[tuple[tuple[str, float], ...], list[int]] = {}
        for r in runs:
            groups.setdefault(tuple(v for v in r.values if v[0] != along), []).append(r.index)
        return tuple(tuple(g) for g in groups.values())


def _values(table: Table, name: str) -> tuple[float, ...]:
    raw = table.raw(name)
    check = (lambda x: x > 0.0) if name in POSITIVE else None
    what = "a positive number" if name in POSITIVE else "a number"
    if isinstance(raw, list):
        values = table.numbers(name, None, check=check, what=what, scalar_ok=False)
        assert values is not None
        return values
    if not isinstance(raw, dict):
        raise table.error(name, "expected an array of values or a table {start, stop, num, spacing}")
    sub = table.table(name)
    assert sub is not None
    start = sub.number("start", required=True, check=check, what=what)
    stop = sub.number("stop", required=True, check=check, what=what)
    num = sub.integer("num", 1, MAX_RUNS, 0)
    if num < 1:
        raise sub.error("num", "missing required key (number of values, >= 1)")
    spacing = sub.choice("spacing", ("linear", "log"), "linear")
    sub.finish()
    assert start is not None and stop is not None
    if spacing == "log":
        if start <= 0.0 or stop <= 0.0:
            raise sub.error("spacing", "log spacing needs positive start and stop")
        return tuple(float(x) for x in np.geomspace(start, stop, num))
    return tuple(float(x) for x in np.linspace(start, stop, num))


def _axes(table: Table) -> tuple[ParameterAxis, ...]:
    axes = []
    for name in list(table.data):
        if name not in PARAMETERS:
            close = difflib.get_close_matches(name, list(PARAMETERS), n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise table.error(name, f"unknown parameter; {hint}expected one of {', '.join(PARAMETERS)}")
        values = _values(table, name)
        if len(set(values)) != len(values):
            raise table.error(name, "expected distinct values")
        axes.append(ParameterAxis(name, values))
    if not axes:
        raise ProblemFileError(table.path, table.prefix, "expected at least one parameter to vary")
    names = {a.name for a in axes}
    for a, b in (("spin_rate_n", "spin_rate_radps"), ("reel_rate_mps", "duration_days"),
                 ("orbit_az_km", "orbit_ax_km")):
        if a in names and b in names:
            raise table.error(b, f"give only one of {a} and {b}")
    return tuple(axes)


def _simulate(table: Table | None) -> SimulateSettings:
    if table is None:
        return SimulateSettings()
    law = table.choice("reel_law", REEL_LAWS, "constant")
    rate = table.positive("reel_rate_mps", "m/s")
    days = table.positive("duration_days", "days")
    if rate is not None and days is not None:
        raise table.error("duration_days", "give only one of reel_rate_mps and duration_days")
    if table.has("hold_days") and table.has("horizon_days"):
        raise table.error("horizon_days", "give only one of hold_days and horizon_days")
    rtol = table.number("rtol", default=1e-10, check=lambda x: 1e-14 <= x <= 1e-6,
                        what="a number in [1e-14, 1e-6]")
    out = SimulateSettings(
        reel_law=str(law), reel_rate_mps=rate, duration_days=days,
        hold_days=float(table.nonnegative("hold_days", "days", default=0.0) or 0.0),
        horizon_days=table.positive("horizon_days", "days"), rtol=float(rtol or 1e-10),
        samples_per_spin=table.integer("samples_per_spin", 8, 10_000, 100),
        cm_sample_days=float(table.positive("cm_sample_days", "days", default=1.0) or 1.0))
    table.finish()
    return out


def _optimize(table: Table | None) -> OptimizeSettings:
    if table is None:
        return OptimizeSettings()
    intervals = table.integer("intervals", 1, 5000, 0) or None
    degree = table.integer("degree", 1, 9, 0) or None
    out = OptimizeSettings(intervals, degree, table.boolean("continuation", True),
                           table.positive("horizon_days", "days"),
                           table.integer("samples_per_spin", 8, 10_000, 100),
                           table.choice("continuation_along", PARAMETERS),
                           table.integer("max_refinements", 0, 5, 0))
    table.finish()
    return out


def _metrics(top: Table, mode: str) -> tuple[str, ...]:
    allowed = SIMULATE_METRICS if mode == "simulate" else OPTIMIZE_METRICS
    raw = top.raw("metrics")
    if raw is None:
        return allowed
    if not isinstance(raw, list) or not raw or not all(isinstance(m, str) for m in raw):
        raise top.error("metrics", f"expected a non-empty array of metric names out of {', '.join(allowed)}")
    for i, m in enumerate(raw):
        if m not in allowed:
            raise top.error(f"metrics[{i + 1}]",
                            f"expected one of {', '.join(allowed)} ({mode} mode), got {show(m)}")
    return tuple(dict.fromkeys(raw))


def _baseline(table: Table | None, axes: tuple[ParameterAxis, ...]) -> tuple[tuple[str, float], ...] | None:
    if table is None:
        return None
    swept = {a.name: a for a in axes}
    out = []
    for name in list(table.data):
        if name not in swept:
            raise table.error(name, f"expected a swept parameter ({', '.join(swept)})")
        value = table.number(name, required=True)
        assert value is not None
        out.append((name, value))
    return tuple(out) or None


def _base_problem(top: Table, base_dir: Path | None) -> tuple[str, Problem]:
    base = top.string("base_problem", required=True)
    assert base is not None
    is_path = "/" in base or "\\" in base or base.endswith(".toml")
    if is_path and base_dir is not None and not Path(base).is_absolute():
        base = str(base_dir / base)
    elif not is_path and not NAME_PATTERN.match(base):
        raise top.error("base_problem",
                        f"expected a problem name ([a-z0-9-]) or a .toml path, got {show(base)}")
    try:
        return base, load_problem(base)
    except ProblemFileError:
        raise
    except InputError as exc:
        raise top.error("base_problem", str(exc)) from None


def _check_against_problem(top: Table, spec: SweepSpec) -> None:
    problem = spec.problem
    names = set(spec.parameter_names)
    if names & {"orbit_az_km", "orbit_ax_km"} and problem.orbit.family == "l2":
        raise top.error("parameters", "orbit amplitudes need a base problem on a periodic orbit, not at L2")
    if "orbit_az_km" in names and problem.orbit.family == "lyapunov":
        raise top.error("parameters.orbit_az_km", "a Lyapunov orbit is planar; vary orbit_ax_km")
    if not problem.formation.graph().is_triangle() and names & {"initial_length_m", "final_length_m"}:
        raise top.error("parameters", "tether lengths can only be varied for a triangle of three tethers")
    if spec.mode == "simulate":
        fixed = spec.simulate
        if names & {"reel_rate_mps", "duration_days"} and (fixed.reel_rate_mps or fixed.duration_days):
            raise top.error("simulate", "reel_rate_mps/duration_days are swept; remove them from [simulate]")
    elif "rtol" in names:
        raise top.error("parameters.rtol", "rtol is a simulate-mode parameter")
    along = spec.optimize.continuation_along
    if along is not None and along not in names:
        raise top.error("optimize.continuation_along", f"expected a swept parameter ({', '.join(names)})")


def parse_sweep(text: str, source: str = "<string>", base_dir: Path | None = None) -> SweepSpec:
    """Parse and validate the TOML text of a sweep file (relative base-problem paths from ``base_dir``).

    Raises
    ------
    ProblemFileError
        On a syntax error, an unknown, missing or mistyped key, or an inconsistent sweep.
    """
    data = parse_toml(text, source, "sweep file")
    top = Table(data, source)
    name = top.string("name", required=True)
    if name is None or not NAME_PATTERN.match(name):
        raise top.error("name", f"expected 1-64 characters of [a-z0-9-], got {show(name)}")
    description = top.string("description", required=True) or ""
    base, problem = _base_problem(top, base_dir)
    mode = top.choice("mode", ("simulate", "optimize"), "simulate")
    combine = top.choice("combine", ("grid", "zip"), "grid")
    params = top.table("parameters", required=True)
    assert params is not None and mode is not None and combine is not None
    axes = _axes(params)
    if combine == "zip" and len({len(a.values) for a in axes}) > 1:
        raise top.error("parameters", "combine = \"zip\" needs the same number of values for every parameter")
    count = math.prod(len(a.values) for a in axes) if combine == "grid" else len(axes[0].values)
    if count > MAX_RUNS:
        raise top.error("parameters", f"expected at most {MAX_RUNS} runs, got {count}")
    spec = SweepSpec(name=name, description=description, base_problem=base, problem=problem,
                     mode=mode,  # type: ignore[arg-type]
                     combine=combine, axes=axes, metrics=_metrics(top, mode),
                     baseline=_baseline(top.table("baseline"), axes),
                     simulate=_simulate(top.table("simulate")),
                     optimize=_optimize(top.table("optimize")), source=source,
                     export_trajectories=top.boolean("export_trajectories", False),
                     export_rows=top.integer("export_rows", 2, 1_000_000, 2001))
    top.finish()
    for table, other in (("simulate", "optimize"), ("optimize", "simulate")):
        if table in data and mode == other:
            raise top.error(table, f"a [{table}] table needs mode = \"{table}\"")
    _check_against_problem(top, spec)
    spec.baseline_index()
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    """Load and validate a sweep file (see the module docstring for the schema)."""
    p = Path(path)
    text = read_bounded(p, str(path), "sweep file")
    return parse_sweep(text, str(path), p.resolve().parent)


def spec_fingerprint(spec: SweepSpec) -> dict[str, Any]:
    """What a stored run result must match to be reused by ``--resume`` (JSON-ready)."""
    return {"sweep": spec.name, "mode": spec.mode, "base_problem": spec.problem.name,
            "simulate": vars(spec.simulate) if spec.mode == "simulate" else None,
            "optimize": vars(spec.optimize) if spec.mode == "optimize" else None}
