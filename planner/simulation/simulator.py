"""Forward simulator of the coupled CM and relative motion under prescribed reel profiles.

Integrates the CM (Hill units) and the satellites relative to the CM (metres) with
:func:`scipy.integrate.solve_ivp`, solving the tension system ``A T = b`` of
:func:`planner.physics.formation.tension_system` at every right-hand-side call.

What it shares with the collocation transcription, and what it does not:

- shared: the equations themselves. Both build their right-hand side from
  :mod:`planner.physics.formation` (``tension_system``, ``free_accelerations``,
  ``tether_accelerations``, ``cm_acceleration``) and :mod:`planner.physics.hill`, and both take
  the reference orbit from :mod:`planner.problem.reference` and the units from
  :mod:`planner.physics.constants`. A wrong term there (a flipped Coriolis sign, a wrong
  constant) is in both, so a replay agreeing with a plan does not exclude it;
- independent: the discretisation (adaptive DOP853 against fixed Radau collocation), the state
  (the full CM state integrated here, a deviation from the reference there; the full relative
  state here, reduced coordinates there), the tensions (solved numerically from ``A T = b`` at
  every call, algebraic unknowns there), the reel kinematics (exact antiderivatives of the
  prescribed profile) and the slack detection. The replay therefore catches transcription,
  mesh and solver errors, not model errors.

The model is checked against code that shares nothing with the package in
``tests/simulation/test_simulator.py`` (a right-hand side written from docs/model.md) and
``tests/surfaces/test_profile_replay.py`` (an exported plan re-simulated from its CSV alone,
with the physical constants from their published sources).

The integration is split at the reel's breakpoints so no step crosses a discontinuity of
the prescribed profile; within a segment ``[a, b]`` the reel is sampled from the left at
``b``. Where the length rate jumps (reel start or stop of the constant-rate and exponential
laws, and at ``t = 0`` if the initial velocities do not match the reel rates) the tethers
deliver an impulse that gives them the new rate; a negative impulse means the tether would
have to push, which counts as going slack.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from planner.errors import InputError, SolveError
from planner.physics import formation as fm
from planner.physics.derived import derived_quantities
from planner.problem.initial import InitialState
from planner.problem.reels import ReelProfile
from planner.simulation.dense import DenseState, pack_state, unpack_states
from planner.simulation.rhs import CmBurns, CmFeedback, Evaluator, UskFn, WFn, mapped_tensions
from planner.simulation.trajectory import (
    FINE_PER_STEP,
    CmBurn,
    EventFn,
    ReelImpulse,
    TetherModel,
    Trajectory,
    apply_burn,
    burn_schedule,
    default_atol,
    inputs_on,
    reel_jumps,
    segments,
    w_fn_flat,
)


@dataclass
class _Run:
    """Mutable bookkeeping of one simulation."""

    ev: Evaluator
    slack: list[float] = field(default_factory=list)
    impulses: list[ReelImpulse] = field(default_factory=list)
    burns: list[CmBurn] = field(default_factory=list)
    user_events: list[list[np.ndarray]] = field(default_factory=list)
    stopped: bool = False


def _slack_events(run: _Run, b: float) -> list[EventFn]:
    """One event per tether, its tension; the tensions are solved once per ``(t, y)`` for all."""
    left = np.nextafter(b, -np.inf)
    cache: dict[str, Any] = {}

    def tensions(t: float, y: np.ndarray) -> np.ndarray:
        key = (t, y.tobytes())
        if cache.get("key") != key:
            cache["key"], cache["T"] = key, run.ev.tensions(t, y, t if t < b else left)
        return np.asarray(cache["T"])

    def make(k: int) -> EventFn:
        def event(t: float, y: np.ndarray) -> float:
            return float(tensions(t, y)[k])

        event.direction = -1.0  # type: ignore[attr-defined]
        return event

    return [make(k) for k in range(run.ev.K)]


def _jump(run: _Run, t: float, y: np.ndarray, force: bool) -> np.ndarray:
    """Apply the tether impulse at a rate jump (or at ``t = 0`` when the rates mismatch)."""
    J, y_new = run.ev.impulse(t, y, t)
    scale = np.max(np.abs(y[6 + 3 * run.ev.S:])) + 1e-300
    if not force and np.max(np.abs(y_new - y)) <= 1e-9 * scale:
        return y
    run.impulses.append(ReelImpulse(t, run.ev.formation.units.n_radps * J))
    if np.any(J < 0.0):
        run.slack.append(t)
    return y_new


def _integrate(run: _Run, seg: tuple[float, float], y0: np.ndarray, opts: dict[str, object],
               events: Sequence[EventFn]) -> Any:
    a, b = seg
    left = np.nextafter(b, -np.inf)
    slack_events = _slack_events(run, b)
    # The tensions at the start, as the events will see them (solved once, and reused by them).
    y0 = np.asarray(y0, float)
    if any(e(a, y0) < 0.0 for e in slack_events):
        run.slack.append(a)
    sol = solve_ivp(lambda t, y: run.ev.rhs(t, y, t if t < b else left), (a, b), y0,
                    events=[*slack_events, *events], dense_output=True, **opts)
    if sol.status < 0:
        raise SolveError(f"simulation failed at t = {sol.t[-1]:.6g} (Hill time): {sol.message}")
    K = run.ev.K
    roots = [te for te in sol.t_events[:K] if te.size]
    if roots:
        run.slack.append(float(min(te[0] for te in roots)))
    run.user_events.append(list(sol.t_events[K:]))
    run.stopped = sol.status == 1
    return sol


def _output(run: _Run, dense: DenseState, sols: list[Any], jumps: list[bool],
            t_eval: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Output times, states and the times at which to sample the reel (left limit at segment ends)."""
    if t_eval is not None:
        t = np.asarray(t_eval, float)
        end = dense.ends[-1]
        if np.any(t < 0.0) or np.any(t > end):
            raise ValueError(f"t_eval must lie within the simulated span [0, {end:.6g}]")
        return t, dense.y(t), np.where(t >= end, np.nextafter(end, -np.inf), t)
    ts, ys, trs = [], [], []
    for i, sol in enumerate(sols):
        t_i, y_i = sol.t, sol.y.T
        tr = t_i.copy()
        tr[-1] = np.nextafter(t_i[-1], -np.inf)
        skip = 0 if (i == 0 or jumps[i] or reel_jumps(run.ev.reel, float(t_i[0]))) else 1
        ts.append(t_i[skip:])
        ys.append(y_i[skip:])
        trs.append(tr[skip:])
    return np.concatenate(ts), np.vstack(ys), np.concatenate(trs)


