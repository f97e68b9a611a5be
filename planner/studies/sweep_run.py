"""One run of a sweep: apply its parameters to the base problem, simulate or optimize, measure.

Metrics (the table columns of :mod:`planner.surfaces.sweep`):

- ``min_tension_N``, ``min_tension_days``: least tension on a grid of ``samples_per_spin``
  samples per spin period; ``first_slack_days``: the first negative tension (simulator event
  root, tether impulse, or a negative tension on the metric grid), empty if the tethers stay
  taut; ``slack``: whether there is one. After the first slack time the simulator carries on
  with the tethers as struts, which is not physical: every metric below except the
  station-keeping delta-v is taken up to the first slack time only (the tension metrics up to
  the last grid row before it);
- ``max_libration_deg``: largest angle between the formation normal and its inertially fixed
  initial direction; ``spin_min_n``, ``spin_max_n``: range of the inertial
  spin rate;
- ``cm_dev_reference_max_km``: largest deviation of the CM from its reference orbit caused by
  the formation, from the deviation equation below; ``cm_dev_sim_max_km``: the same read off
  the simulator's CM (``R - R_ref``: it includes the reference orbit's own error and the
  integrator's, and shows the noise floor of a direct difference);
- ``sk_delta_v_mps``: station-keeping delta-v; simulated runs have no thrust and report the
  delta-v that would hold the CM exactly on its (natural) reference orbit,
  ``int |a_couple| dt``; optimized runs report ``int |u_sk| dt`` of the plan.

CM deviation without cancellation: the CM equation ``R'' + 2 z x R' = grad Phi(R) + a_couple +
u_sk`` (:func:`planner.physics.formation.cm_acceleration`) minus the same equation for the
exact periodic orbit that ``R_ref`` samples gives, for ``d = R - R_ref``,
``d'' + 2 z x d' = [grad Phi(R_ref + d) - grad Phi(R_ref)] + a_couple(R_ref + d, r) + u_sk``
with the bracket from :func:`planner.physics.hill.grad_phi_difference`. It is integrated
with ``d`` scaled by ``eps = (l_max / L_H)^2`` (so the state is O(1)), ``a_couple`` taken
from the simulated relative positions. ``d`` is stored every ``cm_sample_days`` so that the
sweep can difference two runs at identical times (``cm_dev_baseline_max_m``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import traceback
from typing import Any

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from planner.errors import InputError
from planner.physics import formation as fm
from planner.physics import hill
from planner.problem import reels
from planner.problem.initial import initial_state
from planner.problem.reference import ReferenceOrbit, reference_orbit
from planner.problem.spec import OrbitParameter, Problem
from planner.simulation.simulator import simulate
from planner.simulation.trajectory import Trajectory
from planner.studies.sweep_spec import RunSpec, SweepSpec

DEVIATION_RTOL = 1e-12
"""Relative tolerance of the deviation integration (its noise floor is measured in tests)."""

MAX_GRID = 400_000


def apply_parameters(problem: Problem, run: RunSpec) -> Problem:
    """The base problem with the run's parameters applied (``dataclasses.replace``; no I/O).

    ``reel_rate_mps`` and ``rtol`` are not problem data; :func:`maneuver_duration_s`
    resolves the rate into a duration.
    """
    units = problem.units
    form, orbit, horizon, final = problem.formation, problem.orbit, problem.horizon, problem.final
    K = problem.n_tethers
    for name, value in run.values:
        if name == "spin_rate_n":
            form = dataclasses.replace(form, spin_rate_radps=units.rate_to_radps(value))
        elif name == "spin_rate_radps":
            form = dataclasses.replace(form, spin_rate_radps=value)
        elif name in ("orbit_az_km", "orbit_ax_km"):
            parameter: OrbitParameter = "az_km" if name == "orbit_az_km" else "ax_km"
            orbit = dataclasses.replace(orbit, parameter=parameter, value=value)
        elif name == "initial_length_m":
            form = dataclasses.replace(form, initial_lengths_m=(value,) * K)
        elif name == "final_length_m":
            final = dataclasses.replace(final, lengths_m=(value,) * K)
        elif name == "duration_days":
            horizon = dataclasses.replace(horizon, duration_s=value * 86400.0, duration_periods=None)
    return dataclasses.replace(problem, formation=form, orbit=orbit, horizon=horizon, final=final)


def end_lengths_m(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Initial and final tether lengths (final = initial when the problem leaves them free)."""
    l0 = np.asarray(problem.formation.initial_lengths_m, float)
    l1 = np.asarray(problem.final.lengths_m if problem.final.lengths_m is not None else l0, float)
    return l0, l1


