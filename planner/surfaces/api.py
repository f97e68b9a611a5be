"""The Python API: load a maneuver, change it, solve it, read results back, sweep.

A small surface over the layers below, for notebooks and scripts (``docs/python-api.md`` shows
every call with an example that runs as a test), re-exported lazily from :mod:`planner`:

1. :func:`load` reads a named maneuver or a problem file into a :class:`Maneuver`, validated
   by the problem-file checks (:mod:`planner.problem.files`).
2. :meth:`Maneuver.replace` changes keys of the file's tables, ``dataclasses.replace`` style
   (``m.replace(bounds={"tension_min_N": 2e-3})``), and validates the result again with the
   same checks, so a bad value raises the :class:`~planner.errors.ProblemFileError` the CLI
   prints as one line.
3. :meth:`Maneuver.solve` solves, verifies and repairs exactly as ``tetherplan solve`` does
   (:func:`planner.solving.verified_solve.solve_verified`) and returns a
   :class:`~planner.surfaces.api_result.Result`: any quantity at any times, the replay, the
   exports (the CLI's writer).
4. :func:`load_results` reads a results folder back into a ``Result``; :func:`sweep` runs a
   sweep file as ``tetherplan sweep`` does.

Every error a user can cause is one of :mod:`planner.errors` (the CLI's exit codes 2 and 1).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.errors import InputError
from planner.problem.files import problem_from_data, problem_text, shown_source
from planner.problem.reader import parse_toml
from planner.problem.spec import Problem
from planner.solving.refine import MAX_DEGREE as REFINE_MAX_DEGREE
from planner.solving.solution import Solution
from planner.solving.verified_solve import MAX_REFINEMENTS
from planner.surfaces.api_result import QUANTITIES, Motion, Result
from planner.surfaces.results_folder import default_out_dir

if TYPE_CHECKING:
    from planner.surfaces.sweep import SweepResult

__all__ = ["QUANTITIES", "Maneuver", "Motion", "Result", "load", "load_results", "parse", "sweep"]

MAX_DEGREE = 9
"""Highest Radau degree a solve accepts (as ``tetherplan solve --degree``)."""


def _merge(table: dict[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``table`` with ``changes`` merged in: sub-tables recursively, ``None`` removes a key."""
    out = dict(table)
    for key, value in changes.items():
        if value is None:
            out.pop(key, None)
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = dict(value) if isinstance(value, Mapping) else value
    return out


def _changed_keys(changes: Mapping[str, Any], prefix: str = "") -> list[str]:
    keys = []
    for key, value in changes.items():
        if isinstance(value, Mapping) and value:
            keys += _changed_keys(value, f"{prefix}{key}.")
        else:
            keys.append(f"{prefix}{key}")
    return keys


