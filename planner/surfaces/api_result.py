"""The Python API's solve result: status, any quantity at any times, the replay and the exports.

A :class:`Result` holds one solve (:func:`planner.surfaces.api.Maneuver.solve`) or a results
folder read back (:func:`planner.surfaces.api.load_results`). Its quantities come from the
forward simulator's replay of the collocated reel plan (:func:`planner.solving.verify.replay`),
sampled by the code that writes ``profile.csv`` (:func:`planner.surfaces.export.rows_at` and
:func:`planner.surfaces.trajectory_csv.trajectory_table`), so ``result.sample("tension", t_s)``
at the rows' times is the ``T{k}_N`` columns of ``profile.csv``. :meth:`Result.export` writes
the folder ``tetherplan solve`` writes, with the same function
(:func:`planner.surfaces.export.write_results`). Every quantity, its unit and its shape:
:data:`QUANTITIES` (and ``docs/python-api.md``).
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics.formation import DegenerateFormationError
from planner.problem.catalog import safe_name
from planner.problem.spec import Problem
from planner.simulation.trajectory import Trajectory
from planner.solving.kkt import KKTReport
from planner.solving.solution import Solution
from planner.solving.verified_solve import is_verified
from planner.solving.verify import SIM_RTOL, Verification, replay, verify
from planner.surfaces.export import rows_at, write_results
from planner.surfaces.export_json import summary, unverified_message
from planner.surfaces.results_folder import default_out_dir
from planner.surfaces.trajectory_csv import csv_columns, trajectory_table


class Solved(Protocol):
    """What a :class:`Result` needs of the maneuver it solved (a :class:`~planner.surfaces.api.Maneuver`)."""

    @property
    def name(self) -> str: ...

    @property
    def spec(self) -> Problem: ...

QUANTITIES: dict[str, tuple[str, str]] = {
    "length": ("m", "tether lengths, shape (..., K)"),
    "rate": ("m/s", "tether length rates, (..., K)"),
    "acceleration": ("m/s^2", "reel accelerations, (..., K)"),
    "tension": ("N", "tether tensions, (..., K)"),
    "position": ("m", "satellite positions relative to the CM in Hill axes, (..., 3, S)"),
    "velocity": ("m/s", "satellite velocities relative to the CM in Hill axes, (..., 3, S)"),
    "cm_position": ("km", "CM position in the Hill frame, from the Earth, (..., 3)"),
    "cm_velocity": ("km/s", "CM velocity in the Hill frame, (..., 3)"),
    "station_keeping": ("m/s^2", "station-keeping acceleration of the CM, (..., 3)"),
    "normal": ("1", "unit normal of the formation plane in Hill axes, (..., 3)"),
    "libration": ("deg", "angle between the normal and its inertially fixed initial direction, (...,)"),
    "tilt": ("deg", "angle between the normal and +z (the ecliptic normal), (...,)"),
    "spin": ("rad/s", "inertial spin rate about the normal, (...,)"),
    "spin_n": ("n", "the same in multiples of the mean motion n, (...,)"),
}
"""Quantity name -> (unit, meaning and shape); ``...`` is the shape of the times, K tethers, S satellites."""

_TETHER = {"length": "l{k}_m", "rate": "ldot{k}_mps", "acceleration": "lddot{k}_mps2", "tension": "T{k}_N"}
_SATELLITE = {"position": ("x{i}_m", "y{i}_m", "z{i}_m"), "velocity": ("vx{i}_mps", "vy{i}_mps", "vz{i}_mps")}
_VECTOR = {"cm_position": ("cm_x_km", "cm_y_km", "cm_z_km"),
           "cm_velocity": ("cm_vx_kmps", "cm_vy_kmps", "cm_vz_kmps"),
           "station_keeping": ("usk_x_mps2", "usk_y_mps2", "usk_z_mps2"), "tilt": ("tilt_deg",),
           "spin": ("spin_radps",)}


def check_quantity(name: str) -> str:
    """``name`` if it is one of :data:`QUANTITIES`, else an :class:`InputError` with a suggestion."""
    if name in QUANTITIES:
        return name
    near = difflib.get_close_matches(str(name), QUANTITIES, n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise InputError(f"unknown quantity {str(name)[:40]!r}{hint} (known: {', '.join(QUANTITIES)})")


@dataclass(frozen=True, eq=False)
class Motion:
    """A forward-simulated motion of a solution's reel plan (:func:`planner.solving.verify.replay`).

    ``trajectory`` is the simulator's :class:`~planner.simulation.trajectory.Trajectory` (internal
    units); :meth:`sample` gives any of :data:`QUANTITIES` in SI and named units.
    """

    solution: Solution
    trajectory: Trajectory

    @property
    def duration_s(self) -> float:
        """Simulated span, s."""
        return float(self.trajectory.dense.ends[-1]) / self.solution.n_radps

    @property
    def min_tension_N(self) -> float:
        """Least tension over the integrator's steps (finer than its output rows), N."""
        return float(self.trajectory.min_tension_N)

    @property
    def first_slack_s(self) -> float | None:
        """First time a tether would have to push, s (``None``: taut throughout)."""
        slack = self.trajectory.first_slack_time
        return None if slack is None else float(slack) / self.solution.n_radps

    def sample(self, quantity: str, t_s: float | np.ndarray) -> np.ndarray:
        """One of :data:`QUANTITIES` at the times ``t_s`` (seconds from the start; scalar or array).

        The values are those ``profile.csv`` holds at a row of that time; at the final time the
        reels are taken from the left. Raises :class:`InputError` for an unknown quantity or a
        time outside ``[0, duration_s]``.
        """
        return self.samples((quantity,), t_s)[quantity]

    def samples(self, quantities: Sequence[str], t_s: float | np.ndarray) -> dict[str, np.ndarray]:
        """Several quantities at the same times (one evaluation of the replay)."""
        names = [check_quantity(q) for q in quantities]
        t = np.asarray(t_s, dtype=float)
        flat = np.atleast_1d(t).ravel()
        end = self.duration_s
        bad = flat.size == 0 or not np.all(np.isfinite(flat))
        if bad or flat.min() < 0.0 or flat.max() > end * (1 + 1e-12):
            raise InputError(f"t_s must be finite times within [0, {end:.9g}] s (the maneuver's duration)")
        t_hill = np.minimum(flat * self.solution.n_radps, float(self.trajectory.dense.ends[-1]))
        t_eval = np.where(t_hill >= self.trajectory.dense.ends[-1], np.nextafter(t_hill, -np.inf), t_hill)
        rows = rows_at(self.solution, self.trajectory, t_hill, t_eval)
        table = trajectory_table(rows, self.trajectory.formation.units)
        index = {c: j for j, c in enumerate(csv_columns(self.solution.n_teth, self.solution.n_sat))}
        sol = self.solution
        return {name: _pick(name, table, index, rows, sol).reshape(t.shape + _tail(name, sol))
                for name in names}


