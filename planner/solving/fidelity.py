"""Judging a plan in another model: its commands replayed through the forces of a model file.

A plan is a reel profile and a station-keeping acceleration, both functions of time (the
collocation polynomials of its solution, replayed exactly as in :mod:`planner.solving.verify`). A
replay in another model (:class:`~planner.problem.spec.ModelSpec`) starts from the plan's initial
state and applies those commands open loop; the formation then meets forces the plan never saw.
Reported (:class:`ReplayReport`):

- per tether, the least tension over the floor on the verification's fine grid
  (:func:`~planner.solving.verify.fine_grid` and the search around its extremes), the first time a
  tension is negative (the first slack), and, with unilateral tethers, the slack intervals and the
  re-tautening impulses;
- the largest libration angle of the replay beside the plan's own (the planning-model replay);
- the CM's largest distance from the planned CM path; with ``hold_cm`` a feedback
  (:class:`~planner.simulation.rhs.CmHold`, rate :data:`HOLD_RATE`) keeps the CM on that path, and
  its delta-v ``int |u| dt`` is the station keeping the other model costs beyond the plan's;
- with tether solar pressure, the static sag ``w L^2 / (8 T)`` of each tether under the transverse
  part ``w = P (AU/d)^2 Cr D sin^2(theta)`` of its load per metre (``theta`` the angle between the
  tether and the Sun line): where it exceeds :data:`SAG_LIMIT` of the length the straight-tether
  model is no longer valid, and the report gives no verdict.

The plan keeps its floor in the model when every fine-grid tension is at least
``(1 - TENSION_MARGIN)`` of the floor and no tether went slack (the verification's criterion).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from planner.errors import SolveError
from planner.physics import forces as fc
from planner.physics.constants import Units
from planner.physics.formation import Formation, TetherGraph
from planner.problem.model_files import model_of_plan
from planner.problem.spec import ModelSpec
from planner.simulation.rhs import CmHold
from planner.simulation.simulator import tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.solving.solution import Solution
from planner.solving.verify import (
    SIM_RTOL,
    TENSION_MARGIN,
    fine_grid,
    near_extremes,
    replay_commands,
    replay_inputs,
    station_keeping_delta_v_mps,
)

HOLD_RATE = 30.0
"""Rate (multiples of n) of the CM-hold feedback: ten times the fastest motion about L2 (2.5 n)."""

MAX_SWITCHES = 100
"""Slack/taut changes and impulses a unilateral replay follows before it is reported as chattering
(a formation whose tethers snap taut again and again has failed long before)."""

SAG_LIMIT = 0.01
"""Sag over length beyond which the straight-tether model is not valid."""


@dataclass(frozen=True)
class TetherReplay:
    """One tether in a replay (tensions in N, times in days)."""

    tether: int
    min_tension_N: float
    min_over_floor: float
    min_time_days: float
    first_slack_days: float | None
    max_sag_over_length: float | None
    sag_invalid_days: list[list[float]] = field(default_factory=list)


@dataclass(frozen=True)
class ReplayReport:
    """The outcome of a plan replayed in another model (see the module docstring)."""

    model: ModelSpec
    hold_cm: bool
    floor_N: float
    duration_days: float
    tethers: list[TetherReplay]
    first_slack_days: float | None
    min_over_floor: float
    keeps_floor: bool
    straight_tethers_valid: bool
    max_libration_deg: float
    planned_max_libration_deg: float
    max_cm_deviation_km: float
    hold_delta_v_mps: float
    planned_delta_v_mps: float
    slack_intervals_days: list[list[Any]] = field(default_factory=list)
    impulses: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""

    @property
    def verdict(self) -> str:
        """``keeps floor``, ``slack`` (or below the floor), or ``no verdict`` (straight tethers invalid)."""
        if not self.straight_tethers_valid:
            return "no verdict"
        return "keeps floor" if self.keeps_floor else "breaks floor"

    def as_dict(self) -> dict[str, Any]:
        """The report in the keys of ``replay.json``."""
        return {
            "model": {"name": self.model.name, **self.model.as_dict()},
            "hold_cm": self.hold_cm, "hold_rate_n": HOLD_RATE if self.hold_cm else None,
            "verdict": self.verdict, "keeps_floor": self.keeps_floor,
            "straight_tethers_valid": self.straight_tethers_valid,
            "tension_floor_N": self.floor_N, "duration_days": self.duration_days,
            "min_tension_over_floor": self.min_over_floor, "first_slack_days": self.first_slack_days,
            "tethers": [vars(t) for t in self.tethers],
            "max_libration_deg": self.max_libration_deg,
            "planned_max_libration_deg": self.planned_max_libration_deg,
            "max_cm_deviation_km": self.max_cm_deviation_km,
            "hold_delta_v_mps": self.hold_delta_v_mps, "planned_delta_v_mps": self.planned_delta_v_mps,
            "slack_intervals_days": self.slack_intervals_days, "impulses": self.impulses,
            "sag_limit": SAG_LIMIT, "tension_margin": TENSION_MARGIN, "note": self.note,
        }


def solution_formation(summary: dict[str, Any], model: ModelSpec) -> Formation:
    """The formation of a results folder's ``summary.json`` (masses, 1-based tethers, units) in ``model``."""
    masses = tuple(float(m) for m in summary["masses_kg"])
    edges = tuple((int(a) - 1, int(b) - 1) for a, b in summary["tethers"])
    units = Units(n_radps=float(summary["units"]["n_radps"]), mu_m3ps2=float(summary["units"]["mu_E_m3ps2"]))
    return Formation(masses, TetherGraph(len(masses), edges), units, model.forces())


