"""Monte Carlo of a plan flown closed loop in a truth model: one sample, its outcomes, and the statistics.

A :class:`MonteCarloStudy` is a solved plan (its ``solution.npz`` bytes and ``summary.json``) and an
:class:`~planner.problem.uncertainty.UncertaintySpec`. Sample ``i`` (:func:`run_sample`) draws its
perturbations (:mod:`planner.studies.montecarlo_draws`), builds the perturbed formation and initial
state, flies the plan's reel through the closed-loop reel controller
(:func:`~planner.simulation.closed_loop.closed_loop_reel`) and its station-keeping command plus, with
``mode = "continuous"``, the Hill tracker on the planned CM path
(:class:`~planner.simulation.closed_loop.HillTracker`), or with ``mode = "impulsive"`` a targeting
burn every ``interval_days`` (:class:`~planner.simulation.impulsive.ImpulsiveTracker`, its schedule
designed once per study), and measures on the verification's fine grid
(:func:`~planner.solving.fidelity.fine_tensions`):

- the least tension over the floor (per tether and overall) and the first slack time: the first
  negative tension (with unilateral tethers, the first slack event; a run whose tethers snap taut
  more than :data:`~planner.solving.fidelity.MAX_SWITCHES` times fails and counts as slack);
- the largest libration angle; the final length error ``max_k |l_k(T) - l_k,plan(T)|`` (m) and the
  final spin error ``Omega(T) / Omega_plan(T) - 1``; the CM's largest distance from the planned CM path
  (km; on the fine grid, refined across the two cells around its largest value) and the
  station-keeping delta-v (m/s): of the continuous feedback ``int |u| dt`` (Gauss-Legendre on every
  cell of the fine grid, :data:`DV_GAUSS_POINTS` points), of the impulsive burns ``sum_j |dv_j|``
  (the delivered burns, each also recorded with its time);
- each tension on :data:`BAND_POINTS` evenly spaced times (the percentile bands of the figures).

With zero uncertainty and ``mode = "off"`` a sample is exactly the deterministic replay of
:func:`~planner.solving.fidelity.replay_in_model` (same inputs to the same simulator). The slack
probability is estimated with the Wilson score interval (:func:`wilson_interval`); a sample whose
simulation failed counts as slack.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import legendre

from planner.errors import InputError, TetherplanError
from planner.physics.constants import Units
from planner.physics.formation import Formation
from planner.problem.model_files import model_of_plan
from planner.problem.uncertainty import UncertaintySpec, perturbed_masses, perturbed_surfaces
from planner.simulation.closed_loop import HillTracker, ReelLoop, SplinePath, closed_loop_reel
from planner.simulation.impulsive import BurnSchedule, ImpulsiveTracker
from planner.simulation.polyeval import ClampedPoly
from planner.simulation.simulator import simulate, tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.solving.fidelity import (
    MAX_SWITCHES,
    fine_tensions,
    first_slack_per_tether,
    grid_times,
    solution_formation,
)
from planner.solving.solution import Solution
from planner.solving.verify import NEAR_SAMPLES, fine_grid, initial_node_state, replay_commands, replay_inputs
from planner.studies.montecarlo_draws import draw_sample, perturbed_state

BAND_POINTS = 101
"""Evenly spaced times at which every sample's tensions are kept for the percentile bands."""

PATH_POINTS = 4001
"""Samples of the planned CM path behind the station keeping's spline (about 40 per day of deploy)."""

DV_GAUSS_POINTS = 3
"""Gauss-Legendre points per fine-grid cell of the continuous feedback's delta-v integral (its
error about 1e-9 of the value on deploy, against the trapezoid rule's 2e-7 on the same grid)."""

QUANTILES = (0.01, 0.05, 0.5, 0.95, 0.99)
"""Quantiles of every outcome reported in ``montecarlo.json``."""

OUTCOMES = ("min_tension_over_floor", "max_libration_deg", "final_length_error_m",
            "final_spin_error_fraction",
            "max_cm_deviation_km", "sk_delta_v_mps")
"""The scalar outcomes of every sample whose quantiles are reported."""

Z95 = 1.959963984540054
"""The two-sided 95 % standard normal quantile."""