def maneuver_duration_s(problem: Problem, run: RunSpec, spec: SweepSpec) -> float:
    """Duration of the reel maneuver: ``max |l1 - l0| / rate`` for a reel rate, else the horizon."""
    rate = run.value("reel_rate_mps")
    if rate is None and spec.mode == "simulate":
        rate = spec.simulate.reel_rate_mps
    days = run.value("duration_days") if spec.mode == "simulate" else None
    if days is None and spec.mode == "simulate":
        days = spec.simulate.duration_days
    if rate is not None:
        l0, l1 = end_lengths_m(problem)
        travel = float(np.max(np.abs(l1 - l0)))
        if travel <= 0.0:
            raise InputError("reel_rate_mps needs tethers that change length (final_length_m != initial)")
        return travel / rate
    return days * 86400.0 if days is not None else problem.horizon.duration_s


def reel_law(law: str, l0: np.ndarray, l1: np.ndarray, duration_hill: float) -> reels.ReelProfile:
    """The prescribed reel of a simulate-mode run, finishing at ``duration_hill``."""
    if np.all(l1 == l0):
        return reels.CosineReel(l0, l1, duration_hill)
    if law == "constant":
        return reels.ConstantRateReel(l0, l1, np.abs(l1 - l0) / duration_hill)
    if law == "exponential":
        return reels.ExponentialReel.over_duration(l0, l1, duration_hill)
    return reels.CosineReel(l0, l1, duration_hill)


@functools.lru_cache(maxsize=16)
def _deviation_fn(formation: fm.Formation, eps: float) -> ca.Function:
    """``(R_ref, y, r, u_sk) -> (y', |a_couple(R_ref)| / eps)``, ``y = (d, d') / eps`` (module docstring)."""
    S = formation.n_satellites
    R_ref, y, u = ca.SX.sym("R_ref", 3), ca.SX.sym("y", 6), ca.SX.sym("u", 3)
    r = ca.SX.sym("r", 3, S)
    d, dv = eps * y[0:3], eps * y[3:6]
    _, a_c = fm.second_order_terms(formation, R_ref + d, r)
    _, a_ref = fm.second_order_terms(formation, R_ref, r)
    acc = hill.grad_phi_difference(R_ref, d) - hill.coriolis(dv) + a_c + u
    outs = [ca.vertcat(y[3:6], acc / eps), ca.norm_2(a_ref) / eps]
    return ca.Function("cm_deviation", [R_ref, y, r, u], outs)


@dataclasses.dataclass(frozen=True)
class Deviation:
    """CM deviation ``d = R - R_ref`` (Hill units) at ``t`` (Hill) and the coupling delta-v integral."""

    t: np.ndarray
    d: np.ndarray
    coupling_dv_hill: float


def cm_deviation(traj: Trajectory, reference: ReferenceOrbit, t_out: np.ndarray,
                 rtol: float = DEVIATION_RTOL) -> Deviation:
    """Integrate the CM deviation equation along a simulated trajectory (module docstring).

    Segment by segment of the simulation (the relative velocities jump at reel impulses;
    the positions that ``a_couple`` needs are continuous). ``usk`` is the trajectory's own.
    """
    form = traj.formation
    size = float(np.max(traj.l)) / form.units.length_m
    eps = size * size
    fn = _deviation_fn(form, eps)
    usk = traj.usk_fn
    dense = traj.dense

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        sample = dense(t)
        u = np.zeros(3) if usk is None else np.asarray(usk(t), float)
        dy, a = fn(reference.state(t)[0:3], z[0:6], sample.r, u)
        return np.concatenate([np.asarray(dy).ravel(), [float(a)]])

    z = np.zeros(7)
    out = np.empty((t_out.size, 3))
    for a, b in zip(dense.starts, dense.ends, strict=True):
        sol = solve_ivp(rhs, (a, b), z, method="DOP853", rtol=rtol, atol=rtol * 1e-3, dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"CM deviation integration failed: {sol.message}")
        mask = (t_out >= a) & (t_out <= b)
        if np.any(mask):
            out[mask] = sol.sol(t_out[mask])[0:3].T
        z = sol.y[:, -1]
    return Deviation(t_out, eps * out, eps * float(z[6]))