def simulate(formation: fm.Formation, state0: InitialState, reel: ReelProfile, duration_hill: float, *,
             usk: UskFn | None = None, w: WFn | None = None, rtol: float = 1e-10,
             atol: float | np.ndarray | None = None, method: str = "DOP853", t_eval: np.ndarray | None = None,
             max_step: float | None = None, events: Sequence[EventFn] = (), n_ref0: np.ndarray | None = None,
             max_condition: float = 1e10, breakpoints: Sequence[float] = (), tethers: TetherModel = "rigid",
             restitution: float = 0.0, cm_hold: CmFeedback | None = None,
             cm_burns: CmBurns | None = None, max_switches: int = 10000) -> Trajectory:
    """Integrate the formation from ``state0`` for ``duration_hill`` under the reel profile ``reel``.

    Parameters
    ----------
    formation
        Masses, tether graph and units.
    state0
        Initial CM and relative state (:class:`~planner.problem.initial.InitialState`).
    reel
        Any :class:`~planner.problem.reels.ReelProfile`.
    duration_hill
        Simulated span in Hill time.
    usk, w
        Optional station-keeping acceleration ``t -> (3,)`` (Hill units) and differential
        thrust ``t -> (3, S)`` (m per Hill time^2, with ``sum m_i w_i = 0``).
    rtol, atol
        Integrator tolerances; the default ``atol`` is ``rtol`` times the scale of each
        component (see :func:`~planner.simulation.trajectory.default_atol`).
    method, max_step
        :func:`solve_ivp` method and maximum step (Hill time).
    t_eval
        Output times; by default the integrator's own steps (two rows at a rate jump).
    events
        Extra :func:`solve_ivp` event functions of ``(t, y)``; a terminal one ends the run.
        ``y = (R, V, r_1, ..., r_S, v_1, ..., v_S)`` (:func:`~planner.simulation.dense.
        unpack_states` splits it); their roots are in ``Trajectory.event_times``.
    n_ref0
        Reference axis for the libration angle; defaults to the initial normal.
    max_condition
        Largest condition number of ``A`` accepted before
        :class:`~planner.physics.formation.DegenerateFormationError` is raised.
    breakpoints
        Extra Hill times where the integration stops and restarts (discontinuities of
        ``usk`` or ``w``); the reel's own breakpoints are always used. In every segment
        ``[a, b]`` the reel, ``usk`` and ``w`` are sampled one ulp before ``b`` at ``b``.
    tethers
        ``"rigid"`` (default): bilateral tethers, ``A T = b`` solved whatever the sign of
        ``T`` (a negative tension is reported as slack but still acts). ``"unilateral"``: a
        tether whose tension would turn negative goes slack and exerts nothing until its
        distance reaches its length again, where it re-tautens through an impact
        (:mod:`planner.simulation.unilateral`, ``docs/model.md``, "Unilateral tethers"); the result's
        ``unilateral`` field records the slack intervals and impulses.
    restitution
        Coefficient of restitution ``e`` in ``[0, 1]`` of a re-tautening impact (unilateral
        tethers only; 0 inelastic, 1 elastic).
    max_switches
        Unilateral tethers only: the most slack/taut changes and impulses before the run is
        refused as chattering (:class:`~planner.errors.SolveError`).
    cm_hold
        Optional feedback that holds the CM on a given path (:class:`~planner.simulation.rhs.CmHold`,
        :class:`~planner.simulation.closed_loop.HillTracker`),
        added to ``usk``; ``Trajectory.usk`` records ``usk`` alone, :meth:`CmHold.feedback` the rest.
    cm_burns
        Optional impulsive station keeping (:class:`~planner.simulation.impulsive.ImpulsiveTracker`):
        at each of its burn times in ``[0, duration_hill)`` the integration stops and restarts (the
        times are breakpoints) and the CM velocity jumps by its burn; ``Trajectory.burns`` records them.

    Returns
    -------
    Trajectory
        With unilateral tethers, ``trajectory.unilateral`` holds per tether ``k`` its
        ``slack_intervals[k]`` (Hill-time ``(start, end)`` pairs) and ``first_slack_times[k]``
        (``None`` if never slack), and ``impulses``, every non-zero tether impulse as
        ``TetherImpulse(t, tether, impulse_Ns, retaut)``; ``T_N`` and :func:`tension_on_grid`
        give zero for a slack tether.

    Raises
    ------
    InputError
        An unknown ``tethers`` model, ``restitution`` outside ``[0, 1]``, or (unilateral) a
        tether that starts longer than its reel length.
    SolveError
        The integration fails, or (unilateral) the tethers switch without end (more than
        10,000 changes and impulses).
    """
    if tethers == "unilateral":
        from planner.simulation.unilateral import simulate_unilateral

        return simulate_unilateral(formation, state0, reel, duration_hill, restitution=restitution, usk=usk,
                                   w=w, rtol=rtol, atol=atol, method=method, t_eval=t_eval, max_step=max_step,
                                   events=events, n_ref0=n_ref0, max_condition=max_condition,
                                   breakpoints=breakpoints, cm_hold=cm_hold, cm_burns=cm_burns,
                                   max_switches=max_switches)
    if tethers != "rigid":
        raise InputError(f"tethers must be \"rigid\" or \"unilateral\", got {tethers!r}")
    if not (np.isfinite(duration_hill) and duration_hill > 0.0):
        raise ValueError(f"the simulated duration must be positive, got {duration_hill!r}")
    run = _Run(Evaluator(formation, reel, usk, w, max_condition, cm_hold))
    y = pack_state(state0.R, state0.V, state0.r, state0.v)
    opts: dict[str, object] = {"method": method, "rtol": rtol,
                               "atol": default_atol(state0, rtol) if atol is None else atol,
                               "max_step": np.inf if max_step is None else max_step}
    burn_at = burn_schedule(cm_burns, duration_hill)
    y = apply_burn(cm_burns, burn_at, 0.0, y, run.burns)
    y = _jump(run, 0.0, y, force=False)
    jumps_at = set(reel.rate_jumps)
    sols, jumps, starts, ends = [], [], [], []
    for i, seg in enumerate(segments(reel, duration_hill, (*breakpoints, *burn_at))):
        jumped = i > 0 and seg[0] in jumps_at
        burned = i > 0 and seg[0] in burn_at
        if burned:
            y = apply_burn(cm_burns, burn_at, seg[0], y, run.burns)
        if jumped:
            y = _jump(run, seg[0], y, force=True)
        sol = _integrate(run, seg, y, opts, events)
        sols.append(sol)
        jumps.append(jumped or (burned and bool(np.any(run.burns[-1].dv))))
        starts.append(seg[0])
        ends.append(float(sol.t[-1]))
        y = sol.y[:, -1]
        if run.stopped:
            break
    dense = DenseState(np.array(starts), np.array(ends), tuple(s.sol for s in sols), formation.n_satellites)
    t, ys, t_reel = _output(run, dense, sols, jumps, t_eval)
    return _assemble(run, dense, t, ys, t_reel, n_ref0)