@dataclass(frozen=True)
class MonteCarloStudy:
    """A plan and its uncertainty: everything a worker needs for any sample (picklable, hashable)."""

    uncertainty: UncertaintySpec
    plan_npz: bytes
    summary_json: str
    plan_name: str

    def __post_init__(self) -> None:
        sk = self.uncertainty.station_keeping
        days = float(self.summary.get("duration_s", math.inf)) / 86400.0
        if sk.mode == "impulsive" and sk.interval_days is not None and sk.interval_days > days:
            raise InputError(f"{self.uncertainty.source}: station_keeping.interval_days = "
                             f"{sk.interval_days:g} is longer than the plan ({days:.4g} days): "
                             "no burn would fly")

    @property
    def summary(self) -> dict[str, Any]:
        """The plan's ``summary.json``."""
        return dict(json.loads(self.summary_json))

    def fingerprint(self) -> str:
        """Hash of the plan and the uncertainty: stored samples of another study are not reused."""
        h = hashlib.sha256(self.plan_npz)
        h.update(self.summary_json.encode())
        h.update(repr(self.uncertainty).encode())
        return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class _Prepared:
    """What every sample of a study shares (computed once per worker process)."""

    solution: Solution
    summary: dict[str, Any]
    nominal: Formation
    planned: Trajectory
    path: SplinePath
    duration: float
    ticks: int
    burns: BurnSchedule | None
    planned_R: np.ndarray
    """The planned CM ``R`` ``(N, 3)`` on the fine grid (:func:`~planner.solving.verify.fine_grid`)."""


def _load_solution(data: bytes) -> Solution:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "plan.npz"
        path.write_bytes(data)
        return Solution.load(path)


@functools.lru_cache(maxsize=4)
def _prepared(study: MonteCarloStudy) -> _Prepared:
    solution = _load_solution(study.plan_npz)
    summary = study.summary
    S = len(summary["masses_kg"])
    planning = solution_formation(summary, model_of_plan(summary, S))
    planned = replay_commands(planning, solution, study.uncertainty.rtol)
    nominal = solution_formation(summary, study.uncertainty.model)
    duration = float(solution.breaks_hill[-1])
    period = study.uncertainty.reels.period_s * nominal.units.n_radps  # as in _reel_loop
    ticks = int(np.arange(0.0, duration, period).size)
    t = np.linspace(0.0, float(planned.t[-1]), PATH_POINTS)
    s = planned.sample(t)
    path = SplinePath(t, np.hstack([s.R, s.V]))
    sk = study.uncertainty.station_keeping
    burns = None
    if sk.mode == "impulsive" and sk.interval_days is not None:
        interval = sk.interval_days / nominal.units.hill_to_days(1.0)
        try:
            burns = BurnSchedule.targeting(path, interval, duration)
        except ValueError as exc:
            raise InputError(f"{study.uncertainty.source}: station_keeping.interval_days: {exc}") from None
    planned_R = planned.sample(fine_grid(solution.breaks_hill)[0]).R
    return _Prepared(solution, summary, nominal, planned, path, duration, ticks, burns, planned_R)


def _reel_loop(study: MonteCarloStudy, prep: _Prepared) -> ReelLoop:
    bounds = prep.summary.get("parameters", {}).get("bounds", {})
    units = prep.nominal.units
    n = units.n_radps
    reels = study.uncertainty.reels
    rate = bounds.get("rate_max_mps")
    accel = bounds.get("accel_max_mps2")
    return ReelLoop(length_gain=reels.length_gain_per_s / n, rate_gain=reels.rate_gain_per_s / n,
                    period=reels.period_s * n, rate_max=None if rate is None else rate / n,
                    accel_max=None if accel is None else accel / n**2)


def _tether_options(study: MonteCarloStudy) -> dict[str, Any]:
    model = study.uncertainty.model
    if model.tethers == "unilateral":
        return {"tethers": "unilateral", "restitution": model.restitution, "max_switches": MAX_SWITCHES}
    return {}


