"""``summary.json`` of a solve: status, figures, parameters, versions.

Keys: ``problem``, ``status`` (``optimal``, ``infeasible`` or ``failed``), ``verified``,
``solver_status``, ``message``, ``iterations``, ``objective``, ``masses_kg``, ``tethers``
(1-based satellite pairs in the order of the CSV's tether columns), ``tension_min_N`` (the
floor) and ``tension_max_N``, ``units`` (``n_radps``, ``L_H_m``, ``mu_E_m3ps2``), ``kkt``
(the independent KKT residuals, scaled NLP), ``simulation`` (the verification figures of
:class:`planner.solving.verify.Verification`), ``station_keeping_delta_v_mps``,
``solve_time_s``, ``build_time_s``, ``wall_time_s``, ``timings`` (seconds per stage of the
command, filled in by :func:`planner.surfaces.export.write_results`), ``duration_s`` and
``duration_days``, ``mesh``,
``parameters`` (the resolved problem: formation, orbit, horizon, bounds, final conditions,
weights, scales, guess, solver options), ``versions`` and ``files``. Non-finite numbers are
written as ``null`` so the file is strict JSON. Every key, nested ones included, with its unit
and meaning: ``docs/outputs.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from importlib import metadata
from typing import Any

from planner import __version__
from planner.physics.constants import SECONDS_PER_DAY
from planner.problem.files import shown_source
from planner.problem.spec import Problem
from planner.solving.kkt import KKTReport
from planner.solving.solution import Solution
from planner.solving.verified_solve import is_verified
from planner.solving.verify import Verification


def _clean(value: Any) -> Any:
    """JSON-safe copy: tuples to lists, numpy scalars to floats, non-finite floats to ``None``."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return str(value)


def to_json(data: dict[str, Any]) -> str:
    """Strict JSON text of a summary (two-space indent, trailing newline)."""
    return json.dumps(_clean(data), indent=2, allow_nan=False) + "\n"


def package_versions() -> dict[str, str]:
    """Versions of tetherplan and the numerical packages it ran with."""
    out = {"tetherplan": __version__}
    for name in ("casadi", "numpy", "scipy", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def parameters(problem: Problem) -> dict[str, Any]:
    """The resolved problem parameters (SI and named units; tether pairs 1-based as in the files)."""
    parts = ("formation", "orbit", "horizon", "bounds", "final", "objective", "scales", "mesh", "guess")
    out: dict[str, Any] = {name: dataclasses.asdict(getattr(problem, name)) for name in parts}
    out["formation"]["tethers"] = [[a + 1, b + 1] for a, b in problem.formation.tethers]
    out["solver"] = {"backend": problem.solver.backend, "options": problem.solver.options_dict(),
                     "codegen": problem.solver.codegen}
    out["description"] = problem.description
    out["source"] = shown_source(problem.source)
    if not problem.model.is_planning_model:
        out["model"] = problem.model.as_dict()
    return out


def unverified_message(verification: Verification | None, kkt: KKTReport | None) -> str:
    """Why a converged solve is not a verified optimum (which checks failed)."""
    failed = [] if kkt is not None and kkt.passes(1e-6) else ["independent KKT check above 1e-6"]
    if verification is None:
        failed.append("no simulator replay")
    else:
        failed += [f"simulator replay: {name.replace('_', ' ')}" for name, ok in verification.checks.items()
                   if not ok]
    return ("IPOPT converged but the point is not a verified optimum (" + "; ".join(failed)
            + "): refine the mesh (--intervals) and solve again")


def _with_days(sim: dict[str, Any]) -> dict[str, Any]:
    """The verification figures with every ``*_time_s`` also in days (``*_time_days``), as reported."""
    out: dict[str, Any] = {}
    for key, value in sim.items():
        out[key] = value
        if key.endswith("_time_s"):
            out[key[:-2] + "_days"] = None if value is None else float(value) / SECONDS_PER_DAY
    return out


def summary(problem: Problem, solution: Solution, verification: Verification | None, kkt: KKTReport | None,
            *, wall_time_s: float, warm_start: str | None = None, files: list[str] | None = None
            ) -> dict[str, Any]:
    """The ``summary.json`` content of one solve (see the module docstring)."""
    sim = _with_days(verification.as_dict()) if verification is not None else None
    verified = is_verified(solution, verification, kkt)
    status, message = solution.status, solution.message
    if status == "optimal" and not verified:
        # The product claims an optimum only when it is verified: IPOPT's converged point whose
        # KKT check or simulator replay fails is reported as a failed solve.
        status, message = "failed", unverified_message(verification, kkt)
    return {
        "problem": problem.name,
        "status": status,
        "verified": verified,
        "solver_status": solution.solver_status,
        "derivatives": solution.derivatives,
        "message": message,
        "iterations": solution.iterations,
        "objective": solution.objective,
        "masses_kg": list(problem.formation.masses_kg),
        "tethers": [[a + 1, b + 1] for a, b in problem.formation.tethers],
        "tension_min_N": problem.bounds.tension_min_N,
        "tension_max_N": problem.bounds.tension_max_N,
        "units": problem.units.as_dict(),
        "kkt": kkt.as_dict() if kkt is not None else None,
        "simulation": sim,
        "station_keeping_delta_v_mps": sim["station_keeping_delta_v_mps"] if sim else None,
        "solve_time_s": solution.solve_time_s,
        "build_time_s": solution.build_time_s,
        "wall_time_s": wall_time_s,
        "timings": None,
        "duration_s": float(solution.breaks_hill[-1]) / solution.n_radps,
        "duration_days": float(solution.breaks_hill[-1]) / solution.n_radps / SECONDS_PER_DAY,
        "mesh": {"intervals": solution.intervals, "degree": solution.degree, "collocation": "Radau IIA",
                 "breaks_s": (solution.breaks_hill / solution.n_radps).tolist()},
        "warm_start": warm_start,
        "mesh_history": getattr(solution, "mesh_history", None),
        "parameters": parameters(problem),
        "versions": package_versions(),
        "robust": None,
        "files": list(files or []),
    }
