"""Verification of a collocation solution by simulator replay.

The collocated controls are replayed exactly, not resampled: the reel accelerations as the
control polynomials of the solution (:meth:`Solution.lddot_ppoly`, integrated exactly by
:class:`~planner.problem.reels.PiecewisePolynomialReel`) and the station-keeping
acceleration as its own collocation polynomial, through the independent forward simulator
from the solution's initial node, with ``rtol = 1e-10``. Reported:

- the scaled state error at every node (the ``N d + 1`` distinct nodes), in the norm of
  ``scipy.integrate``'s error control with the NLP's own reference magnitudes ``x_ref``
  (:mod:`planner.transcription.scaling`) as the absolute scale::

      e = max over nodes of || (x_sim - x_col) / (STATE_RTOL (x_ref + |x_col|)) ||_2 / sqrt(n)

  i.e. ``rtol = STATE_RTOL`` and ``atol = STATE_RTOL x_ref`` per component; the compared
  state is ``(r, v, l, ldot)`` and, when the CM is a decision variable, its deviation
  ``(dR, dV)`` from the reference orbit (so the O(1) CM position is not compared with an
  O(1) tolerance). Plain maxima in SI units are reported alongside;
- the minimum tension from the replay on a grid :data:`FINE_PER_INTERVAL` points per mesh
  interval (ten times the ``d`` nodes of degree 3), both one-sided limits at every mesh
  break, with its time and tether; the same minimum of the collocation's own tension
  polynomials; the first slack time of the replay;
- the largest constraint drift ``| |r_b - r_a| - l_k | / l_k`` of the replay on that grid;
- the station-keeping delta-v ``int |u_sk| dt`` of the collocated control (m/s).

The verification passes when ``e <= 1``, the replay's fine-grid minimum tension is at least
``(1 - TENSION_MARGIN)`` times the floor, no tether went slack and, where a ceiling is set,
the fine-grid maximum tension is at most ``(1 + TENSION_MARGIN)`` times the ceiling. With
``final.taut_after_stop`` the replay's final state must moreover stay taut with the reels
stopped over a whole orbit (:mod:`planner.solving.after_stop`: a dense rigid-spin check and a
simulation of the stopped formation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.polynomial import legendre
from scipy.interpolate import PPoly

from planner.physics.constants import Units
from planner.physics.derived import derived_quantities
from planner.physics.formation import Formation
from planner.problem.initial import InitialState, initial_state
from planner.problem.reels import PiecewisePolynomialReel
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate, tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.solving.kkt import KKTReport, kkt_check
from planner.solving.solution import Solution
from planner.timing import Stopwatch
from planner.transcription import radau as co
from planner.transcription.nlp import Transcription

if TYPE_CHECKING:
    from planner.solving.after_stop import AfterStop

STATE_RTOL = 1e-3
"""Relative accuracy claimed for the collocated states (and ``atol = STATE_RTOL x_ref``).