@dataclass(frozen=True, eq=False)
class Maneuver:
    """A validated maneuver: the problem file's tables and the specification built from them.

    ``spec`` is the :class:`~planner.problem.spec.Problem` every layer below works with (SI and
    named units); ``data`` holds the file's tables as :mod:`tomllib` parsed them (the keys of
    ``docs/problem-files.md``); ``source`` is where they came from.
    """

    spec: Problem
    data: Mapping[str, Any]
    source: str
    replaced: tuple[str, ...] = ()
    """The dotted keys :meth:`replace` changed since the file was read."""

    @property
    def name(self) -> str:
        """The problem's name."""
        return self.spec.name

    @property
    def description(self) -> str:
        """Its one-line description."""
        return self.spec.description

    def __repr__(self) -> str:
        return f"<Maneuver {self.name} from {shown_source(self.source)}: {self.description}>"

    def replace(self, **changes: Any) -> Maneuver:
        """A copy with keys of the problem file changed, validated again.

        Each keyword is a top-level key of the file: ``name``, ``description`` (strings) or a
        table (``formation``, ``orbit``, ``horizon``, ``bounds``, ``final``, ``objective``,
        ``scales``, ``mesh``, ``guess``, ``solver``, ``units``) given as a mapping of its keys to
        their new values, merged into the table (sub-tables such as ``solver.options`` too); a
        value ``None`` removes a key (``horizon={"duration_days": None, "duration_s": 3.6e6}``).

        Raises
        ------
        ProblemFileError
            For any value the problem file would reject, naming the dotted key.
        """
        data = _merge(copy.deepcopy(dict(self.data)), copy.deepcopy(dict(changes)))
        replaced = tuple(dict.fromkeys((*self.replaced, *_changed_keys(changes))))
        label = f"{shown_source(self.source)} with {', '.join(replaced)} replaced"
        return Maneuver(problem_from_data(data, label, check_orbit=True), data, self.source, replaced)

    def solve(self, *, intervals: int | None = None, degree: int | None = None,
              warm_start: Result | str | Path | None = None, time_limit_s: float | None = None,
              max_refinements: int = MAX_REFINEMENTS, refine_tol: float | None = None,
              refine_max_degree: int = REFINE_MAX_DEGREE, backend: str | None = None, codegen: bool = False,
              progress: bool = False) -> Result:
        """Solve, verify and repair as ``tetherplan solve`` does; the keywords are its options.

        ``warm_start`` is a :class:`Result` or a results folder; ``progress`` draws IPOPT's
        iterations on stderr. A solve that ends infeasible or failed is returned, not raised
        (its ``status`` and ``message`` say why; :meth:`Result.raise_for_status` raises).

        Raises
        ------
        InputError
            For an option out of its range or a warm start of another maneuver.
        """
        from planner.solving.verified_solve import solve_verified
        from planner.surfaces.progress import IterationProgress

        _check_options(intervals, degree, refine_tol, refine_max_degree, max_refinements, time_limit_s,
                       warm_start is not None)
        spec = self.spec
        if codegen:
            spec = dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, codegen=True))
        warm, warm_text = _warm_start(warm_start, spec)
        start = time.perf_counter()
        shown = IterationProgress(sys.stderr, enabled=progress, label=spec.name)
        try:
            checked = solve_verified(spec, intervals=intervals, degree=degree, warm_start=warm,
                                     callback=shown, time_limit_s=time_limit_s, backend=backend,
                                     max_refinements=max_refinements, on_refine=shown.show,
                                     refine_tol=refine_tol, refine_max_degree=refine_max_degree)
        finally:
            shown.finish()
        maneuver = self if spec is self.spec else dataclasses.replace(self, spec=spec)
        return Result(maneuver, checked.solution, checked.verification, checked.kkt, note=checked.note,
                      wall_time_s=time.perf_counter() - start, warm_start=warm_text)


def load(name_or_path: str | Path) -> Maneuver:
    """A named maneuver (``planner.list_problems()``; the installed copy) or a problem file.

    Raises
    ------
    InputError
        For an unknown name; :class:`~planner.errors.ProblemFileError` for an invalid file.
    """
    text, source = problem_text(str(name_or_path))
    return parse(text, source)


def _check_options(intervals: int | None, degree: int | None, refine_tol: float | None,
                   refine_max_degree: int, max_refinements: int, time_limit_s: float | None,
                   warm: bool) -> None:
    if intervals is not None and not (isinstance(intervals, int) and intervals >= 1):
        raise InputError(f"intervals must be a positive integer, not {intervals!r}")
    if degree is not None and not (isinstance(degree, int) and 1 <= degree <= MAX_DEGREE):
        raise InputError(f"degree must be an integer in 1..{MAX_DEGREE}, not {degree!r}")
    if refine_tol is not None and not 0.0 < refine_tol < 1.0:
        raise InputError(f"refine_tol must lie between 0 and 1 (e.g. 1e-6), not {refine_tol!r}")
    if refine_tol is not None and warm:
        raise InputError("refine_tol starts from the simulated guess: drop warm_start or refine_tol")
    if not 1 <= refine_max_degree <= MAX_DEGREE:
        raise InputError(f"refine_max_degree must lie in 1..{MAX_DEGREE}, not {refine_max_degree!r}")
    if max_refinements < 0:
        raise InputError(f"max_refinements must be 0 or more, not {max_refinements!r}")
    if time_limit_s is not None and not time_limit_s > 0:
        raise InputError(f"time_limit_s must be a positive number of seconds, not {time_limit_s!r}")