def path_of(traj: Trajectory) -> Any:
    """``t -> (R, V)`` of a trajectory's dense output (the path a CM hold tracks)."""
    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = traj.sample(min(max(float(t), 0.0), float(traj.t[-1])))
        return s.R, s.V
    return path


def static_sag(formation: Formation, traj: Trajectory, t: np.ndarray, T_N: np.ndarray) -> np.ndarray | None:
    """Sag over length ``w L^2 / (8 T L)`` (``inf`` where ``T <= 0``); None without tether SRP."""
    model = formation.forces
    srp = model.srp
    if srp is None or srp.tether_diameter_m <= 0.0:
        return None
    tt, RR = ca.SX.sym("t"), ca.SX.sym("R", 3)
    u, flux = fc.solar_flux_direction(model, formation.units, tt, RR)
    geo = ca.Function("sun_line", [tt, RR], [u, flux]).map(t.size)
    s = traj.sample(t)
    u_all, flux_all = (np.asarray(x) for x in geo(t[None, :], s.R.T))
    out = np.empty((t.size, formation.n_tethers))
    for k, (a, b) in enumerate(formation.graph.edges):
        d = s.r[:, :, b] - s.r[:, :, a]
        L = np.linalg.norm(d, axis=1)
        cos = np.einsum("ni,in->n", d, u_all) / L
        load = srp.pressure_npm2 * flux_all.ravel() * srp.tether_reflectivity * srp.tether_diameter_m
        w = load * (1 - cos**2)
        T = T_N[:, k]
        with np.errstate(divide="ignore"):
            out[:, k] = np.where(T > 0.0, w * L / (8.0 * np.where(T > 0.0, T, 1.0)), np.inf)
    return out


