"""``tetherplan check FILE``: validate a problem or sweep file without solving.

Prints ``ok: NAME (summary)`` and exits 0 for a valid file; an invalid one is one line on
stderr and exit code 2 (raised as :class:`planner.errors.ProblemFileError` and reported by
the dispatcher). Every check ``solve`` makes before it builds the NLP runs here too
(:mod:`planner.problem.presolve`): a request the necessary conditions show infeasible is one
line and exit code 1, as ``solve`` would report it. For a problem the orbit parameter is
checked too (an amplitude outside its family's range is an error) unless ``--no-orbit`` is
given: against the tabulated families, so that ``check`` needs NumPy alone, not CasADi or
SciPy. The differential correction of the orbit itself is left to ``solve``, and the output
says so in a second line (``solve_time_checks`` with ``--json``). A duration in periods
of the orbit still needs the orbit's period, and so the orbit solver. A file with a top-level
``base_problem`` key is a sweep file (:mod:`planner.studies.sweep_spec`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

from planner.errors import InfeasibleError, InputError

if TYPE_CHECKING:
    from planner.problem.spec import Problem


def summary(problem: Problem) -> str:
    """One-line description of a validated problem, for the ``ok:`` line."""
    orbit = problem.orbit
    where = "CM at L2" if orbit.family == "l2" else f"{orbit.family} {orbit.parameter}={orbit.value:g}"
    days = problem.horizon.duration_s / 86400.0
    horizon = f"free final time, guess {days:.4g} d" if problem.horizon.free_final_time else f"{days:.4g} d"
    return (f"{len(problem.formation.masses_kg)} satellites, {problem.n_tethers} tethers, {where}, "
            f"{horizon}, mesh {problem.mesh.intervals}x{problem.mesh.degree}")


def is_sweep_file(arg: str) -> bool:
    """Whether ``arg`` is a readable TOML file with a top-level ``base_problem`` key."""
    from planner.problem.reader import read_bounded

    path = Path(arg)
    try:
        if not path.is_file():
            return False
        return "base_problem" in tomllib.loads(read_bounded(path, arg))
    except (InputError, ValueError, RecursionError):  # ValueError: TOML and number-length errors
        return False


def check_sweep(arg: str) -> str:
    """Validate a sweep file; the ``ok:`` line."""
    try:
        sweeps = importlib.import_module("planner.studies.sweep_spec")
    except ModuleNotFoundError:
        raise InputError(f"{arg}: sweep files are not supported by this installation") from None
    spec = sweeps.load_sweep(arg)
    return (f"ok: {spec.name} (sweep of {len(spec.runs())} runs, mode {spec.mode}, "
            f"base problem {spec.problem.name})")


def at_solve_time(problem: Problem, orbit: bool) -> list[str]:
    """The checks ``solve`` makes of ``problem`` that ``check`` leaves to it (with ``orbit``: not skipped)."""
    if not orbit or problem.orbit.family == "l2":
        return []
    return [f"the differential correction of the {problem.orbit.family} orbit (its range is checked here)"]


def run(args: argparse.Namespace) -> int:
    """Validate ``args.file`` and print the ``ok:`` line (errors propagate as InputError)."""
    # Imported here, not with the module: an argument error is reported before any of them loads.
    from planner.problem.files import check_orbit_range, load_problem
    from planner.problem.precheck import summarize
    from planner.problem.presolve import presolve_checks

    if is_sweep_file(args.file):
        line = check_sweep(args.file)
        print(json.dumps({"ok": True, "kind": "sweep", "summary": line[len("ok: "):]}) if args.json else line)
        return 0
    problem = load_problem(args.file)
    if not args.no_orbit:
        check_orbit_range(problem)
    violations = presolve_checks(problem, orbit=False)
    if violations:
        raise InfeasibleError(f"{problem.name}: infeasible (found before the solve): {summarize(violations)}")
    later = at_solve_time(problem, not args.no_orbit)
    if args.json:
        print(json.dumps({**record(problem), "solve_time_checks": later}, indent=2))
    else:
        print(f"ok: {problem.name} ({summary(problem)})")
        for item in later:
            print(f"  checked at solve time: {item}")
    return 0


def record(problem: Problem) -> dict[str, object]:
    """What ``check --json`` prints for a valid problem."""
    orbit = problem.orbit
    return {"ok": True, "kind": "problem", "name": problem.name, "description": problem.description,
            "satellites": len(problem.formation.masses_kg), "tethers": problem.n_tethers,
            "orbit": {"family": orbit.family, "parameter": orbit.parameter if orbit.family != "l2" else None,
                      "value": orbit.value if orbit.family != "l2" else None},
            "duration_s": problem.horizon.duration_s, "duration_days": problem.horizon.duration_s / 86400.0,
            "free_final_time": problem.horizon.free_final_time,
            "mesh": {"intervals": problem.mesh.intervals, "degree": problem.mesh.degree},
            "summary": summary(problem)}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``check`` sub-command."""
    parser = subparsers.add_parser("check", help="validate a problem file without solving",
                                   description=__doc__.splitlines()[0],
                                   epilog="The problem-file format: docs/problem-files.md.")
    parser.add_argument("file", metavar="FILE", help="problem file (.toml) or the name of a named problem")
    parser.add_argument("--no-orbit", action="store_true",
                        help="skip computing the reference orbit (faster; amplitudes are not range-checked)")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object on stdout (errors stay one line on stderr)")
    parser.set_defaults(handler=run)
