"""Problem files: TOML in, a validated :class:`~planner.problem.spec.Problem` out.

A named maneuver lives in ``problems/NAME.toml`` (installed as ``planner.problems``); any
other file can be given by path. Parsing uses :mod:`tomllib` only (nothing is evaluated)
and every check lives here and in :mod:`planner.problem.sections`. Any
problem raises :class:`planner.errors.ProblemFileError` whose one-line message names the
file, the dotted key and what was expected. ``docs/problem-files.md`` explains the same
schema with examples.

Schema (every quantity carries its unit in its key; ``*`` = required)::

    name*         string of [a-z0-9-], 1-64 characters
    description*  one-line string
    [formation]*  masses_kg* = [m1, m2, ...]              (>= 2 satellites, each > 0)
                  tethers = [[a, b], ...]                 (1-based; default for 3 satellites:
                                                           [[2, 3], [3, 1], [1, 2]], tether k
                                                           opposite satellite k)
                  initial_lengths_m* (> 0)  initial_rates_mps (default 0)   per tether
                  spin_rate_n | spin_rate_radps*          (inertial, about the plane normal)
                  normal_tilt_deg, normal_azimuth_deg     (tilt from +z towards the azimuth
                    | normal = [x, y, z]                   from +x; default +z)
                  phase_deg                               (satellite 1 from +x in the plane)
    [orbit]       family = "l2" | "lyapunov" | "halo" | "vertical"   (default "l2")
                  one of ax_km | az_km | jacobi           (not for "l2"; no az_km for lyapunov)
                  branch = "northern" | "southern"        (halo only)
                  start_phase                             (fraction of a period, [0, 1))
    [horizon]*    one of duration_days | duration_s | duration_hill | duration_periods (> 0;
                    periods of the reference orbit, resolved with the orbit solver)
                  free_final_time = false
                  duration_min_{days,s,hill}, duration_max_{days,s,hill}  (free final time only)
    [bounds]*     tension_min_N* (>= 0)   tension_max_N (> tension_min_N)
                  length_min_m*, length_max_m*            (scalar or per tether, min <= max)
                  rate_max_mps  accel_max_mps2  (> 0)     triangle_margin in [0, 1)
                  station_keeping = false   usk_max_mps2 (needs station keeping)   cm_box_km
    [final]       lengths_m  rates_mps  accels_mps2       (scalar or per tether; absent = free)
                  taut_after_stop = false   cm_box_km
    [objective]   libration = 1, spin_deviation = 0, station_keeping = 0, reel_effort = 0,
                  final_time = 0                          (dimensionless weights >= 0)
    [scales]      length_ref_m (default: mean initial length)
                  time_ref = "hill" | time_ref_s          (default: 1/n)
                  usk_ref_mps2 (default 1e-12)
    [mesh]        intervals = 40 (1..5000), degree = 3 (1..9)
    [guess]       law = "cosine" | "constant" | "exponential"
    [solver]      backend = "ipopt" | "fatrop", codegen = true | false
    [solver.options]   NAME = string | integer | float    (passed to the solver as data)
    [units]       mu_E_m3ps2* (> 0; e.g. 4.0350e14 for Earth + Moon)
    [model]       the forces (planner.problem.model_files)
    [robust]      a robust plan: method, uncertainty, ... (planner.problem.robust)

Consistency checks: initial and final lengths inside the length bounds, initial and final
rates within ``rate_max_mps``, final accelerations within ``accel_max_mps2``, triangle
inequality ``l_i + l_j >= (1 + triangle_margin) l_k`` for initial and final lengths, the
duration guess inside its bounds, objective weights only for terms that exist
(``station_keeping`` needs station keeping, ``final_time`` a free final time). An
amplitude outside its family's range needs the orbit solver: ``load_problem(...,
check_orbit=True)``.
"""

from __future__ import annotations

import copy
import functools
import importlib
import math
import os
from pathlib import Path
from typing import Any

from planner.errors import InputError, ProblemFileError
from planner.physics.constants import Units
from planner.problem import model_files, robust, sections
from planner.problem.catalog import NAME_PATTERN, problem_folders, problem_path
from planner.problem.catalog import list_problems as list_problems  # re-exported: the named problems
from planner.problem.catalog import packaged_file as _packaged
from planner.problem.reader import Table, parse_toml, read_text
from planner.problem.spec import OrbitSpec, Problem