def _least_tension(run: _Run, dense: DenseState, t: np.ndarray, T_N: np.ndarray) -> tuple[float, int, float]:
    """``(time, tether, tension in N)`` of the least tension over the output rows and
    :data:`FINE_PER_STEP` points inside every integrator step (dense output)."""
    fine = [np.linspace(a, b, FINE_PER_STEP + 1)[1:-1] for sol in dense.solutions
            for a, b in zip(sol.ts[:-1], sol.ts[1:], strict=True)]
    i, k = np.unravel_index(int(np.argmin(T_N)), T_N.shape)
    best = (float(t[i]), int(k), float(T_N[i, k]))
    if fine:
        tf = np.concatenate(fine)
        ev = run.ev
        y = dense.y(tf)
        length, ldot, lddot = ev.reel.profile(tf)
        usk = inputs_on(ev.usk, tf, 3)
        w = inputs_on(w_fn_flat(ev.w, ev.S), tf, 3 * ev.S)
        Tf = ev.formation.units.force_rel_to_n(
            mapped_tensions(ev.formation, y, length, ldot, lddot, usk, w, tf))
        j, kf = np.unravel_index(int(np.argmin(Tf)), Tf.shape)
        if Tf[j, kf] < best[2]:
            best = (float(tf[j]), int(kf), float(Tf[j, kf]))
    return best