def _tail(name: str, sol: Solution) -> tuple[int, ...]:
    """The shape of one sample of a quantity."""
    if name in _TETHER:
        return (sol.n_teth,)
    if name in _SATELLITE:
        return (3, sol.n_sat)
    if name == "normal" or len(_VECTOR.get(name, ())) == 3:
        return (3,)
    return ()


def _pick(name: str, table: np.ndarray, index: dict[str, int], rows: Trajectory, sol: Solution) -> np.ndarray:
    if name in _TETHER:
        return table[:, [index[_TETHER[name].format(k=k)] for k in range(1, sol.n_teth + 1)]]
    if name in _SATELLITE:
        cols = [[index[c.format(i=i)] for i in range(1, sol.n_sat + 1)] for c in _SATELLITE[name]]
        return table[:, cols]
    if name in _VECTOR:
        return table[:, [index[c] for c in _VECTOR[name]]]
    derived = rows.derived
    return {"normal": derived.normal, "libration": derived.libration_deg, "spin_n": derived.spin_n}[name]


class Result:
    """One solve of a :class:`~planner.surfaces.api.Maneuver`, or a results folder read back.

    Attributes: ``maneuver`` (what was solved), ``solution`` (the raw
    :class:`~planner.solving.solution.Solution`: node values, multipliers, mesh), ``kkt`` (the
    independent KKT residuals), ``note`` (what the repairs did), ``wall_time_s``.
    """

    def __init__(self, maneuver: Solved, solution: Solution, verification: Verification | None,
                 kkt: KKTReport | None, *, wall_time_s: float, note: str = "", warm_start: str | None = None,
                 checked: bool = True) -> None:
        self.maneuver = maneuver
        self.solution = solution
        self.kkt = kkt
        self.note = note
        self.wall_time_s = wall_time_s
        self.warm_start = warm_start
        self._verification = verification
        self._checked = checked

    def __repr__(self) -> str:
        return (f"<Result {self.maneuver.name}: {self.status}, objective {self.objective:.6g}, "
                f"{self.solution.intervals} intervals of degree {self.solution.degree}>")

    @property
    def verification(self) -> Verification | None:
        """The simulator replay's checks (:class:`~planner.solving.verify.Verification`) of an
        optimal solution, ``None`` otherwise (computed on first use for a folder read back)."""
        if not self._checked:
            self._checked = True
            if self.solution.status == "optimal":
                try:
                    self._verification = verify(self.maneuver.spec, self.solution)
                except (SolveError, DegenerateFormationError):
                    self._verification = None
        return self._verification

    @property
    def verified(self) -> bool:
        """Optimal for the solver, KKT residuals within 1e-6 and every replay check passed."""
        return is_verified(self.solution, self.verification, self.kkt)

    @property
    def status(self) -> str:
        """``optimal`` (a verified optimum), ``infeasible`` or ``failed``, as ``summary.json`` says
        (a converged point that fails a check is ``failed``)."""
        return "failed" if self.solution.status == "optimal" and not self.verified else self.solution.status

    @property
    def message(self) -> str:
        """Why the solve is not a verified optimum (empty text for one), as ``summary.json`` says."""
        if self.verified:
            return ""
        if self.solution.status == "optimal":
            return unverified_message(self.verification, self.kkt)
        return self.solution.message

    @property
    def objective(self) -> float:
        """The objective at the solution (dimensionless weighted terms)."""
        return float(self.solution.objective)

    @property
    def duration_s(self) -> float:
        """The maneuver's duration, s (the solved one for a free final time)."""
        return float(self.solution.breaks_hill[-1]) / self.solution.n_radps

    @property
    def node_times_s(self) -> np.ndarray:
        """The distinct collocation node times, s (the initial point and every collocation point)."""
        t = self.solution.t_s
        return np.concatenate([t[:1, 0], t[:, 1:].ravel()])

    def raise_for_status(self) -> Result:
        """``self`` for a verified optimum; else :class:`~planner.errors.InfeasibleError` or
        :class:`~planner.errors.SolverFailedError` with the summary's message."""
        from planner.errors import InfeasibleError, SolverFailedError

        if self.verified:
            return self
        raise (InfeasibleError if self.status == "infeasible" else SolverFailedError)(
            f"{self.maneuver.name}: {self.status}: {self.message}")

    @functools.cached_property
    def motion(self) -> Motion:
        """The replay of the collocated plan (the one the verification checked, when there is one)."""
        ver = self.verification
        if ver is not None:
            return Motion(self.solution, ver.trajectory)
        return self.replay()

    def replay(self, rtol: float = SIM_RTOL) -> Motion:
        """Forward-simulate the solution's reel plan (and station keeping) from its initial node
        with the independent simulator at relative tolerance ``rtol``."""
        if not 0.0 < rtol < 1e-2:
            raise InputError(f"rtol must lie in (0, 0.01), not {rtol!r}")
        try:
            return Motion(self.solution, replay(self.maneuver.spec, self.solution, rtol=rtol))
        except DegenerateFormationError as exc:
            raise SolveError(f"{self.maneuver.name}: the replay stopped: {exc}") from exc

    def sample(self, quantity: str, t_s: float | np.ndarray) -> np.ndarray:
        """One of :data:`QUANTITIES` at the times ``t_s`` (s), from :attr:`motion` (:meth:`Motion.sample`)."""
        return self.motion.sample(quantity, t_s)

    def samples(self, quantities: Sequence[str], t_s: float | np.ndarray) -> dict[str, np.ndarray]:
        """Several quantities at the same times (:meth:`Motion.samples`)."""
        return self.motion.samples(quantities, t_s)

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` (without its ``files`` list)."""
        return summary(self.maneuver.spec, self.solution, self.verification, self.kkt,
                       wall_time_s=self.wall_time_s, warm_start=self.warm_start)

    def export(self, out: str | Path | None = None, *, figures: bool = True) -> Path:
        """Write what ``tetherplan solve`` writes (``profile.csv`` for a verified optimum,
        ``summary.json``, ``solution.npz``, ``figures/*.png``) into ``out`` (default
        ``tetherplan-out/NAME/``) with the CLI's own writer; returns the folder."""
        folder = Path(out) if out is not None else default_out_dir(safe_name(self.maneuver.name))
        if folder.exists() and not folder.is_dir():
            raise InputError(f"{folder} exists and is not a directory")
        write_results(folder, self.maneuver.spec, self.solution, self.verification, self.kkt,
                      wall_time_s=self.wall_time_s, warm_start=self.warm_start, figures=figures)
        return folder