def metric_grid(duration_hill: float, spin_n: float, l0: np.ndarray, l1: np.ndarray,
                per_spin: int) -> np.ndarray:
    """Uniform grid with ``per_spin`` samples per period of the fastest spin (``W L^2`` conserved)."""
    w_max = max(abs(spin_n), abs(spin_n) * float(np.max(l0) / np.min(l1)) ** 2, 1.0)
    n = int(min(MAX_GRID, max(201, math.ceil(duration_hill * w_max / (2.0 * math.pi) * per_spin) + 1)))
    return np.linspace(0.0, duration_hill, n)


def first_slack_time(traj: Trajectory) -> float | None:
    """Earliest of the simulator's slack events and the first grid sample with a negative tension.

    The simulator finds sign changes of each tension between its own steps; a dip below zero
    and back within one step is seen only on the (finer) metric grid.
    """
    times = [] if traj.first_slack_time is None else [traj.first_slack_time]
    negative = np.flatnonzero(np.any(traj.T_N < 0.0, axis=1))
    if negative.size:
        times.append(float(traj.t[negative[0]]))
    return min(times) if times else None


def trajectory_metrics(traj: Trajectory, reference: ReferenceOrbit, cm_dt_hill: float) -> dict[str, Any]:
    """Every simulate-mode metric of one trajectory, plus the stored CM deviation history."""
    units = traj.formation.units
    t = traj.t
    dev = cm_deviation(traj, reference, t)
    n_cm = int(math.floor(t[-1] / cm_dt_hill + 1e-9)) + 1
    t_cm = cm_dt_hill * np.arange(n_cm)
    hist = cm_deviation(traj, reference, t_cm)
    raw = traj.R - reference.state(t)[:, 0:3]
    slack = first_slack_time(traj)
    keep = np.ones(t.size, bool) if slack is None else t <= slack
    keep[0] = True
    before = np.flatnonzero(keep & (t < slack)) if slack is not None else np.flatnonzero(keep)
    T_before = traj.T_N[before if before.size else [0]]
    rows = before if before.size else np.array([0])
    i_min = np.unravel_index(int(np.argmin(T_before)), T_before.shape)
    min_t = float(T_before[i_min])
    if slack is None or traj.min_tension_time < slack:
        min_t = min(min_t, traj.min_tension_N)
    spin = traj.derived.spin_n[keep]
    return {
        "min_tension_N": min_t,
        "min_tension_days": units.hill_to_days(float(t[rows[i_min[0]]])),
        "first_slack_days": None if slack is None else units.hill_to_days(slack),
        "slack": slack is not None,
        "max_libration_deg": float(np.max(traj.derived.libration_deg[keep])),
        "spin_min_n": float(np.min(spin)),
        "spin_max_n": float(np.max(spin)),
        "cm_dev_reference_max_km": units.hill_to_km(float(np.max(np.linalg.norm(dev.d[keep], axis=1)))),
        "cm_dev_sim_max_km": units.hill_to_km(float(np.max(np.linalg.norm(raw[keep], axis=1)))),
        "sk_delta_v_mps": dev.coupling_dv_hill * units.velocity_mps,
        "_cm_dev_m": (hist.d * units.length_m).tolist(),
    }


