"""The simulator's result, a :class:`Trajectory`, and the pieces every integration shares.

A trajectory holds the states, reel values, tensions and derived quantities at the output times
with the dense output behind them; :func:`segments` splits a run at the reel's breakpoints (no
integrator step crosses a discontinuity of the prescribed profile), :func:`reel_jumps` finds the
rate jumps where the tethers deliver an impulse, :func:`default_atol` scales the absolute
tolerance per component. The rigid-tether simulator (:mod:`planner.simulation.simulator`) and the
unilateral one (:mod:`planner.simulation.unilateral`) both build on them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from planner.physics import formation as fm
from planner.physics.derived import DerivedQuantities
from planner.problem.initial import InitialState
from planner.problem.reels import ReelProfile
from planner.simulation.dense import DenseState, StateSample
from planner.simulation.polyeval import ClampedPoly
from planner.simulation.rhs import CmBurns, UskFn, WFn
from planner.simulation.unilateral_record import UnilateralRecord

EventFn = Callable[[float, np.ndarray], float]
TetherModel = Literal["rigid", "unilateral"]

FINE_PER_STEP = 8
"""Sub-intervals of every integrator step on which the least tension is searched."""


@dataclass(frozen=True)
class ReelImpulse:
    """Tether impulses at a rate jump: time (Hill units) and ``J`` per tether (N s)."""

    t: float
    impulse_Ns: np.ndarray


@dataclass(frozen=True, eq=False)
class CmBurn:
    """An impulsive station-keeping burn: time (Hill units) and the CM velocity change (Hill units)."""

    t: float
    dv: np.ndarray


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory at ``N`` output times.

    ``R, V`` ``(N, 3)`` Hill units; ``r, v`` ``(N, 3, S)`` metres and metres per Hill time;
    ``l, ldot, lddot`` ``(N, K)`` in m, m per Hill time, m per Hill time^2; ``T_N`` tensions
    ``(N, K)`` in newtons; ``usk`` ``(N, 3)`` Hill accelerations. Where the reel profile
    jumps (a rate jump, or an acceleration jump at a breakpoint) the default output holds two
    rows with the same time, the left limit first. ``first_slack_time`` (Hill
    units) is the first time any tension is negative (an event root, a negative reel
    impulse, or a negative tension at a segment start), ``None`` if none. ``min_tension_N``
    (with its time and 0-based tether) is the least tension over the rows and
    :data:`FINE_PER_STEP` points inside every integrator step.

    With unilateral tethers (``simulate(..., tethers="unilateral")``) ``T_N`` is zero for a
    slack tether, ``first_slack_time`` is the first time any tether goes slack, ``impulses``
    holds the impulses at the reel's rate jumps only, the drift of a slack tether is its
    relative gap, and ``unilateral`` records the slack intervals and every impulse
    (:class:`~planner.simulation.unilateral_record.UnilateralRecord`); it is ``None`` for rigid tethers.
    ``burns`` holds every burn of impulsive station keeping (``simulate(..., cm_burns=...)``) in time
    order; at a burn the default output holds two rows, before and after it.
    """

    formation: fm.Formation
    t: np.ndarray
    R: np.ndarray
    V: np.ndarray
    r: np.ndarray
    v: np.ndarray
    l: np.ndarray
    ldot: np.ndarray
    lddot: np.ndarray
    T_N: np.ndarray
    usk: np.ndarray
    derived: DerivedQuantities
    first_slack_time: float | None
    min_tension_N: float
    min_tension_time: float
    min_tension_tether: int
    impulses: tuple[ReelImpulse, ...]
    event_times: tuple[np.ndarray, ...]
    rhs_calls: int
    reel: ReelProfile = field(repr=False)
    usk_fn: UskFn | None = field(repr=False)
    w_fn: WFn | None = field(repr=False)
    dense: DenseState = field(repr=False)
    unilateral: UnilateralRecord | None = None
    burns: tuple[CmBurn, ...] = ()

    def sample(self, t_hill: float | np.ndarray) -> StateSample:
        """The state at arbitrary times from the dense output (right limit at a rate jump)."""
        return self.dense(t_hill)


def burn_schedule(burns: CmBurns | None, duration: float) -> tuple[float, ...]:
    """The burn times of ``burns`` within ``[0, duration)`` (Hill time), in order."""
    if burns is None:
        return ()
    return tuple(sorted(float(t) for t in burns.times if 0.0 <= t < duration))


def apply_burn(burns: CmBurns | None, at: tuple[float, ...], t: float, y: np.ndarray,
               done: list[CmBurn]) -> np.ndarray:
    """``y`` with the CM velocity changed by the burn at ``t`` (if one is due; recorded in ``done``).

    Only ``V`` changes: the satellites' states are relative to the CM, so every satellite gets the
    same velocity change and the formation's relative motion is untouched.
    """
    if burns is None or t not in at:
        return y
    dv = np.asarray(burns.burn(t, y[0:3].copy(), y[3:6].copy()), float).reshape(3)
    done.append(CmBurn(t, dv))
    y = y.copy()
    y[3:6] += dv
    return y


def default_atol(state0: InitialState, rtol: float) -> np.ndarray:
    """``rtol`` times a scale per component: 1 for the CM (Hill units), the formation size for ``r``
    and the larger of its velocity and size for ``v`` (metres versus Hill units differ by 1e9)."""
    r, v = np.asarray(state0.r, float), np.asarray(state0.v, float)
    size = max(float(np.max(np.linalg.norm(r, axis=0))), 1e-3)
    speed = max(float(np.max(np.linalg.norm(v, axis=0))), size)
    S = r.shape[1]
    return rtol * np.concatenate([np.ones(6), np.full(3 * S, size), np.full(3 * S, speed)])


def segments(reel: ReelProfile, duration: float, extra: Sequence[float]) -> list[tuple[float, float]]:
    cuts = sorted({float(b) for b in (*reel.breakpoints, *extra) if 0.0 < b < duration})
    edges = [0.0, *cuts, float(duration)]
    return list(zip(edges[:-1], edges[1:], strict=True))


def reel_jumps(reel: ReelProfile, t: float) -> bool:
    """Whether the reel values differ between the left and right limits at ``t``."""
    left, right = reel.profile(np.nextafter(t, -np.inf)), reel.profile(t)
    return any(not np.allclose(a, b, rtol=1e-12, atol=0.0) for a, b in zip(left, right, strict=True))


def inputs_on(fn: Callable[[float], np.ndarray] | None, t: np.ndarray, width: int) -> np.ndarray:
    if fn is None:
        return np.zeros((t.size, width))
    if isinstance(fn, ClampedPoly):
        return fn.on(t).reshape(t.size, width)
    rows = [np.asarray(fn(float(x)), float).reshape(-1, order="F") for x in t]
    return np.array(rows).reshape(t.size, width)


def w_fn_flat(w: WFn | None, S: int) -> Callable[[float], np.ndarray] | None:
    if w is None:
        return None
    return lambda t: np.asarray(w(t), float).reshape(3, S).ravel(order="F")