def fly(study: MonteCarloStudy, index: int) -> tuple[dict[str, float], Trajectory, Any, int]:
    """Simulate sample ``index``: its draws as columns, the trajectory, the CM feedback, saturated ticks."""
    prep = _prepared(study)
    unc, sol, summary = study.uncertainty, prep.solution, prep.summary
    S, K = prep.nominal.n_satellites, prep.nominal.n_tethers
    draws = draw_sample(unc, index, S, K, prep.ticks)
    model = perturbed_surfaces(unc.model, draws.area_fraction, draws.reflectivity)
    masses = perturbed_masses(prep.nominal.masses_kg, draws.mass_fraction)
    formation = Formation(masses, prep.nominal.graph, prep.nominal.units, model.forces())
    spin_hill = float(summary["parameters"]["formation"]["spin_rate_radps"]) / prep.nominal.units.n_radps
    state0 = perturbed_state(formation, prep.nominal, initial_node_state(sol), draws, spin_hill)
    plan_reel, usk = replay_inputs(sol)
    n = prep.nominal.units.n_radps
    run = closed_loop_reel(plan_reel, _reel_loop(study, prep), prep.duration,
                           draws.tether_length_m,
                           draws.reel_length_noise_m, draws.reel_rate_noise_mps / n)
    # The command held at its ends, as in the replay (the same values, evaluated by index).
    usk_fn = None if usk is None else ClampedPoly(usk)
    ex = draws.sk_execution
    execution = (float(ex[0]), float(ex[1]), float(ex[2]))
    tracker: HillTracker | ImpulsiveTracker | None = None
    options = _tether_options(study)
    if unc.station_keeping.mode == "continuous":
        tracker = options["cm_hold"] = HillTracker(prep.path, unc.station_keeping.rate_n, execution)
    elif prep.burns is not None:
        tracker = options["cm_burns"] = ImpulsiveTracker(prep.burns, execution)
    traj = simulate(formation, state0, run.reel, prep.duration, usk=usk_fn, rtol=unc.rtol,
                    breakpoints=tuple(float(b) for b in sol.breaks_hill[1:-1]), **options)
    return draws.columns(), traj, tracker, run.saturated_ticks


def state0_lengths(formation: Formation, state: Any) -> np.ndarray:
    """Tether distances (m) of an initial state."""
    r = np.asarray(state.r, float)
    return np.array([np.linalg.norm(r[:, b] - r[:, a]) for a, b in formation.graph.edges])


def run_sample(study: MonteCarloStudy, index: int) -> dict[str, Any]:
    """The record of sample ``index``: its draws, outcomes and tension series (see the module docstring)."""
    prep = _prepared(study)
    record: dict[str, Any] = {"index": index, "sample_id": f"sample-{index:05d}"}
    try:
        draws, traj, tracker, saturated = fly(study, index)
    except (ArithmeticError, ValueError, RuntimeError, TetherplanError) as exc:  # collapsed, or failed
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return {**record, "status": "failed", "error": message}
    record["draws"] = draws
    record["outcomes"] = {**_outcomes(study, prep, traj, tracker), "reel_saturated_ticks": saturated}
    record["sk_burns"] = burn_records(traj, prep.nominal.units)
    t_band = np.linspace(0.0, float(traj.t[-1]), BAND_POINTS)
    record["_tension_band_N"] = tension_on_grid(traj, t_band).T.tolist()
    record["status"] = "ok"
    return record


def _outcomes(study: MonteCarloStudy, prep: _Prepared, traj: Trajectory, tracker: Any) -> dict[str, Any]:
    units = prep.nominal.units
    floor = float(prep.summary["tension_min_N"])
    breaks = prep.solution.breaks_hill
    # The dense output on the fine grid is evaluated once: for its tensions and the CM's deviation.
    t_grid = grid_times(traj, breaks)
    y_grid = traj.dense.y(t_grid)
    t, T = fine_tensions(traj, breaks, (t_grid, tension_on_grid(traj, t_grid, y_grid)))
    firsts = [x for x in first_slack_per_tether(traj, t, T) if x is not None]
    if traj.first_slack_time is not None:
        firsts.append(float(traj.first_slack_time))
    first = None if not firsts else float(units.hill_to_days(min(firsts)))
    dv = 0.0
    if isinstance(tracker, HillTracker):
        dv = _feedback_delta_v(traj, tracker, t_grid) * units.velocity_mps
    elif traj.burns:
        dv = float(sum(np.linalg.norm(b.dv) for b in traj.burns)) * units.velocity_mps
    end = float(traj.t[-1])
    final = state0_lengths(traj.formation, traj.sample(end))
    planned_final = state0_lengths(traj.formation, prep.planned.sample(end))
    spin, spin_plan = float(traj.derived.spin_n[-1]), float(prep.planned.derived.spin_n[-1])
    mins = T.min(axis=0) / floor
    out: dict[str, Any] = {
        "slack": first is not None, "first_slack_days": first,
        "min_tension_over_floor": float(mins.min()),
        "max_libration_deg": float(np.degrees(np.max(traj.derived.libration_rad))),
        "final_length_error_m": float(np.max(np.abs(final - planned_final))),
        "final_spin_error_fraction": spin / spin_plan - 1.0,
        "max_cm_deviation_km": _max_cm_deviation(traj, prep, t_grid, y_grid[:, 0:3]) * units.length_m / 1e3,
        "sk_delta_v_mps": dv, "sk_burn_count": len(traj.burns)}
    for k, value in enumerate(mins):
        out[f"tether{k + 1}_min_over_floor"] = float(value)
    return out