def parse_problem(text: str, source: str = "<string>", check_orbit: bool = False) -> Problem:
    """Parse and validate the TOML text of a problem file.

    Parameters
    ----------
    text
        The file's contents.
    source
        Name of the file, used in error messages and stored as ``Problem.source``.
    check_orbit
        Also compute the reference orbit (cached) so that an amplitude outside the
        family's range is reported here rather than at solve time.

    Raises
    ------
    ProblemFileError
        On any syntax error, unknown, missing or mistyped key or non-physical value.
    """
    return _validated(parse_toml(text, source, "problem file"), source, check_orbit)


def problem_from_data(data: dict[str, Any], source: str = "<data>", check_orbit: bool = False) -> Problem:
    """Validate the tables of a parsed problem file (as :mod:`tomllib` returns them).

    The same checks and errors as :func:`parse_problem`, which parses the text first; ``data``
    is not modified.
    """
    try:
        copied = copy.deepcopy(data)
    except RecursionError:
        raise ProblemFileError(source, "file", "nested too deeply for a problem file") from None
    return _validated(copied, source, check_orbit)


def _validated(data: dict[str, Any], source: str, check_orbit: bool) -> Problem:
    problem = _build(Table(data, source), source)
    if check_orbit:
        check_orbit_parameters(problem)
    return problem


def _build(top: Table, source: str) -> Problem:
    name = top.string("name", required=True)
    assert name is not None
    if not NAME_PATTERN.match(name):
        raise top.error("name", f"expected 1-64 characters of [a-z0-9-] starting with a letter or digit, "
                                f"got {name[:40]!r}")
    description = top.string("description", required=True)
    units = sections.units_section(top.table("units"))
    formation_table = top.table("formation", required=True)
    assert formation_table is not None and description is not None
    formation = sections.formation_section(formation_table, units)
    orbit = sections.orbit_section(top.table("orbit"))
    horizon_table = top.table("horizon", required=True)
    assert horizon_table is not None
    horizon = sections.horizon_section(horizon_table, units, orbit, functools.partial(_period_s, source))
    bounds_table = top.table("bounds", required=True)
    assert bounds_table is not None
    n_teth = len(formation.tethers)
    bounds = sections.bounds_section(bounds_table, n_teth)
    final = sections.final_section(top.table("final"), n_teth)
    objective_table = top.table("objective")
    objective = sections.objective_section(objective_table)
    scales = sections.scales_section(top.table("scales"), units, formation)
    mesh = sections.mesh_section(top.table("mesh"))
    guess = sections.guess_section(top.table("guess"))
    solver = sections.solver_section(top.table("solver"))
    model = model_files.model_section(top.table("model"), len(formation.masses_kg), "problem")
    model_files.check_plannable(model, source)
    robust_spec = robust.robust_section(top.table("robust"), source)
    top.finish()
    sections.check_consistency(source, formation, bounds, final)
    if objective.station_keeping > 0.0 and not bounds.station_keeping:
        raise ProblemFileError(source, "objective.station_keeping", "needs bounds.station_keeping = true")
    if objective.final_time > 0.0 and not horizon.free_final_time:
        raise ProblemFileError(source, "objective.final_time", "needs horizon.free_final_time = true")
    robust.check_robust(robust_spec, bounds.tension_min_N, source)
    return Problem(name=name, description=description, formation=formation, horizon=horizon, bounds=bounds,
                   scales=scales, orbit=orbit, final=final, objective=objective, mesh=mesh, guess=guess,
                   solver=solver, units=units, source=source, model=model,
                   robust=robust_spec)



def problem_text(name_or_path: str) -> tuple[str, str]:
    """The text of a named problem or a problem file and its source (the file's path).

    A string containing a path separator or ending in ``.toml`` is a path; otherwise it
    is a problem name (``[a-z0-9-]``), looked up in the installed package data and then
    in the repository's ``problems/``.
    """
    looks_like_path = "/" in name_or_path or "\\" in name_or_path or name_or_path.endswith(".toml")
    if looks_like_path or not NAME_PATTERN.match(name_or_path):
        path = Path(name_or_path)
        if not looks_like_path and not path.is_file():
            raise InputError(f"{name_or_path[:40]!r} is neither a problem file nor a problem name "
                             "(names use [a-z0-9-]; see tetherplan list)")
        return read_text(path, name_or_path), name_or_path
    shown = problem_path(name_or_path)
    return read_text(_packaged(name_or_path), shown), shown