def _assemble(run: _Run, dense: DenseState, t: np.ndarray, ys: np.ndarray, t_reel: np.ndarray,
              n_ref0: np.ndarray | None) -> Trajectory:
    ev = run.ev
    formation, S = ev.formation, ev.S
    length, ldot, lddot = ev.reel.profile(t_reel)
    usk = inputs_on(ev.usk, t_reel, 3)
    w = inputs_on(w_fn_flat(ev.w, S), t_reel, 3 * S)
    T_N = formation.units.force_rel_to_n(mapped_tensions(formation, ys, length, ldot, lddot, usk, w, t))
    R, V, r, v = unpack_states(ys, S)
    t_min, k_min, T_min = _least_tension(run, dense, t, T_N)
    user_events = tuple(np.concatenate(col) if col else np.array([])
                        for col in zip(*run.user_events, strict=True)) if run.user_events else ()
    return Trajectory(
        formation=formation, t=t, R=R, V=V, r=r, v=v, l=length, ldot=ldot, lddot=lddot, T_N=T_N, usk=usk,
        derived=derived_quantities(formation, t, R, V, r, v, length, n_ref0),
        first_slack_time=min(run.slack) if run.slack else None,
        min_tension_N=T_min, min_tension_time=t_min, min_tension_tether=k_min,
        impulses=tuple(run.impulses), event_times=user_events, rhs_calls=ev.calls,
        reel=ev.reel, usk_fn=ev.usk, w_fn=ev.w, dense=dense, burns=tuple(run.burns))


def tension_on_grid(trajectory: Trajectory, t_grid: np.ndarray,
                    states: np.ndarray | None = None) -> np.ndarray:
    """Tensions (N) ``(N, K)`` at arbitrary times from the dense state (the fine-grid tension check).

    At the final time the reel is sampled from the left, as in the integration. With unilateral
    tethers each time's taut subsystem is solved and a slack tether's tension is zero. ``states``
    ``(N, 6 + 6 S)`` is the dense state at ``t_grid`` where the caller has it already
    (``trajectory.dense.y(t_grid)``).
    """
    if trajectory.unilateral is not None:
        from planner.simulation.unilateral import unilateral_tension_on_grid

        return unilateral_tension_on_grid(trajectory, t_grid, states)
    t = np.asarray(t_grid, float)
    end = trajectory.dense.ends[-1]
    t_reel = np.where(t >= end, np.nextafter(end, -np.inf), t)
    ys = trajectory.dense.y(t) if states is None else states
    length, ldot, lddot = trajectory.reel.profile(t_reel)
    S = trajectory.formation.n_satellites
    usk = inputs_on(trajectory.usk_fn, t_reel, 3)
    w = inputs_on(w_fn_flat(trajectory.w_fn, S), t_reel, 3 * S)
    T = mapped_tensions(trajectory.formation, ys, length, ldot, lddot, usk, w, t)
    return trajectory.formation.units.force_rel_to_n(T)