def _warm_start(warm: Result | str | Path | None, spec: Problem) -> tuple[Solution | None, str | None]:
    """The warm-start solution and how ``summary.json`` names it (the folder, or ``None``)."""
    if warm is None:
        return None, None
    if isinstance(warm, Result):
        sol, text = warm.solution, None
    else:
        path = Path(warm) / "solution.npz"
        if not path.is_file():
            raise InputError(f"warm_start {warm}: no solution.npz there; give a folder written by a solve")
        try:
            sol = Solution.load(path)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"warm_start {warm}: cannot read solution.npz ({exc})") from exc
        text = str(warm)
    if (sol.n_sat, sol.n_teth, sol.station_keeping) != (len(spec.formation.masses_kg), spec.n_tethers,
                                                        spec.bounds.station_keeping):
        raise InputError(f"warm_start: that solution ({sol.problem}) has a different formation or inputs "
                         f"than {spec.name}; warm-start from a solution of the same maneuver")
    return sol, text


def _same_parameters(spec: Problem, recorded: Any) -> bool:
    from planner.surfaces.export_json import parameters, to_json

    def strip(params: Any) -> Any:
        return {k: v for k, v in params.items() if k != "source"} if isinstance(params, dict) else params

    return bool(strip(json.loads(to_json(parameters(spec)))) == strip(recorded))


def load_results(folder: str | Path, maneuver: Maneuver | str | Path | None = None) -> Result:
    """A results folder written by ``tetherplan solve`` (or :meth:`Result.export`) as a :class:`Result`.

    ``maneuver`` is what was solved; by default the one ``summary.json`` records as its source
    (a name, or a path relative to the current directory). Its parameters must be those the
    folder records. The replay is computed again on first use.

    Raises
    ------
    InputError
        For a folder that is not a results folder, or a maneuver other than the one solved.
    """
    from planner.surfaces.results_folder import load_results as read_folder

    solution, data = read_folder(folder)
    recorded = data.get("parameters") or {}
    if maneuver is None:
        source = recorded.get("source")
        if not isinstance(source, str):
            raise InputError(f"{folder}: summary.json records no problem source; pass the maneuver")
        maneuver = load(source)
    elif not isinstance(maneuver, Maneuver):
        maneuver = load(maneuver)
    if maneuver.name != data["problem"] or not _same_parameters(maneuver.spec, recorded):
        raise InputError(f"{folder} holds a solve of {data['problem']} with other parameters than "
                         f"{maneuver.name} from {shown_source(maneuver.source)}; pass the maneuver that "
                         "was solved")
    from planner.solving.verify import solution_kkt

    return Result(maneuver, solution, None, solution_kkt(maneuver.spec, solution),
                  wall_time_s=float(data.get("wall_time_s") or 0.0), warm_start=data.get("warm_start"),
                  checked=False)


def sweep(spec_file: str | Path, out: str | Path | None = None, *, executor: str = "process",
          workers: int | None = None, scheduler: str | None = None, resume: bool = False,
          progress: bool = False) -> SweepResult:
    """Run a sweep file as ``tetherplan sweep`` does; returns its
    :class:`~planner.surfaces.sweep.SweepResult` (``table_path``, ``records``, ``executed``).

    ``out`` defaults to ``tetherplan-out/sweeps/NAME/``.
    """
    from planner.problem.catalog import safe_name
    from planner.studies.sweep_spec import load_sweep
    from planner.surfaces.sweep import run_sweep

    spec = load_sweep(spec_file)
    folder = Path(out) if out is not None else default_out_dir("sweeps", safe_name(spec.name))
    return run_sweep(spec, folder, executor=executor, workers=workers, scheduler=scheduler, resume=resume,
                     progress=progress)


def parse(text: str, source: str = "<string>") -> Maneuver:
    """A :class:`Maneuver` from the TOML text of a problem file (validated as :func:`load`)."""
    data = parse_toml(text, source, "problem file")
    return Maneuver(problem_from_data(data, source, check_orbit=True), data, source)