def load_problem(name_or_path: str, check_orbit: bool = False) -> Problem:
    """Load a named problem (``planner.problems`` package data) or a problem file.

    Names and paths as in :func:`problem_text`; see :func:`parse_problem` for ``check_orbit``.
    """
    text, source = problem_text(name_or_path)
    return parse_problem(text, source, check_orbit)


def shown_source(source: str) -> str:
    """A problem's source as a results folder records it: reproducible, never a site-packages path.

    A named problem's file (the installed copy or the repository's ``problems/``) is shown as
    its name; an absolute path as the path relative to the current directory; anything else
    (a relative path, ``"<string>"``) as given.
    """
    path = Path(source)
    if path.suffix == ".toml" and NAME_PATTERN.match(path.stem):
        try:
            if path.resolve().parent in {Path(str(f)).resolve() for f in problem_folders()}:
                return path.stem
        except OSError:
            pass
    if path.is_absolute():
        try:
            return os.path.relpath(path, Path.cwd())
        except (ValueError, OSError):  # another drive, or no current directory
            return source
    return source



# -- reference-orbit checks (optional: they need the periodic-orbit solver) --------------------


def check_orbit_parameters(problem: Problem) -> None:
    """Compute the problem's reference orbit (cached) and report a bad parameter.

    Does nothing for ``family = "l2"`` or when no orbit solver is installed.

    Raises
    ------
    ProblemFileError
        Naming ``orbit.<parameter>`` when the orbit solver rejects the parameter.
    """
    if problem.orbit.family == "l2":
        return
    _solve_orbit_checked(problem.source, problem.orbit, problem.units)


def check_orbit_range(problem: Problem) -> None:
    """Report a bad orbit parameter from the tabulated families, without computing the orbit.

    The same checks and messages as :func:`check_orbit_parameters` short of the differential
    correction of the orbit itself (:func:`planner.physics.orbits.check_selection`), for
    ``tetherplan check``: NumPy only, no integration. Does nothing for ``family = "l2"``.

    Raises
    ------
    ProblemFileError
        Naming ``orbit.<parameter>`` for a value outside its family.
    """
    orbit = problem.orbit
    if orbit.family == "l2":
        return
    from planner.physics.orbits import check_selection  # the family tables: NumPy only

    try:
        value = orbit.value if orbit.value is not None else math.nan
        check_selection(orbit.family, orbit.parameter or "", value, orbit.branch, problem.units)
    except InputError as exc:
        message = str(exc).splitlines()[0] if str(exc) else "outside the range of the orbit family"
        raise ProblemFileError(problem.source, f"orbit.{orbit.parameter}", message) from None


def _period_s(source: str, orbit: OrbitSpec, units: Units) -> float:
    result = _solve_orbit_checked(source, orbit, units)
    if result is None:
        raise ProblemFileError(source, "horizon.duration_periods",
                               "needs the periodic-orbit solver, which is not installed; give duration_days")
    return units.time_to_s(result)


def _solve_orbit_checked(source: str, orbit: OrbitSpec, units: Units) -> float | None:
    outcome = _orbit_period_cached(orbit, units)
    if isinstance(outcome, str):
        raise ProblemFileError(source, f"orbit.{orbit.parameter}", outcome)
    return outcome


@functools.lru_cache(maxsize=64)
def _orbit_period_cached(orbit: OrbitSpec, units: Units) -> float | str | None:
    """Period (Hill units) of the reference orbit, an error message, or None (no solver)."""
    solver = _orbit_solver()
    if solver is None:
        return None
    try:
        return float(solver(orbit, units).period)
    except InputError as exc:
        return str(exc).splitlines()[0] if str(exc) else "outside the range of the orbit family"
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        return f"the orbit solver found no orbit for this value ({str(exc).splitlines()[0][:80]})"


def _orbit_solver() -> Any | None:
    """A callable ``(OrbitSpec, Units) -> orbit with .period`` or None if none is installed.

    Prefers ``planner.problem.reference.reference_orbit(spec, units)``, then
    ``planner.physics.orbits.find_orbit(family, parameter, value, branch, units)``.
    """
    for module_name, attr in (("planner.problem.reference", "reference_orbit"),
                              ("planner.physics.orbits", "find_orbit")):
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        fn = getattr(module, attr, None)
        if fn is None:
            continue
        if attr == "reference_orbit":
            return fn
        return lambda o, u, fn=fn: fn(o.family, o.parameter, o.value, o.branch, u)
    return None