The node error of Radau IIA of degree 3 is dominated by the spin phase accumulated over
many revolutions and falls as ``h^5``: measured on deploy, ``max |r_sim - r_col|`` is 170 m
at 20 intervals, 23 m at 30, 5.5 m at 40 and 0.17 m at 80 (2 km triangle, 5 revolutions),
i.e. a scaled error of 39, 6.0, 1.3 and 0.04 against this claim. An exported plan should be
what it claims to within 0.1 % of the reference magnitudes (2 m on a 2 km triangle); the
repair loop refines the mesh where the default one does not reach it (deploy: 30 -> 60
intervals). A wrong replay (a control shifted by one node, a missing input) exceeds it by
orders of magnitude more."""

SIM_RTOL = 1e-10
"""Integrator tolerance of the replay."""

TENSION_MARGIN = 1e-3
"""The replay's fine-grid minimum tension may fall this fraction below the floor (a verified
plan keeps its tensions at or above the floor within 0.1 %)."""

FINE_PER_INTERVAL = 30
"""Fine-grid points per mesh interval (at least ten times the mesh)."""


def control_ppoly(solution: Solution, columns: slice) -> PPoly:
    """The collocation control polynomials of ``U[..., columns]`` as one vector-valued PPoly.

    On interval ``i`` the polynomial of degree ``d - 1`` through the values at the
    collocation points (as :meth:`Solution.lddot_ppoly` for the reel accelerations), in Hill
    time; ``c`` has shape ``(d, N, n_columns)``.
    """
    h = np.diff(solution.breaks_hill)
    C = co.control_polynomial_coefficients(solution.degree)
    U = solution.U[..., columns]  # (N, d, m)
    c = np.einsum("pj,ijm->pim", C, U)
    powers = np.arange(solution.degree - 1, -1, -1)[:, None, None]
    return PPoly(c / h[None, :, None] ** powers, solution.breaks_hill)


def replay_inputs(solution: Solution) -> tuple[PiecewisePolynomialReel, PPoly | None]:
    """The replay reel (exact antiderivatives of the control polynomials) and the u_sk polynomial."""
    K = solution.n_teth
    l0 = solution.length_m[0, 0]
    ldot0 = solution.rate_mps[0, 0] / solution.n_radps
    reel = PiecewisePolynomialReel(solution.lddot_ppoly(), l0, ldot0)
    usk = control_ppoly(solution, slice(K, K + 3)) if solution.station_keeping else None
    return reel, usk


def initial_node_state(solution: Solution) -> InitialState:
    """The state of the solution's initial node (CM in Hill units, satellites in m, m per Hill time)."""
    cm = solution.cm_hill[0, 0]
    v = solution.v_mps[0, 0] / solution.n_radps
    return InitialState(R=cm[0:3].copy(), V=cm[3:6].copy(), r=solution.r_m[0, 0].copy(), v=v)


def replay(problem: Problem, solution: Solution, rtol: float = SIM_RTOL) -> Trajectory:
    """Forward-simulate the solution's collocated controls from its initial node, in the problem's model.

    The integration restarts at every mesh break (the reel's breakpoints), where the
    simulator samples the reel and ``u_sk`` from the left at a segment's end.
    """
    return replay_commands(problem.formation_model(), solution, rtol)


def replay_commands(formation: Formation, solution: Solution, rtol: float = SIM_RTOL,
                    **options: Any) -> Trajectory:
    """The solution's reel and station-keeping commands replayed through ``formation``'s forces.

    ``options`` go to :func:`~planner.simulation.simulator.simulate` (``cm_hold``, the tether law).
    """
    reel, usk = replay_inputs(solution)
    usk_fn = None
    if usk is not None:
        lo, hi = float(usk.x[0]), float(usk.x[-1])

        def usk_fn(t: float) -> np.ndarray:
            return np.asarray(usk(min(max(float(t), lo), hi)), float).reshape(3)

    return simulate(formation, initial_node_state(solution), reel, float(solution.breaks_hill[-1]),
                    usk=usk_fn, rtol=rtol, breakpoints=tuple(float(b) for b in solution.breaks_hill[1:-1]),
                    **options)


def node_times(solution: Solution) -> np.ndarray:
    """The ``N d + 1`` distinct node times (Hill units): the initial point and every collocation point."""
    return np.concatenate([solution.t_hill[:1, 0], solution.t_hill[:, 1:].ravel()])


def _node_values(solution: Solution) -> np.ndarray:
    """Collocated states at the distinct nodes, ``(N d + 1, nx)`` internal units."""
    X = solution.X
    return np.concatenate([X[:1, 0], X[:, 1:].reshape(-1, X.shape[2])])