def simulate_run(spec: SweepSpec, run: RunSpec) -> tuple[dict[str, Any], Trajectory]:
    """Simulate one run under the sweep's reel law: resolved parameters and metrics, and the trajectory."""
    settings = spec.simulate
    problem = apply_parameters(spec.problem, run)
    units = problem.units
    duration_s = maneuver_duration_s(problem, run, spec)
    T = units.time_to_hill(duration_s)
    total = T + units.days_to_hill(settings.hold_days)
    if settings.horizon_days is not None:
        total = units.days_to_hill(settings.horizon_days)
        if total < T * (1.0 - 1e-12):
            raise InputError(f"the maneuver takes {duration_s / 86400.0:.6g} d, longer than horizon_days "
                             f"= {settings.horizon_days:g}; lengthen the horizon or speed up the reel")
    l0, l1 = end_lengths_m(problem)
    reel = reel_law(settings.reel_law, l0, l1, T)
    _, ldot0, _ = reel.profile(0.0)
    problem = dataclasses.replace(problem, formation=dataclasses.replace(
        problem.formation, initial_rates_mps=tuple(units.speed_rel_to_mps(float(x)) for x in ldot0)))
    reference = reference_orbit(problem.orbit, units)
    state0 = initial_state(problem, reference)
    spin_n = units.rate_to_hill(problem.formation.spin_rate_radps)
    grid = metric_grid(total, spin_n, l0, l1, settings.samples_per_spin)
    rtol = run.value("rtol") or settings.rtol
    formation = problem.formation.formation(units, problem.model.forces())
    traj = simulate(formation, state0, reel, total, rtol=rtol, t_eval=grid)
    metrics = trajectory_metrics(traj, reference, units.days_to_hill(settings.cm_sample_days))
    return {**resolved_parameters(problem, duration_s, l0, l1), **metrics}, traj


def resolved_parameters(problem: Problem, duration_s: float, l0: np.ndarray,
                        l1: np.ndarray) -> dict[str, Any]:
    """The physical parameters of a run, whether swept or inherited from the base problem."""
    units = problem.units
    orbit = problem.orbit
    return {
        "spin_rate_n": units.rate_to_hill(problem.formation.spin_rate_radps),
        "initial_length_m": float(np.max(l0)),
        "final_length_m": float(np.max(l1)),
        "reel_rate_mps": float(np.max(np.abs(l1 - l0))) / duration_s,
        "duration_days": duration_s / 86400.0,
        "orbit": orbit.family if orbit.value is None else f"{orbit.family} {orbit.parameter}={orbit.value:g}",
    }


def _total_iterations(solution: Any) -> int:
    """IPOPT iterations of a solve, summed over its meshes when it was refined."""
    passes = solution.mesh_history or [{"iterations": solution.iterations}]
    return sum(int(h["iterations"]) for h in passes)


def optimize_run(spec: SweepSpec, run: RunSpec,
                 warm_start: Any = None) -> tuple[dict[str, Any], Any, Trajectory]:
    """Solve one run (warm-started from ``warm_start`` if given), verify it and measure its replay.

    The physical metrics come from the verification's replay of the collocated plan through the
    forward simulator (the same code as simulated runs), the minimum tension from its fine grid
    and the delta-v from ``int |u_sk| dt`` of the plan. A run whose solve does not reach a
    verified optimum still reports its metrics; its ``solver_status`` says what happened.
    """
    from planner.solving.solve import solve
    from planner.solving.verified_solve import is_verified, solve_verified
    from planner.solving.verify import solution_kkt, verify
    from planner.transcription.blocks import DerivativeCache

    problem = apply_parameters(spec.problem, run)
    duration_s = maneuver_duration_s(problem, run, spec)
    if run.value("reel_rate_mps") is not None:
        problem = dataclasses.replace(problem, horizon=dataclasses.replace(
            problem.horizon, duration_s=duration_s, duration_periods=None))
    settings = spec.optimize
    check = None
    if settings.max_refinements:
        checked = solve_verified(problem, intervals=settings.intervals, degree=settings.degree,
                                 warm_start=warm_start, max_refinements=settings.max_refinements,
                                 templates=DerivativeCache())  # shared by the run's repair passes
        solution, check = checked.solution, checked.verification
    else:
        solution = solve(problem, intervals=settings.intervals, degree=settings.degree, warm_start=warm_start)
    if check is None:  # not yet replayed (solve_verified replays optimal solutions only)
        check = verify(problem, solution)
    kkt = solution_kkt(problem, solution)
    reference = reference_orbit(problem.orbit, problem.units)
    cm_dt = problem.units.days_to_hill(spec.simulate.cm_sample_days)
    l0, l1 = end_lengths_m(problem)
    if settings.horizon_days is None:
        traj = check.trajectory
        metrics = trajectory_metrics(traj, reference, cm_dt)
        metrics.update(min_tension_N=check.tension_min.tension_N,
                       min_tension_days=check.tension_min.time_s / 86400.0)
    else:
        traj = _replay_over_window(problem, solution, settings.horizon_days, settings.samples_per_spin)
        metrics = trajectory_metrics(traj, reference, cm_dt)
    metrics.update(
        sk_delta_v_mps=check.delta_v_mps, objective=solution.objective, solver_status=solution.solver_status,
        solution_status=solution.status,
        iterations=_total_iterations(solution),
        kkt_worst=kkt.worst(), sim_state_error_max=check.agreement.scaled_error,
        sim_drift_max=check.max_drift, verified=is_verified(solution, check, kkt))
    return {**resolved_parameters(problem, duration_s, l0, l1), **metrics}, solution, traj