def _spans(t_days: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """``[start, end]`` (days) of the runs of ``mask`` along the sorted times."""
    spans: list[list[float]] = []
    start = None
    for i, on in enumerate(mask):
        if on and start is None:
            start = float(t_days[i])
        if not on and start is not None:
            spans.append([start, float(t_days[i - 1])])
            start = None
    if start is not None:
        spans.append([start, float(t_days[-1])])
    return spans


def fine_tensions(traj: Trajectory, breaks_hill: np.ndarray,
                  grid: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sorted times (Hill) and tensions (N) of the verification's fine grid and around its extremes.

    The grid is :func:`~planner.solving.verify.fine_grid` within the run; around each tether's local
    extremes on it :func:`~planner.solving.verify.near_extremes` samples densely, of a run of equal
    values (a slack unilateral tether's zero tension) around its two ends only (``flat_ends_only``).
    ``grid`` is ``(t, T)`` of that grid where the caller has evaluated it already (as
    :func:`grid_times` and :func:`~planner.simulation.simulator.tension_on_grid` give it).
    """
    if grid is None:
        t = grid_times(traj, breaks_hill)
        T = tension_on_grid(traj, t)
    else:
        t, T = grid
    tn, Tn = near_extremes(traj, breaks_hill, t, T, flat_ends_only=True)
    keep = tn <= traj.t[-1]
    t_all = np.concatenate([t, tn[keep]])
    T_all = np.vstack([T, Tn[keep]])
    order = np.argsort(t_all, kind="stable")
    return t_all[order], T_all[order]


def grid_times(traj: Trajectory, breaks_hill: np.ndarray) -> np.ndarray:
    """The times of :func:`~planner.solving.verify.fine_grid` that the run reached (Hill)."""
    t, _ = fine_grid(breaks_hill)
    return t[t <= traj.t[-1]]


def replay_in_model(solution: Solution, summary: dict[str, Any], model: ModelSpec, hold_cm: bool = False,
                    rtol: float = SIM_RTOL) -> tuple[ReplayReport, Trajectory, Trajectory]:
    """Replay a solved plan in ``model``: ``(report, replayed trajectory, planned trajectory)``.

    ``summary`` is the plan's ``summary.json`` (masses, tethers, units and the floor). The planned
    trajectory is the plan replayed in the model it was made in (its verification replay).
    """
    planning = solution_formation(summary, model_of_plan(summary, len(summary["masses_kg"])))
    formation = solution_formation(summary, model)
    units = formation.units
    floor = float(summary["tension_min_N"])
    planned = replay_commands(planning, solution, rtol)
    options: dict[str, Any] = {}
    hold = CmHold(path_of(planned), HOLD_RATE) if hold_cm else None
    if hold is not None:
        options["cm_hold"] = hold
    note = ""
    if model.tethers == "unilateral":
        try:
            traj = replay_commands(formation, solution, rtol, tethers="unilateral",
                                   restitution=model.restitution, max_switches=MAX_SWITCHES, **options)
        except SolveError as exc:
            # Slack tethers that snap taut again and again without settling: the free flight is
            # not resolved, but the rigid replay still says when and by how much the floor fails.
            note = f"unilateral replay stopped ({exc}); the figures and tensions are the rigid replay's"
            traj = replay_commands(formation, solution, rtol, **options)
    else:
        traj = replay_commands(formation, solution, rtol, **options)
    t_all, T_all = fine_tensions(traj, solution.breaks_hill)
    t_days = units.hill_to_days(t_all)
    sag = static_sag(formation, traj, t_all, T_all)
    slack_times = first_slack_per_tether(traj, t_all, T_all)
    tethers = []
    for k in range(formation.n_tethers):
        i = int(np.argmin(T_all[:, k]))
        first = slack_times[k]
        sag_max, invalid = None, []
        if sag is not None:
            finite = sag[:, k][np.isfinite(sag[:, k])]
            sag_max = float(finite.max()) if finite.size else None
            invalid = _spans(t_days, np.isfinite(sag[:, k]) & (sag[:, k] > SAG_LIMIT))
        tethers.append(TetherReplay(k + 1, float(T_all[i, k]), float(T_all[i, k] / floor), float(t_days[i]),
                                    None if first is None else float(units.hill_to_days(first)),
                                    sag_max, invalid))
    firsts = [x.first_slack_days for x in tethers if x.first_slack_days is not None]
    if traj.unilateral is not None:
        for k, first in enumerate(traj.unilateral.first_slack_times):
            if first is not None:
                firsts.append(float(units.hill_to_days(first)))
                day = float(units.hill_to_days(first))
                old = tethers[k]
                if old.first_slack_days is None or day < old.first_slack_days:
                    tethers[k] = dataclasses.replace(old, first_slack_days=day)
    if traj.first_slack_time is not None:
        firsts.append(float(units.hill_to_days(traj.first_slack_time)))
    first_slack = min(firsts) if firsts else None
    min_over = min(x.min_over_floor for x in tethers)
    keeps = first_slack is None and min_over >= 1.0 - TENSION_MARGIN
    valid = sag is None or not any(x.sag_invalid_days for x in tethers)
    ps = planned.sample(t_all)
    rs = traj.sample(t_all)
    cm_dev = float(np.max(np.linalg.norm(rs.R - ps.R, axis=1))) * units.length_m / 1e3
    hold_dv = 0.0
    if hold is not None:
        u = np.array([hold.feedback(ti, rs.R[j], rs.V[j]) for j, ti in enumerate(t_all)])
        hold_dv = float(np.trapezoid(np.linalg.norm(u, axis=1), t_all)) * units.velocity_mps
    _, usk = replay_inputs(solution)
    report = ReplayReport(
        model=model, hold_cm=hold_cm, floor_N=floor, duration_days=float(units.hill_to_days(traj.t[-1])),
        tethers=tethers, first_slack_days=first_slack, min_over_floor=min_over, keeps_floor=keeps,
        straight_tethers_valid=valid,
        max_libration_deg=float(np.degrees(np.max(traj.derived.libration_rad))),
        planned_max_libration_deg=float(np.degrees(np.max(planned.derived.libration_rad))),
        max_cm_deviation_km=cm_dev, hold_delta_v_mps=hold_dv,
        planned_delta_v_mps=station_keeping_delta_v_mps(solution, usk, units),
        slack_intervals_days=_slack_intervals(traj, units), impulses=_impulses(traj, units), note=note)
    return report, traj, planned


def first_slack_per_tether(traj: Trajectory, t: np.ndarray, T: np.ndarray) -> list[float | None]:
    """First time (Hill) each tether's tension is negative on the grid (or by the simulator's own record)."""
    out: list[float | None] = []
    for k in range(T.shape[1]):
        neg = np.flatnonzero(T[:, k] < 0.0)
        out.append(float(t[neg[0]]) if neg.size else None)
    return out


def _slack_intervals(traj: Trajectory, units: Units) -> list[list[Any]]:
    """``[tether, start, end]`` (days) of the unilateral replay's slack spans (none for rigid tethers)."""
    record = traj.unilateral
    if record is None:
        return []
    return [[k + 1, float(units.hill_to_days(a)), float(units.hill_to_days(b))]
            for k, spans in enumerate(record.slack_intervals) for a, b in spans]


def _impulses(traj: Trajectory, units: Units) -> list[dict[str, Any]]:
    """Tether impulses of a unilateral replay: time (days), tether, N s, and whether it re-tautened."""
    record = traj.unilateral
    if record is None:
        return []
    return [{"time_days": float(units.hill_to_days(j.t)), "tether": j.tether + 1,
             "impulse_Ns": float(j.impulse_Ns), "retaut": bool(j.retaut)} for j in record.impulses]
