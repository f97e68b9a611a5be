"""Warm starts: a previous :class:`~planner.solving.solution.Solution` as the starting point of a solve.

On the same mesh the primal point and the multipliers are taken as they are (IPOPT then
usually needs a handful of iterations); on another mesh the solution's collocation
polynomials are sampled at the new nodes (states, reel accelerations and tensions), the
initial state being the new transcription's own. :func:`read_warm_start` loads and validates a
``solution.npz`` given as a warm start (damage, and a solution of another maneuver, are refused).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.errors import InputError
from planner.problem.spec import Problem
from planner.solving.solution import Solution
from planner.transcription.guess import Guess
from planner.transcription.nlp import Transcription


def warm_start_guess(tr: Transcription, sol: Solution) -> Guess:
    """Start from ``sol``: as it is on the same mesh, else through its polynomials."""
    same = (sol.x.size == tr.nw and sol.lam_g.size == tr.ng and sol.degree == tr.degree
            and np.allclose(sol.breaks_hill / sol.breaks_hill[-1], tr.breaks))
    if same:
        return Guess(x=sol.x.copy(), lam_g=sol.lam_g.copy(), lam_x=sol.lam_x.copy(), source="warm start")
    t_end = float(sol.breaks_hill[-1])
    tau_f = t_end / tr.scales.t_ref_hill
    t_nodes = tr.node_fractions() * t_end
    X = sol.state_at(t_nodes.ravel()).reshape(tr.N, tr.degree + 1, -1)
    X[0, 0] = tr.x_initial * tr.layout.x_scale
    U = sol.control_at(t_nodes[:, 1:].ravel()).reshape(tr.N, tr.degree, -1)
    Z = sol.tension_at(t_nodes[:, 1:].ravel()).reshape(tr.N, tr.degree, -1)
    return Guess(x=tr.pack(X, U, Z, tau_f if tr.free_time else None), source="interpolated warm start")


_META_TYPES: dict[str, type | tuple[type, ...]] = {
    "problem": str, "status": str, "solver_status": str, "message": str, "iterations": int,
    "objective": (int, float), "degree": int, "n_sat": int, "n_teth": int, "cm_states": bool,
    "station_keeping": bool, "n_radps": (int, float), "hill_length_m": (int, float)}
"""Metadata of a ``solution.npz`` a warm start reads, with their types."""


def read_warm_start(path: Path, problem: Problem, shown: str) -> Solution:
    """Load ``path`` and check it can warm-start ``problem``; ``shown`` names it in messages.

    A damaged file (truncated, empty, a corrupt archive member, metadata of the wrong type,
    arrays of the wrong shape or not finite) and a solution of another maneuver (another name,
    formation, station keeping or units) are refused.

    Raises
    ------
    InputError
        One line naming ``shown`` and what is wrong.
    """
    try:
        sol = Solution.load(path)
    except Exception as exc:  # noqa: BLE001 - any damage (zip, zlib, JSON, missing keys) is bad input
        cause = str(exc).splitlines()[0][:100] if str(exc) else type(exc).__name__
        raise InputError(f"{shown}: cannot read solution.npz ({cause}); give a folder written by "
                         "tetherplan solve") from None
    problem_found = _damage(sol)
    if problem_found:
        raise InputError(f"{shown}: solution.npz is damaged ({problem_found}); give a folder written by "
                         "tetherplan solve")
    mismatch = _mismatch(sol, problem)
    if mismatch:
        raise InputError(f"{shown}: that solution ({str(sol.problem)[:40]}) {mismatch}; warm-start from a "
                         f"solution of {problem.name}")
    return sol


def _damage(sol: Solution) -> str:
    """What makes ``sol`` unusable as a warm start ("" if nothing)."""
    for name, kind in _META_TYPES.items():
        value = getattr(sol, name)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            return f"{name} is {type(value).__name__}, not {getattr(kind, '__name__', 'a number')}"
    if not (1 <= sol.degree <= 9 and sol.n_sat >= 2 and sol.n_teth >= 1):
        return "degree, satellite or tether count out of range"
    arrays = ("breaks_hill", "t_hill", "X", "U", "Z", "x", "lam_g", "lam_x", "x_scale", "u_scale", "z_scale")
    for name in arrays:
        value = getattr(sol, name)
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f" or not np.all(np.isfinite(value)):
            return f"{name} is not an array of finite floats"
    n, d = sol.breaks_hill.size - 1, sol.degree
    # The node layout of planner.transcription.model: satellite positions and velocities, tether
    # lengths and rates, and the CM's deviation where it is a state; reel accelerations and thrust.
    nx = 6 * sol.n_sat + 2 * sol.n_teth + (6 if sol.cm_states else 0)
    nu = sol.n_teth + (3 if sol.station_keeping else 0)
    shapes = {"breaks_hill": (n + 1,), "t_hill": (n, d + 1), "X": (n, d + 1, nx), "U": (n, d, nu),
              "Z": (n, d, sol.n_teth), "R_ref": (n, d + 1, 6), "x_scale": (nx,), "u_scale": (nu,),
              "z_scale": (sol.n_teth,), "lam_x": sol.x.shape, "lbx": sol.x.shape, "ubx": sol.x.shape,
              "lbg": sol.lam_g.shape, "ubg": sol.lam_g.shape}
    for name, shape in shapes.items():
        if getattr(sol, name).shape != shape:
            return f"{name} has shape {getattr(sol, name).shape}, expected {shape}"
    if n < 1 or sol.x.ndim != 1 or sol.lam_g.ndim != 1 or sol.breaks_hill[0] != 0.0 \
            or not np.all(np.diff(sol.breaks_hill) > 0.0):
        return "the mesh is not increasing from 0"
    return ""


def _mismatch(sol: Solution, problem: Problem) -> str:
    """How ``sol`` differs from a solution of ``problem`` ("" if it is one)."""
    if sol.problem != problem.name:
        return f"is of another maneuver than {problem.name}"
    if sol.n_sat != len(problem.formation.masses_kg) or sol.n_teth != problem.n_tethers:
        return f"has {sol.n_sat} satellites and {sol.n_teth} tethers"
    if sol.station_keeping != problem.bounds.station_keeping:
        return "differs in station keeping"
    units = problem.units
    same_n = np.isclose(sol.n_radps, units.n_radps, rtol=1e-12, atol=0.0)
    if not (same_n and np.isclose(sol.hill_length_m, units.length_m, rtol=1e-12, atol=0.0)):
        return "was solved with other units (mu_E_m3ps2)"
    return ""