def _replay_over_window(problem: Problem, solution: Any, horizon_days: float, per_spin: int) -> Trajectory:
    """The plan's reel and station keeping replayed, then the reels held and the thrust off, up to the window.

    The collocated controls are replayed exactly as in :mod:`planner.solving.verify`; the reel
    holds its final lengths after the plan (:class:`~planner.problem.reels.PiecewisePolynomialReel`).
    """
    from planner.solving.verify import initial_node_state, replay_inputs

    units = problem.units
    end = float(solution.breaks_hill[-1])
    total = units.days_to_hill(horizon_days)
    if total < end * (1.0 - 1e-12):
        raise InputError(f"the plan takes {units.hill_to_days(end):.6g} d, longer than optimize.horizon_days "
                         f"= {horizon_days:g}; lengthen the window")
    reel, usk = replay_inputs(solution)

    def usk_fn(t: float) -> np.ndarray:
        if usk is None or t > end:
            return np.zeros(3)
        return np.asarray(usk(min(max(float(t), 0.0), end)), float).reshape(3)

    l0, l1 = end_lengths_m(problem)
    grid = metric_grid(total, units.rate_to_hill(problem.formation.spin_rate_radps), l0, l1, per_spin)
    formation = problem.formation.formation(units, problem.model.forces())
    return simulate(formation, initial_node_state(solution), reel, total, usk=usk_fn,
                    rtol=1e-10, t_eval=grid, breakpoints=tuple(float(b) for b in solution.breaks_hill[1:]))


def execute_run(spec: SweepSpec, run: RunSpec,
                warm_start: Any = None) -> tuple[dict[str, Any], Any, Trajectory | None]:
    """Run one sweep point; never raises for a failing run (the error is recorded).

    Returns the JSON-ready record, in optimize mode the solution for the next warm start
    (``None`` otherwise), and the trajectory (simulated, or the replay of the optimized plan;
    ``None`` for a failed run). :class:`KeyboardInterrupt` is not caught: an interrupted sweep
    stops.
    """
    start = time.perf_counter()
    record: dict[str, Any] = {"run_id": run.run_id, "index": run.index, "parameters": dict(run.values)}
    solution, traj = None, None
    try:
        if spec.mode == "simulate":
            record["metrics"], traj = simulate_run(spec, run)
        else:
            record["metrics"], solution, traj = optimize_run(spec, run, warm_start)
        record["status"] = "ok"
        record["error"] = ""
    except Exception as exc:  # a failing run is data, not a crash of the sweep
        record["status"] = "error"
        last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})" if last else ""
        record["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}{where}"
        record["metrics"] = {}
    record["wall_time_s"] = time.perf_counter() - start
    return record, solution, traj