def _replay_states(solution: Solution, traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """The replay's states at ``t`` in the collocation layout (CM as the deviation from the reference)."""
    s = traj.sample(t)
    n = t.size
    length, ldot, _ = traj.reel.profile(t)
    parts = [s.r.transpose(0, 2, 1).reshape(n, -1), s.v.transpose(0, 2, 1).reshape(n, -1), length, ldot]
    if solution.cm_states:
        ref = np.concatenate([solution.R_ref[:1, 0], solution.R_ref[:, 1:].reshape(-1, 6)])
        parts += [s.R - ref[:, 0:3], s.V - ref[:, 3:6]]
    return np.concatenate(parts, axis=1)


@dataclass(frozen=True)
class StateAgreement:
    """Replay versus collocation at the nodes (see the module docstring for the norm)."""

    scaled_error: float
    scaled_error_nodes: np.ndarray
    worst_node_time_hill: float
    position_error_m: float
    velocity_error_mps: float
    length_error_m: float
    rate_error_mps: float
    cm_position_error_m: float
    cm_velocity_error_mps: float


def state_agreement(solution: Solution, traj: Trajectory, units: Units,
                    rtol: float = STATE_RTOL) -> StateAgreement:
    """Scaled and plain node errors of the replay ``traj`` against the collocated states."""
    t = node_times(solution)
    x_col = _node_values(solution)
    x_sim = _replay_states(solution, traj, t)
    diff = x_sim - x_col
    scaled = diff / (rtol * (solution.x_scale[None, :] + np.abs(x_col)))
    per_node = np.linalg.norm(scaled, axis=1) / np.sqrt(scaled.shape[1])
    sl, n = solution._sl, solution.n_radps  # noqa: SLF001

    def block(name: str) -> float:
        return float(np.max(np.abs(diff[:, sl(name)]), initial=0.0))

    cm_r = block("dR") * units.length_m if solution.cm_states else 0.0
    cm_v = block("dV") * units.velocity_mps if solution.cm_states else 0.0
    worst = int(np.argmax(per_node))
    return StateAgreement(float(per_node[worst]), per_node, float(t[worst]), block("r"), block("v") * n,
                          block("l"), block("ldot") * n, cm_r, cm_v)


def fine_grid(breaks_hill: np.ndarray,
              per_interval: int = FINE_PER_INTERVAL) -> tuple[np.ndarray, np.ndarray]:
    """Evaluation times and their labels on a grid ``per_interval`` points per mesh interval.

    Every interval contributes its start (right limit), ``per_interval - 1`` evenly spaced
    interior points and its end one ulp early (the left limit, labelled with the break
    itself), so both sides of every jump of the control polynomials are checked.
    """
    s = np.linspace(0.0, 1.0, per_interval + 1)
    a, b = breaks_hill[:-1, None], breaks_hill[1:, None]
    t = a + (b - a) * s[None, :]
    label = t.copy()
    t[:, -1] = np.nextafter(breaks_hill[1:], -np.inf)
    return t.ravel(), label.ravel()


@dataclass(frozen=True)
class TensionMinimum:
    """Smallest tension on the fine grid: value (N), time (s) and tether (1-based)."""

    tension_N: float
    time_s: float
    tether: int


def _minimum(T_N: np.ndarray, label_hill: np.ndarray, units: Units, largest: bool = False) -> TensionMinimum:
    i, k = np.unravel_index(int(np.argmax(T_N) if largest else np.argmin(T_N)), T_N.shape)
    return TensionMinimum(float(T_N[i, k]), float(units.time_to_s(label_hill[i])), int(k) + 1)


NEAR_SAMPLES = 33
"""Samples across the two grid cells around each local extreme of the grid (:func:`near_extremes`)."""


def extreme_picks(t: np.ndarray, T: np.ndarray, flat_ends_only: bool = False) -> np.ndarray:
    """Times of every local minimum and maximum of each tether's tension on the grid ``t``.

    ``t`` (any order, duplicates allowed) and ``T`` ``(len(t), K)``; in time order, a point is a
    local minimum of tether ``k`` when no neighbour is lower (the first and last points compare
    with their one neighbour), and likewise for maxima. Returns the sorted unique times.

    With ``flat_ends_only``, of a run of equal values (a slack unilateral tether's zero tension)
    only its two ends are picked: a point with both neighbours equal to it shows no extreme on the
    grid, while each end of the run borders the change (a slack event, a re-tautening) that the
    cells around it contain.
    """
    order = np.argsort(t, kind="stable")
    ts, Ts = t[order], T[order]
    prev, after = np.vstack([Ts[:1], Ts[:-1]]), np.vstack([Ts[1:], Ts[-1:]])  # the ends: themselves
    lows = (Ts <= prev) & (Ts <= after)
    highs = (Ts >= prev) & (Ts >= after)
    picked = lows | highs
    if flat_ends_only:
        picked &= ~((Ts == prev) & (Ts == after))
    return np.unique(ts[picked.any(axis=1)])


def near_extremes(traj: Trajectory, breaks_hill: np.ndarray, t: np.ndarray, T: np.ndarray,
                  per_interval: int = FINE_PER_INTERVAL,
                  flat_ends_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Times and tensions ``(M,), (M, K)`` sampled densely around the grid's local extremes.

    The minimum of a smooth tension between grid points can lie below every grid value (by
    about the curvature times the squared spacing / 8); an independent check on another grid
    would then find what this one missed. Around every local minimum and maximum of each
    tether's grid values (:func:`extreme_picks`), the two neighbouring cells (within the same
    mesh interval) are sampled at :data:`NEAR_SAMPLES` points. (Sampling only around the four
    lowest grid values per tether missed a dip to 0.986 of the floor in robustness case 44, a
    plan riding the floor in several intervals: the dip's grid values, 1.0015 of the floor,
    were the sixth lowest; and around the maxima too, since on a grid too coarse for the tension's
    oscillation the cells around a maximum can hold the lowest dip.) ``flat_ends_only`` as in
    :func:`extreme_picks`.
    """
    picks = extreme_picks(t, T, flat_ends_only)
    n = breaks_hill.size - 1
    i = np.clip(np.searchsorted(breaks_hill, picks, side="right") - 1, 0, n - 1)
    a, b = breaks_hill[i], np.nextafter(breaks_hill[i + 1], -np.inf)
    h = (b - a) / per_interval
    lo, hi = np.maximum(a, picks - h), np.minimum(b, picks + h)
    times = (lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, NEAR_SAMPLES)[None, :]).ravel()
    return times, tension_on_grid(traj, times)


def station_keeping_delta_v_mps(solution: Solution, usk: PPoly | None, units: Units,
                                points: int = 10) -> float:
    """``int |u_sk| dt`` of the collocated station-keeping control (m/s), Gauss-Legendre per interval."""
    if usk is None:
        return 0.0
    g, w = legendre.leggauss(points)
    a, b = solution.breaks_hill[:-1, None], solution.breaks_hill[1:, None]
    t = 0.5 * (a + b) + 0.5 * (b - a) * g[None, :]
    mag = np.linalg.norm(usk(t.ravel()).reshape(*t.shape, 3), axis=-1)
    integral_hill = float(np.sum(0.5 * (b - a) * w[None, :] * mag))
    return integral_hill * units.acceleration_mps2 * units.time_s


def reel_limit_ratios(problem: Problem, ldot: np.ndarray, lddot: np.ndarray) -> dict[str, float | None]:
    """Largest ``|ldot| / rate_max`` and ``|lddot| / accel_max`` of the replayed reel on the fine grid.

    Reported, not part of the pass/fail verdict: the transcription bounds the rates and
    accelerations at the collocation points only, so a value above 1 shows by how much the
    polynomials exceed a limit between them (``None`` where the problem sets no limit).
    """
    u, b = problem.units, problem.bounds
    rate = (None if b.rate_max_mps is None
            else float(np.max(np.abs(u.speed_rel_to_mps(ldot)))) / b.rate_max_mps)
    accel = (None if b.accel_max_mps2 is None
             else float(np.max(np.abs(u.accel_rel_to_mps2(lddot)))) / b.accel_max_mps2)
    return {"rate_max_ratio": rate, "accel_max_ratio": accel}


@dataclass(frozen=True, eq=False)
class Verification:
    """Simulator agreement of one solution; ``checks`` maps each check to pass/fail."""

    passed: bool
    checks: dict[str, bool]
    state_rtol: float
    simulator_rtol: float
    agreement: StateAgreement
    tension_floor_N: float
    tension_min: TensionMinimum
    collocation_tension_min: TensionMinimum
    tension_ceiling_N: float | None
    tension_max: TensionMinimum
    fine_grid_points: int
    first_slack_time_s: float | None
    max_drift: float
    delta_v_mps: float
    rhs_calls: int
    reel_limits: dict[str, float | None]
    after_stop: AfterStop | None
    trajectory: Trajectory = field(repr=False)
    timings: dict[str, float] = field(default_factory=dict, repr=False)
    """Seconds per stage of :func:`verify`: ``integration_s`` (the replay), ``tension_grid_s``
    (replayed and collocated tensions on the fine grid), ``extreme_search_s``
    (:func:`near_extremes`) and ``total_s``."""

    def as_dict(self) -> dict[str, object]:
        """Plain figures for ``summary.json`` (SI units, tethers 1-based)."""
        a = self.agreement
        return {
            "passed": self.passed, "checks": dict(self.checks),
            "state_norm": "max over nodes of ||(x_sim - x_col) / (rtol (x_ref + |x_col|))||_2 / sqrt(n), "
                          "x = (r, v, l, ldot[, CM deviation]), x_ref the NLP scales",
            "state_rtol": self.state_rtol, "simulator_rtol": self.simulator_rtol,
            "scaled_state_error": a.scaled_error, "worst_node_time_s": a.worst_node_time_hill / self._n(),
            "max_position_error_m": a.position_error_m, "max_velocity_error_mps": a.velocity_error_mps,
            "max_length_error_m": a.length_error_m, "max_rate_error_mps": a.rate_error_mps,
            "max_cm_position_error_m": a.cm_position_error_m,
            "max_cm_velocity_error_mps": a.cm_velocity_error_mps,
            "tension_floor_N": self.tension_floor_N, "tension_min_N": self.tension_min.tension_N,
            "tension_min_time_s": self.tension_min.time_s, "tension_min_tether": self.tension_min.tether,
            "collocation_tension_min_N": self.collocation_tension_min.tension_N,
            "collocation_tension_min_time_s": self.collocation_tension_min.time_s,
            "collocation_tension_min_tether": self.collocation_tension_min.tether,
            "tension_ceiling_N": self.tension_ceiling_N, "tension_max_N": self.tension_max.tension_N,
            "tension_max_time_s": self.tension_max.time_s, "tension_max_tether": self.tension_max.tether,
            "fine_grid_points": self.fine_grid_points, "first_slack_time_s": self.first_slack_time_s,
            "max_constraint_drift": self.max_drift, "station_keeping_delta_v_mps": self.delta_v_mps,
            "rhs_calls": self.rhs_calls, "reel_limits": dict(self.reel_limits),
            "after_stop": None if self.after_stop is None else self.after_stop.as_dict(),
        }

    def _n(self) -> float:
        return self.trajectory.formation.units.n_radps


def verify(problem: Problem, solution: Solution, *, state_rtol: float = STATE_RTOL,
           sim_rtol: float = SIM_RTOL, per_interval: int = FINE_PER_INTERVAL) -> Verification:
    """Replay ``solution`` through the forward simulator and check it (see the module docstring)."""
    start = time.perf_counter()
    units = problem.units
    watch = Stopwatch()
    with watch("integration_s"):
        traj = replay(problem, solution, rtol=sim_rtol)
    _, usk = replay_inputs(solution)
    agreement = state_agreement(solution, traj, units, state_rtol)
    t_eval, label = fine_grid(solution.breaks_hill, per_interval)
    nodes = node_times(solution)
    t_eval, label = np.concatenate([t_eval, nodes]), np.concatenate([label, nodes])
    with watch("tension_grid_s"):
        T_sim = tension_on_grid(traj, t_eval)
    with watch("extreme_search_s"):
        t_near, T_near = near_extremes(traj, solution.breaks_hill, t_eval, T_sim, per_interval)
    t_eval, label, T_sim = (np.concatenate([t_eval, t_near]), np.concatenate([label, t_near]),
                            np.vstack([T_sim, T_near]))
    with watch("tension_grid_s"):
        T_col = units.force_rel_to_n(solution.tension_at(t_eval))
    sample = traj.sample(t_eval)
    length, ldot, lddot = traj.reel.profile(t_eval)
    drift = derived_quantities(traj.formation, t_eval, sample.R, sample.V, sample.r, sample.v, length).drift
    floor = problem.bounds.tension_min_N
    t_min = _minimum(T_sim, label, units)
    t_max = _minimum(T_sim, label, units, largest=True)
    ceiling = problem.bounds.tension_max_N
    slack = traj.first_slack_time
    checks = {"state_agreement": agreement.scaled_error <= 1.0,
              "tension_floor": t_min.tension_N >= (1.0 - TENSION_MARGIN) * floor,
              "no_slack": slack is None}
    if ceiling is not None:
        checks["tension_ceiling"] = t_max.tension_N <= (1.0 + TENSION_MARGIN) * ceiling
    stopped = None
    if problem.final.taut_after_stop:
        from planner.solving.after_stop import after_stop  # the dense check, for the problems that ask

        stopped = after_stop(problem, reference_orbit(problem.orbit, units), traj, TENSION_MARGIN)
        checks["taut_after_stop"] = stopped.passed
    return Verification(
        passed=all(checks.values()), checks=checks, state_rtol=state_rtol, simulator_rtol=sim_rtol,
        agreement=agreement, tension_floor_N=floor, tension_min=t_min,
        collocation_tension_min=_minimum(T_col, label, units), tension_ceiling_N=ceiling, tension_max=t_max,
        fine_grid_points=int(t_eval.size),
        first_slack_time_s=None if slack is None else float(units.time_to_s(slack)),
        max_drift=float(np.max(drift, initial=0.0)), reel_limits=reel_limit_ratios(problem, ldot, lddot),
        delta_v_mps=station_keeping_delta_v_mps(solution, usk, units),
        rhs_calls=traj.rhs_calls, after_stop=stopped, trajectory=traj,
        timings={**watch.seconds, "total_s": time.perf_counter() - start})


DIP_SAMPLES = 400
"""Points per dipping interval at which :func:`tension_dips` locates the worst tension."""


def tension_dips(problem: Problem, solution: Solution, verification: Verification,
                 per_interval: int = FINE_PER_INTERVAL, samples: int = DIP_SAMPLES) -> list[np.ndarray]:
    """Where the replay's tension leaves ``[floor, ceiling]``: per interval, the unit-time
    positions of each tether's worst excursion (empty where there is none).

    Intervals are flagged on the grid of :func:`verify` (any excursion, no margin), then each
    flagged interval is sampled at ``samples`` interior points and, per tether that leaves its
    bounds there, the position of its lowest (or highest) tension is returned.
    """
    floor, ceiling = problem.bounds.tension_min_N, problem.bounds.tension_max_N
    traj, b = verification.trajectory, solution.breaks_hill

    def excess(T: np.ndarray) -> np.ndarray:
        over = floor - T
        return over if ceiling is None else np.maximum(over, T - ceiling)

    t_eval, _ = fine_grid(b, per_interval)
    on_grid = (excess(tension_on_grid(traj, t_eval)) > 0).any(axis=1)
    flagged = np.asarray(on_grid.reshape(solution.intervals, per_interval + 1).any(axis=1))
    extremes = [(verification.tension_min, verification.tension_min.tension_N < floor)]
    if ceiling is not None:
        extremes.append((verification.tension_max, verification.tension_max.tension_N > ceiling))
    for extreme, out_of_bounds in extremes:  # found between the grid points by near_extremes
        if out_of_bounds:
            t_hill = problem.units.time_to_hill(extreme.time_s)
            flagged[min(int(np.searchsorted(b, t_hill, side="right")) - 1, solution.intervals - 1)] = True
    s = (np.arange(samples) + 0.5) / samples
    out = [np.zeros(0) for _ in range(solution.intervals)]
    for i in np.flatnonzero(flagged):
        e = excess(tension_on_grid(traj, b[i] + (b[i + 1] - b[i]) * s))
        at = e.argmax(axis=0)
        out[i] = np.unique(s[at[e.max(axis=0) > 0]])
    return out


def solution_kkt(problem: Problem, solution: Solution) -> KKTReport:
    """The KKT residuals the solve recorded with the solution, else :func:`kkt_report`."""
    if solution.kkt:
        return KKTReport(**solution.kkt)
    return kkt_report(problem, solution)


def kkt_report(problem: Problem, solution: Solution) -> KKTReport:
    """The independent KKT check of ``solution`` on its own mesh (the transcription is rebuilt).

    The NLP is transcribed again on the solution's mesh (breaks normalised by the final
    time, and its check points, hull bounds, node coordinates and interval starts where it
    records them) and
    :func:`planner.solving.kkt.kkt_check` evaluates its residuals at the saved
    primal point and multipliers; nothing is taken from the solver's own figures.
    """
    reference = reference_orbit(problem.orbit, problem.units)
    initial = initial_state(problem, reference)
    breaks = solution.breaks_hill / solution.breaks_hill[-1]
    tr = Transcription(problem, initial, reference, degree=solution.degree, breaks=breaks,
                       check_points=solution.check_points, extra_checks=solution.extra_checks,
                       hull_checks=solution.hull_checks, reduce=bool(solution.reduced_states),
                       explicit_starts=bool(solution.explicit_starts))
    if tr.nw != solution.x.size or tr.ng != solution.lam_g.size:
        raise ValueError(f"the solution does not belong to problem {problem.name!r} on this mesh")
    return kkt_check(tr.nlp, solution.x, solution.lam_g, solution.lam_x, tr.lbx, tr.ubx, tr.lbg, tr.ubg)