def _feedback_delta_v(traj: Trajectory, tracker: HillTracker, t_grid: np.ndarray) -> float:
    """``int |u| dt`` (Hill units) of the continuous feedback: :data:`DV_GAUSS_POINTS`-point
    Gauss-Legendre on every cell of the fine grid ``t_grid`` (sorted)."""
    g, w = legendre.leggauss(DV_GAUSS_POINTS)
    a, b = t_grid[:-1, None], t_grid[1:, None]
    t = (0.5 * (a + b) + 0.5 * (b - a) * g[None, :]).ravel()
    s = traj.sample(t)
    u = np.linalg.norm(tracker.feedback_on(t, s.R, s.V), axis=1).reshape(a.size, g.size)
    return float(np.sum(0.5 * (b - a) * w[None, :] * u))


def _max_cm_deviation(traj: Trajectory, prep: _Prepared, t_grid: np.ndarray, R_grid: np.ndarray) -> float:
    """``max |R - R_p|`` (Hill units) over the fine grid, refined at :data:`NEAR_SAMPLES` points
    across the two cells around the grid's largest value."""
    dev = np.linalg.norm(R_grid - prep.planned_R[:t_grid.size], axis=1)
    i = int(np.argmax(dev))
    t = np.linspace(t_grid[max(i - 1, 0)], t_grid[min(i + 1, t_grid.size - 1)], NEAR_SAMPLES)
    near = np.linalg.norm(traj.sample(t).R - prep.planned.sample(t).R, axis=1)
    return float(max(dev[i], np.max(near)))


def burn_records(traj: Trajectory, units: Units) -> list[dict[str, Any]]:
    """Every impulsive burn of a sample: time (days), delivered delta-v (m/s, Hill axes) and its size."""
    out = []
    for b in traj.burns:
        dv = np.asarray(b.dv, float) * units.velocity_mps
        out.append({"t_days": float(units.hill_to_days(b.t)), "dv_mps": [float(x) for x in dv],
                    "dv_magnitude_mps": float(np.linalg.norm(dv))})
    return out


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927, JASA 22, 209-212).

    ``(p + z^2/2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)`` with ``p = successes / n``.
    """
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    # At 0 and n successes one end is exactly 0 or 1 (centre and half-width cancel in exact arithmetic).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Slack probability with its Wilson 95 % interval and the :data:`QUANTILES` of every outcome."""
    n = len(records)
    ok = [r for r in records if r.get("status") == "ok"]
    slack = sum(1 for r in records if r.get("status") != "ok" or r["outcomes"]["slack"])
    lo, hi = wilson_interval(slack, n)
    quantiles: dict[str, dict[str, float | None]] = {}
    for name in OUTCOMES:
        values = np.array([r["outcomes"][name] for r in ok], float)
        quantiles[name] = {f"q{round(q * 100):02d}": (float(np.quantile(values, q)) if values.size else None)
                           for q in QUANTILES}
    firsts = [r["outcomes"]["first_slack_days"] for r in ok if r["outcomes"]["first_slack_days"] is not None]
    return {"samples": n, "slack_samples": slack, "failed_samples": n - len(ok),
            "slack_probability": slack / n if n else None, "slack_probability_wilson95": [lo, hi],
            "first_slack_days_median": float(np.median(firsts)) if firsts else None, "quantiles": quantiles}
