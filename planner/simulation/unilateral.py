"""Unilateral tethers in the forward simulator: slack, free flight and re-tautening impacts.

A unilateral tether pulls but never pushes. While taut it holds its (reeled) length and its
tension comes from the subsystem of ``A T = b`` (:func:`planner.physics.formation.tension_system`)
of the taut tethers; while slack it exerts nothing and its ends fly free. The integration runs in
pieces of constant taut set, each ended by a terminal event that
:func:`planner.simulation.stepping.integrate_to_event` samples inside every step, so no step
crosses a change of state:

- a taut tether's tension falls through zero (``T_k + tau = 0``, direction -1): it goes slack;
- a slack tether's distance reaches its length (``|d_k| - (1 + band) l_k = 0``, direction +1):
  it re-tautens through an impact along the tethers with restitution ``e`` (Newton's law,
  ``u^+ = -e u^-`` for the separation rate ``u = d|d|/dt - l'``), the impulses solved jointly
  for every tether at its length.

At every event, every reel breakpoint and ``t = 0`` the new state follows from the velocity-
and acceleration-level complementarity problems of :mod:`planner.simulation.contact`, and the
taut tethers are put back exactly at their lengths by a mass-weighted shift along them (it keeps
the CM and the velocities). ``band = 10 rtol``: ``tau`` is ``band`` times the initial tension
scale, and the gap band ``band l`` keeps integration noise from registering as contact (a slack
tether's gap starts ``band l`` below its event). Impacts and recoils slower than the resting speed
``10 sqrt(band)`` times the speed scale (about seven times the least speed at which a tether that has
to cross the gap band can arrive) are inelastic and held, which ends a sequence of ever smaller
impacts in finite time. ``docs/model.md``, section "Unilateral tethers".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError, SolveError
from planner.physics import formation as fm
from planner.physics.derived import derived_quantities
from planner.problem.initial import InitialState
from planner.problem.reels import ReelProfile
from planner.simulation import contact
from planner.simulation.dense import DenseState, pack_state, unpack_states
from planner.simulation.rhs import CmBurns, CmFeedback, Evaluator, UskFn, WFn, mapped_systems
from planner.simulation.stepping import BatchEvents, integrate_to_event
from planner.simulation.trajectory import (
    FINE_PER_STEP,
    CmBurn,
    EventFn,
    ReelImpulse,
    Trajectory,
    apply_burn,
    burn_schedule,
    default_atol,
    inputs_on,
    reel_jumps,
    segments,
    w_fn_flat,
)
from planner.simulation.unilateral_record import TetherImpulse, UnilateralRecord

BAND = 10.0
"""Event bands in units of ``rtol``: of the length (gap), the initial tension scale and the speed scale."""

DRIFT = 1000.0
"""Rate errors of a taut tether below this many rate tolerances are integration drift, corrected."""

RESTING = 10.0
"""The resting speed is this times ``sqrt(band)`` times the speed scale (see :class:`_Run`)."""


@dataclass(frozen=True)
class _Piece:
    start: float
    reel_end: float
    taut: np.ndarray
    sol: Any


def _left(b: float) -> float:
    return float(np.nextafter(b, -np.inf))


class _Run:
    """State and bookkeeping of one unilateral simulation."""

    def __init__(self, ev: Evaluator, restitution: float, rtol: float, speed: float) -> None:
        self.ev, self.e = ev, restitution
        self.band = BAND * rtol
        self.tol_u = self.band * speed
        # A tether that must climb the gap band delta before it re-tautens hits at least at about
        # sqrt(2 a delta) ~ sqrt(2 band) times the speed scale; slower impacts and recoils are resting.
        self.v_rest = RESTING * np.sqrt(self.band) * speed
        self.v_drift = DRIFT * self.tol_u
        self.tol_T = 0.0
        self.taut = np.ones(ev.K, dtype=bool)
        self.impulses: list[TetherImpulse] = []
        self.reel_impulses: list[ReelImpulse] = []
        self.open: list[float | None] = [None] * ev.K
        self.intervals: list[list[tuple[float, float]]] = [[] for _ in range(ev.K)]
        self.first: list[float | None] = [None] * ev.K
        self.user_events: list[list[np.ndarray]] = []
        self.burns: list[CmBurn] = []

    def solve(self, t: float) -> Any:
        return lambda A, rhs: self.ev.solve(A, rhs, t)

    def tensions(self, t: float, y: np.ndarray, t_reel: float, taut: np.ndarray | None) -> np.ndarray:
        """Tensions (kg m n^2) of the taut subsystem, zero for the slack tethers (evaluates ``y``).

        ``taut`` holds the indices of the taut tethers, ``None`` when all are taut."""
        ev = self.ev
        ev.evaluate(t, y, t_reel)
        A, b, _ = ev.matrices()
        if taut is None:
            return ev.solve(A, b, t)
        T = np.zeros(ev.K)
        if taut.size:
            T[taut] = ev.solve(A[taut[:, None], taut], b[taut], t)
        return T

    def rhs(self, t: float, y: np.ndarray, t_reel: float, taut: np.ndarray | None) -> np.ndarray:
        """``y'`` with the tensions of the taut tethers (:meth:`tensions`)."""
        T = self.tensions(t, y, t_reel, taut)
        ydot = self.ev.out[0:self.ev.n_state].copy()
        ydot[6 + 3 * self.ev.S:] += self.ev.matrices()[2] @ T
        return ydot

    def events(self, taut: np.ndarray, reel_end: float) -> list[EventFn]:
        """Terminal events of one piece: taut tensions through ``-tau``, slack gaps to ``(1 + band) l``."""
        cache: dict[str, Any] = {}
        left = _left(reel_end)
        idx = _taut_indices(taut)

        def values(t: float, y: np.ndarray) -> np.ndarray:
            key = (t, y.tobytes())
            if cache.get("key") != key:
                tr = t if t < reel_end else left
                T = self.tensions(t, y, tr, idx)
                length = self.ev.profile(tr)[0]
                gap = self.ev.lengths_and_rates()[0] - (1.0 + self.band) * length
                cache["key"], cache["g"] = key, np.where(taut, T + self.tol_T, gap)
            return np.asarray(cache["g"])

        def make(k: int) -> EventFn:
            def event(t: float, y: np.ndarray) -> float:
                return float(values(t, y)[k])

            event.terminal = True  # type: ignore[attr-defined]
            event.direction = -1.0 if taut[k] else 1.0  # type: ignore[attr-defined]
            return event

        return [make(k) for k in range(self.ev.K)]

    def event_batch(self, taut: np.ndarray, reel_end: float) -> BatchEvents:
        """:meth:`events` at many points at once (:data:`~planner.simulation.stepping.BatchEvents`):
        one mapped evaluation of the tension systems, each taut subsystem solved as in :meth:`tensions`."""
        left = _left(reel_end)
        idx = np.flatnonzero(taut)

        def values(ts: np.ndarray, ys: np.ndarray) -> np.ndarray:
            tr = np.where(ts < reel_end, ts, left)
            A, b, dist, length = self.ev.systems_on(ts, ys, tr)
            T = np.zeros((ts.size, self.ev.K))
            if idx.size:
                for j in range(ts.size):
                    T[j, idx] = self.ev.solve(A[j][idx[:, None], idx], b[j, idx], float(ts[j]))
            return np.where(taut, T + self.tol_T, dist - (1.0 + self.band) * length).T

        return values

    def settle(self, t: float, y: np.ndarray, t_reel: float, preferred: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Apply any impact at ``(t, y)`` and choose the taut set; returns ``(y, J)``."""
        ev = self.ev
        y = self._correct_drift(t, y, t_reel)
        A, b, B = ev.matrices()
        dist, rates = ev.lengths_and_rates()
        length, ldot, _ = ev.profile(t_reel)
        gap, u = dist - length, rates - ldot
        at = self.taut | (gap >= -0.5 * self.band * length)
        J = np.zeros(ev.K)
        hitting = at & (u > self.tol_u)
        if hitting.any():
            e = np.where(~self.taut & (u > self.v_rest), self.e, 0.0)
            J = contact.impact_impulses(A, dist, u, e, at & (u > -self.tol_u), preferred | hitting,
                                        self.tol_u, self.v_rest, self.solve(t))
            y = y.copy()
            y[6 + 3 * ev.S:] += B @ J
            ev.evaluate(t, y, t_reel)
            A, b, B = ev.matrices()
            u = ev.lengths_and_rates()[1] - ldot
        scale_A = float(np.max(np.abs(np.diag(A))))
        taut, _ = contact.taut_set(A, b, at & (u >= -self.tol_u), preferred, 0.5 * self.tol_T,
                                   self.tol_T * scale_A, self.solve(t))
        if taut.any():
            # Put every taut tether exactly at its length (a mass-weighted shift along the tethers, like
            # an impulse; it keeps the CM), so a slack tether's gap event starts a band below zero.
            shift = np.zeros(ev.K)
            shift[taut] = self.ev.solve(A[np.ix_(taut, taut)], -dist[taut] * gap[taut], t)
            y = y.copy()
            y[6:6 + 3 * ev.S] += B @ shift
        for k in np.flatnonzero(J != 0.0):
            self.impulses.append(TetherImpulse(t, int(k), float(ev.formation.units.n_radps * J[k]),
                                               not bool(self.taut[k])))
        self.switch(t, taut)
        return y, J

    def _correct_drift(self, t: float, y: np.ndarray, t_reel: float) -> np.ndarray:
        """Give every taut tether whose rate has drifted by less than ``v_drift`` its reel rate
        (the integration holds the constraint at acceleration level only; at rtol 1e-10 its rate
        drifts by about 1e-9 of the speed scale over a long segment). Leaves ``y`` evaluated."""
        ev = self.ev
        ev.evaluate(t, y, t_reel)
        A, _, B = ev.matrices()
        dist, rates = ev.lengths_and_rates()
        u = rates - ev.profile(t_reel)[1]
        fix = self.taut & (np.abs(u) < self.v_drift) & (u != 0.0)
        if not fix.any():
            return y
        x = np.zeros(ev.K)
        x[fix] = ev.solve(A[np.ix_(fix, fix)], -dist[fix] * u[fix], t)
        y = y.copy()
        y[6 + 3 * ev.S:] += B @ x
        ev.evaluate(t, y, t_reel)
        return y

    def switch(self, t: float, taut: np.ndarray) -> None:
        for k in range(self.ev.K):
            if self.taut[k] and not taut[k]:
                self.open[k] = t
                self.first[k] = t if self.first[k] is None else self.first[k]
            elif taut[k] and not self.taut[k]:
                start = self.open[k]
                self.intervals[k].append((t if start is None else start, t))
                self.open[k] = None
        self.taut = taut

    def close(self, t_end: float) -> None:
        for k, start in enumerate(self.open):
            if start is not None:
                self.intervals[k].append((start, t_end))


def _tension_scale(ev: Evaluator, y: np.ndarray) -> float:
    """``max_k |b_k / A_kk|`` at the initial state: the size of a tether force (kg m n^2)."""
    ev.evaluate(0.0, y, 0.0)
    A, b, _ = ev.matrices()
    scale = float(np.max(np.abs(b) / np.maximum(np.abs(np.diag(A)), 1e-300)))
    return scale if scale > 0.0 else 1.0


def _taut_indices(taut: np.ndarray) -> np.ndarray | None:
    """The indices of the taut tethers, ``None`` when all are (the form :meth:`_Run.tensions` takes)."""
    return None if taut.all() else np.flatnonzero(taut)


def _piece_rhs(run: _Run, taut: np.ndarray, reel_end: float) -> Any:
    left = _left(reel_end)
    idx = _taut_indices(taut)
    return lambda t, x: run.rhs(t, x, t if t < reel_end else left, idx)


def _start(run: _Run, y: np.ndarray) -> None:
    """The tethers shorter than their length at ``t = 0`` start slack; none may start stretched
    (beyond its length by more than 1e-6 of it)."""
    run.ev.evaluate(0.0, y, 0.0)
    dist = run.ev.lengths_and_rates()[0]
    length = run.ev.reel.profile(0.0)[0]
    for k in np.flatnonzero(dist > length * (1.0 + 1e-6)):
        raise InputError(f"tether {k} (0-based) starts at {dist[k]:.6g} m, beyond its length "
                         f"{length[k]:.6g} m: an inextensible tether cannot be stretched")
    run.switch(0.0, dist - length >= -0.5 * run.band * length)


def _with_user_events(batch: BatchEvents, user: Sequence[EventFn]) -> BatchEvents:
    """The tethers' batched events followed by the user's, evaluated one point at a time."""
    def values(ts: np.ndarray, ys: np.ndarray) -> np.ndarray:
        rows = [[float(e(float(t), ys[:, j])) for j, t in enumerate(ts)] for e in user]
        return np.vstack([batch(ts, ys), np.array(rows)])

    return values


def _integrate_segment(run: _Run, seg: tuple[float, float], y: np.ndarray, opts: dict[str, Any],
                       user: Sequence[EventFn], pieces: list[_Piece], max_switches: int
                       ) -> tuple[np.ndarray, bool]:
    """Integrate one reel segment piece by piece: the end state and whether a user event stopped it."""
    t0, b = seg
    K = run.ev.K
    stalls = 0
    while t0 < b:
        taut = run.taut.copy()
        left = _left(b)
        try:
            batch = run.event_batch(taut, b)
            if user:
                batch = _with_user_events(batch, user)
            sol = integrate_to_event(_piece_rhs(run, taut, b), t0, b, y, [*run.events(taut, b), *user],
                                     FINE_PER_STEP, batch=batch, **opts)
        except RuntimeError as exc:
            raise SolveError(f"simulation failed after t = {t0:.6g} (Hill time): {exc}") from exc
        t_e, y = float(sol.t[-1]), sol.y[:, -1]
        if sol.sol is not None:
            pieces.append(_Piece(t0, b, taut, sol))
            stalls = 0
        else:
            stalls += 1
        run.user_events.append(list(sol.t_events[K:]))
        if sol.status == 0:
            return y, False
        if any(te.size and te[-1] == t_e and getattr(fn, "terminal", False)
               for te, fn in zip(sol.t_events[K:], user, strict=True)):
            return y, True
        triggered = np.array([te.size > 0 for te in sol.t_events[:K]])
        if stalls > 2 * K + 2 or len(run.impulses) + sum(map(len, run.intervals)) > max_switches:
            raise SolveError(f"unilateral tethers switch without end at t = {t_e:.6g} (Hill time): "
                             "lower the restitution or the tolerance, or shorten the run")
        y, _ = run.settle(t_e, y, t_e if t_e < b else left, np.where(triggered, ~taut, taut))
        t0 = t_e
    return y, False


def simulate_unilateral(formation: fm.Formation, state0: InitialState, reel: ReelProfile,
                        duration_hill: float, *,
                        restitution: float = 0.0, usk: UskFn | None = None, w: WFn | None = None,
                        rtol: float = 1e-10, atol: float | np.ndarray | None = None, method: str = "DOP853",
                        t_eval: np.ndarray | None = None, max_step: float | None = None,
                        events: Sequence[EventFn] = (), n_ref0: np.ndarray | None = None,
                        max_condition: float = 1e10, breakpoints: Sequence[float] = (),
                        cm_hold: CmFeedback | None = None, cm_burns: CmBurns | None = None,
                        max_switches: int = 10000) -> Trajectory:
    """:func:`~planner.simulation.simulator.simulate` with unilateral tethers (called through its
    ``tethers="unilateral"``); the extra arguments are ``restitution`` (``e`` in ``[0, 1]``) and
    ``max_switches``, the most slack/taut changes and impulses before the run is refused as
    chattering. The result's ``unilateral`` field holds the :class:`UnilateralRecord`."""
    if not (np.isfinite(restitution) and 0.0 <= restitution <= 1.0):
        raise InputError(f"the coefficient of restitution must lie in [0, 1], got {restitution!r}")
    if not (np.isfinite(duration_hill) and duration_hill > 0.0):
        raise ValueError(f"the simulated duration must be positive, got {duration_hill!r}")
    ev = Evaluator(formation, reel, usk, w, max_condition, cm_hold)
    scale_atol = default_atol(state0, 1.0)
    run = _Run(ev, float(restitution), rtol, float(scale_atol[-1]))
    y = pack_state(state0.R, state0.V, state0.r, state0.v)
    run.tol_T = run.band * _tension_scale(ev, y)
    _start(run, y)
    opts: dict[str, Any] = {"method": method, "rtol": rtol,
                               "atol": rtol * scale_atol if atol is None else atol,
                               "max_step": np.inf if max_step is None else max_step}
    jumps_at = set(reel.rate_jumps)
    pieces: list[_Piece] = []
    burn_at = burn_schedule(cm_burns, duration_hill)
    for i, seg in enumerate(segments(reel, duration_hill, (*breakpoints, *burn_at))):
        y = apply_burn(cm_burns, burn_at, seg[0], y, run.burns)
        y, J = run.settle(seg[0], y, seg[0], run.taut.copy())
        if (i == 0 or seg[0] in jumps_at) and np.any(J != 0.0):
            run.reel_impulses.append(ReelImpulse(seg[0], formation.units.n_radps * J))
        y, stopped = _integrate_segment(run, seg, y, opts, events, pieces, max_switches)
        if stopped:
            break
    if not pieces:
        raise SolveError("the unilateral simulation made no progress from t = 0")
    run.close(float(pieces[-1].sol.t[-1]))
    return _assemble(run, pieces, t_eval, n_ref0, max_condition)


def _rows(run: _Run, pieces: list[_Piece], dense: DenseState, t_eval: np.ndarray | None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Output times, states, reel sample times and piece indices (two rows where anything jumps)."""
    if t_eval is not None:
        t = np.asarray(t_eval, float)
        end = dense.ends[-1]
        if np.any(t < 0.0) or np.any(t > end):
            raise ValueError(f"t_eval must lie within the simulated span [0, {end:.6g}]")
        idx = np.clip(np.searchsorted(dense.starts, t, side="right") - 1, 0, len(pieces) - 1)
        ends = np.array([p.reel_end for p in pieces])[idx]
        return t, dense.y(t), np.where(t >= ends, np.nextafter(ends, -np.inf), t), idx
    ts, ys, trs, ids = [], [], [], []
    for i, p in enumerate(pieces):
        t_i, y_i = p.sol.t, p.sol.y.T
        skip = 0
        if i > 0:
            q = pieces[i - 1]
            same = (q.sol.t[-1] == t_i[0] and np.array_equal(q.sol.y[:, -1], y_i[0])
                    and np.array_equal(q.taut, p.taut) and not reel_jumps(run.ev.reel, float(t_i[0])))
            skip = 1 if same else 0
        ts.append(t_i[skip:])
        ys.append(y_i[skip:])
        trs.append(np.where(t_i[skip:] >= p.reel_end, _left(p.reel_end), t_i[skip:]))
        ids.append(np.full(t_i.size - skip, i))
    return np.concatenate(ts), np.vstack(ys), np.concatenate(trs), np.concatenate(ids)


def _tensions_at(run: _Run, t: np.ndarray, ys: np.ndarray, t_reel: np.ndarray,
                 taut: np.ndarray) -> np.ndarray:
    """Tensions (N) ``(N, K)`` of the taut subsystems at the given rows, zero for a slack tether.

    The systems of all rows come from one mapped call and each taut set's subsystems are solved
    together (the tensions do not depend on the thrust inputs, so none are passed). A subsystem
    whose 1-norm condition number exceeds ``max_condition`` is refused as by :meth:`Evaluator.solve`.
    """
    ev = run.ev
    t, taut = np.asarray(t, float), np.asarray(taut, bool).reshape(t.size, ev.K)
    T = np.zeros((t.size, ev.K))
    if t.size:
        length, ldot, lddot = ev.reel.profile(np.asarray(t_reel, float))
        w = inputs_on(w_fn_flat(ev.w, ev.S), np.asarray(t_reel, float), 3 * ev.S)
        A, b = mapped_systems(ev.formation, ys, np.reshape(length, (t.size, ev.K)),
                              np.reshape(ldot, (t.size, ev.K)), np.reshape(lddot, (t.size, ev.K)),
                              np.zeros((t.size, 3)), w, t)
        for mask in np.unique(taut, axis=0):
            idx = np.flatnonzero(mask)
            rows = np.flatnonzero(np.all(taut == mask, axis=1))
            if idx.size:
                sub_A, sub_b = A[np.ix_(rows, idx, idx)], b[np.ix_(rows, idx)]
                T[np.ix_(rows, idx)] = _solve_rows(ev, sub_A, sub_b, t[rows])
    return np.asarray(ev.formation.units.force_rel_to_n(T))


def _solve_rows(ev: Evaluator, A: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``A x = b`` row by row (``(N, k, k)``, ``(N, k)``), refusing a nearly singular ``A``."""
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(A, 1)
    # The exact condition number bounds LAPACK's estimate in Evaluator.solve from above: only the rows
    # it flags can be refused there, and they are put to that same test.
    for i in np.flatnonzero(~(cond < ev.max_condition)):
        ev.solve(A[i], b[i], float(t[i]))
    return np.linalg.solve(A, b[:, :, None])[:, :, 0]


def _least(run: _Run, pieces: list[_Piece], t: np.ndarray, T_N: np.ndarray) -> tuple[float, int, float]:
    i, k = np.unravel_index(int(np.argmin(T_N)), T_N.shape)
    best = (float(t[i]), int(k), float(T_N[i, k]))
    # The fine points of every piece's steps, their tensions solved together.
    tfs, ys, trs, tauts = [], [], [], []
    for p in pieces:
        ts = p.sol.sol.ts
        tf = np.concatenate([np.linspace(a, b, FINE_PER_STEP + 1)[1:-1]
                             for a, b in zip(ts[:-1], ts[1:], strict=True)])
        if tf.size == 0:
            continue
        tfs.append(tf)
        ys.append(p.sol.sol(tf).T)
        trs.append(np.where(tf >= p.reel_end, _left(p.reel_end), tf))
        tauts.append(np.tile(p.taut, (tf.size, 1)))
    if tfs:
        tf = np.concatenate(tfs)
        Tf = _tensions_at(run, tf, np.vstack(ys), np.concatenate(trs), np.vstack(tauts))
        j, kf = np.unravel_index(int(np.argmin(Tf)), Tf.shape)
        if Tf[j, kf] < best[2]:
            best = (float(tf[j]), int(kf), float(Tf[j, kf]))
    return best


def _assemble(run: _Run, pieces: list[_Piece], t_eval: np.ndarray | None, n_ref0: np.ndarray | None,
              max_condition: float) -> Trajectory:
    ev = run.ev
    S = ev.S
    dense = DenseState(np.array([p.start for p in pieces]), np.array([float(p.sol.t[-1]) for p in pieces]),
                       tuple(p.sol.sol for p in pieces), S)
    t, ys, t_reel, idx = _rows(run, pieces, dense, t_eval)
    taut = np.array([p.taut for p in pieces])
    T_N = _tensions_at(run, t, ys, t_reel, taut[idx])
    length, ldot, lddot = ev.reel.profile(t_reel)
    R, V, r, v = unpack_states(ys, S)
    t_min, k_min, T_min = _least(run, pieces, t, T_N)
    record = UnilateralRecord(
        restitution=run.e, slack_intervals=tuple(tuple(iv) for iv in run.intervals),
        first_slack_times=tuple(run.first), impulses=tuple(run.impulses),
        piece_starts=dense.starts, reel_ends=np.array([p.reel_end for p in pieces]), taut=taut,
        max_condition=max_condition)
    firsts = [f for f in run.first if f is not None]
    user_events = tuple(np.concatenate(col) if col else np.array([])
                        for col in zip(*run.user_events, strict=True)) if run.user_events else ()
    return Trajectory(
        formation=ev.formation, t=t, R=R, V=V, r=r, v=v, l=length, ldot=ldot, lddot=lddot, T_N=T_N,
        usk=inputs_on(ev.usk, t_reel, 3),
        derived=derived_quantities(ev.formation, t, R, V, r, v, length, n_ref0),
        first_slack_time=min(firsts) if firsts else None,
        min_tension_N=T_min, min_tension_time=t_min, min_tension_tether=k_min,
        impulses=tuple(run.reel_impulses), event_times=user_events, rhs_calls=ev.calls,
        reel=ev.reel, usk_fn=ev.usk, w_fn=ev.w, dense=dense, unilateral=record, burns=tuple(run.burns))


def unilateral_tension_on_grid(trajectory: Trajectory, t_grid: np.ndarray,
                               states: np.ndarray | None = None) -> np.ndarray:
    """Tensions (N) ``(N, K)`` of a unilateral run at arbitrary times: each time's taut subsystem
    (the right limit at an event), zero for the slack tethers. ``states``: the dense state at
    ``t_grid`` if already evaluated."""
    record = trajectory.unilateral
    if record is None:
        raise ValueError("not a unilateral trajectory")
    t = np.asarray(t_grid, float)
    idx = record.piece_index(t)
    ends = record.reel_ends[idx]
    t_reel = np.where(t >= ends, np.nextafter(ends, -np.inf), t)
    ev = Evaluator(trajectory.formation, trajectory.reel, trajectory.usk_fn, trajectory.w_fn,
                   record.max_condition)
    run = _Run(ev, record.restitution, 1e-10, 1.0)
    ys = trajectory.dense.y(t) if states is None else states
    return _tensions_at(run, t, ys, t_reel, record.taut[idx])
