"""Flying a plan closed loop: reels tracking the planned lengths, CM station keeping on the planned path.

**Reel tracking** (:class:`ReelLoop`, :func:`closed_loop_reel`): a digital controller at period
``Delta`` runs on every reel. At tick ``t_j`` it measures the length ``l_m = l(t_j) + eta_j``
(``eta_j`` the measurement noise) and commands, with the planned length, rate and acceleration
``l_p, ldot_p, lddot_p``::

    c_j   = sat_V( ldot_p(t_j) + k_l (l_p(t_j) - l_m) + nu_j )          rate command (nu_j: its noise)
    a_j   = sat_A( lddot_p(t_j) + k_r (c_j - ldot(t_j)) )               acceleration command
    lddot(t) = lddot_p(t) + (a_j - lddot_p(t_j))      on [t_j, t_j + Delta)

i.e. the feedforward is the planned acceleration itself and the feedback correction
``a_j - lddot_p(t_j)`` is held over the tick (zero-order hold); ``sat_V`` and ``sat_A`` clip at the
problem's rate and acceleration limits (no clipping where the problem sets none). In the
length and rate errors ``e = l - l_p``, ``f = ldot - ldot_p`` and away from the limits the loop is
``f' = k_r (-k_l (e_j + eta_j) + nu_j - f_j)`` on each tick: with ``k_l = k_r = 0`` it is open loop
(``e = e_0 + f_0 t``), and with both gains positive and ``Delta -> 0`` the continuous loop
``e'' + k_r e' + k_r k_l e = 0`` (critically damped at ``k_r = 4 k_l``). The tether length is the
reel's (rigid tethers), so the closed loop gives a reel profile that the simulator replays.

**Station keeping** (:class:`HillTracker`): the CM acceleration ``u`` that tracks the planned CM path
``(R_p(t), V_p(t))`` by a linear feedback designed on Hill's equations linearised about the path,
``dR'' = G(R_p) dR - 2 z x dV + u`` (``G`` the Hessian of the Hill potential,
:func:`planner.physics.hill.hessian_phi`)::

    u = -(G(R_p) + k^2 I) dR - (2 k I - C) dV,      dR = R - R_p, dV = V - V_p,  C dV = 2 z x dV

which cancels the linear terms and leaves ``dR'' + 2 k dR' + k^2 dR = 0`` on every axis: six
closed-loop eigenvalues at ``-k`` (Hill units, ``k`` in multiples of n). An execution error scales
each axis of the delivered acceleration, ``u_applied = (1 + epsilon) u``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

from planner.problem.reels import PiecewisePolynomialReel, ReelProfile
from planner.problem.reels_ppoly import _taylor_on, merge_ppolys
from planner.simulation.polyeval import ClampedPoly

Path = Callable[[float], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class ReelLoop:
    """Gains and limits of the reel controller (Hill units: 1 / Hill time, m per Hill time and Hill time^2).

    ``period`` is the controller's tick ``Delta``; ``rate_max`` and ``accel_max`` are ``None`` where
    the problem sets no limit.
    """

    length_gain: float
    rate_gain: float
    period: float
    rate_max: float | None = None
    accel_max: float | None = None

    def __post_init__(self) -> None:
        if not (self.length_gain >= 0.0 and self.rate_gain >= 0.0):
            raise ValueError("reel gains must be non-negative")
        if not (np.isfinite(self.period) and self.period > 0.0):
            raise ValueError("the reel controller period must be positive")


@dataclass(frozen=True, eq=False)
class ReelRun:
    """The closed-loop reel: its profile and the correction held over each tick (m per Hill time^2)."""

    reel: ReelProfile
    ticks: np.ndarray
    correction: np.ndarray = field(repr=False)
    saturated_ticks: int = 0


def _clip(x: np.ndarray, limit: float | None) -> np.ndarray:
    return x if limit is None else np.clip(x, -limit, limit)


def closed_loop_reel(plan: PiecewisePolynomialReel, loop: ReelLoop, duration: float,
                     length_error0: np.ndarray,
                     length_noise: np.ndarray | None = None, rate_noise: np.ndarray | None = None) -> ReelRun:
    """The reel the controller of the module docstring flies on ``[0, duration]`` (Hill time).

    ``length_error0`` ``(K,)`` is the initial deployed length minus the planned one (m);
    ``length_noise`` and ``rate_noise`` ``(J, K)`` hold ``eta_j`` (m) and ``nu_j`` (m per Hill time)
    of the ``J = ceil(duration / period)`` ticks (zero when omitted). With no initial error and no
    noise the controller commands nothing and the plan's reel is returned itself.
    """
    K = plan.n_tethers
    ticks = np.arange(0.0, duration, loop.period)
    J = ticks.size
    eta = np.zeros((J, K)) if length_noise is None else np.asarray(length_noise, float)
    nu = np.zeros((J, K)) if rate_noise is None else np.asarray(rate_noise, float)
    e = np.asarray(length_error0, float).copy()
    if eta.shape != (J, K) or nu.shape != (J, K) or e.shape != (K,):
        raise ValueError(f"reel noise must have shape ({J}, {K}) and the initial error ({K},)")
    lp, vp, ap = plan.profile(ticks)
    lp, vp, ap = np.reshape(lp, (J, K)), np.reshape(vp, (J, K)), np.reshape(ap, (J, K))
    f = np.zeros(K)
    da = np.zeros((J, K))
    saturated = 0
    ends = np.append(ticks[1:], duration)
    for j in range(J):
        dc = loop.length_gain * (-(e + eta[j])) + nu[j]
        c = _clip(vp[j] + dc, loop.rate_max)
        # In error form away from the limits, so a zero error commands exactly zero.
        unclipped = loop.rate_max is None or np.all(np.abs(vp[j] + dc) <= loop.rate_max)
        dv = dc - f if unclipped else c - (vp[j] + f)
        a = ap[j] + loop.rate_gain * dv
        a_clip = _clip(a, loop.accel_max)
        clipped = not unclipped or not np.array_equal(a, a_clip)
        saturated += int(clipped)
        da[j] = loop.rate_gain * dv if not clipped else a_clip - ap[j]
        h = ends[j] - ticks[j]
        # Over the tick the plan's part cancels: e and f move by the held correction alone.
        e = e + f * h + 0.5 * da[j] * h * h
        f = f + da[j] * h
    if not np.any(da) and not np.any(length_error0):
        return ReelRun(plan, ticks, da, saturated)
    reel = _corrected(plan, ticks, da, duration, np.asarray(length_error0, float))
    return ReelRun(reel, ticks, da, saturated)


def _corrected(plan: PiecewisePolynomialReel, ticks: np.ndarray, da: np.ndarray, duration: float,
               e0: np.ndarray) -> PiecewisePolynomialReel:
    """``lddot_p`` plus the piecewise-constant correction, from ``l_p(0) + e0`` at the planned rate."""
    acc = plan.lddot if isinstance(plan.lddot, PPoly) else merge_ppolys(list(plan.lddot))
    if acc.c.ndim == 2:
        acc = PPoly(acc.c[:, :, None], acc.x)
    order = acc.c.shape[0]
    end = min(duration, float(acc.x[-1]))
    breaks = np.unique(np.concatenate([acc.x[acc.x <= end], ticks[ticks < end], [end]]))
    K = plan.n_tethers
    c = np.zeros((order, breaks.size - 1, K))
    for k in range(K):
        c[:, :, k] = _taylor_on(PPoly(acc.c[:, :, k], acc.x, extrapolate=True), breaks, order)
    idx = np.searchsorted(ticks, breaks[:-1], side="right") - 1
    c[-1] += da[idx]
    l0, v0, _ = plan.profile(0.0)
    return PiecewisePolynomialReel(PPoly(c, breaks), np.asarray(l0) + e0, np.asarray(v0))


CORIOLIS = np.array([[0.0, -2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
"""The matrix ``C`` of the Coriolis term, ``C dV = 2 z x dV`` (Hill units)."""


def hill_hessian(R_p: np.ndarray) -> np.ndarray:
    """``G(R) = diag(3, 0, -1) + (3 R R^T - r^2 I) / r^5``, the Hessian of the Hill potential at ``R_p``
    (:func:`planner.physics.hill.hessian_phi` on plain floats)."""
    R = np.asarray(R_p, float).reshape(3)
    r2 = float(R @ R)
    return np.diag([3.0, 0.0, -1.0]) + (3.0 * np.outer(R, R) - r2 * np.eye(3)) / r2**2.5


def hill_gain(R_p: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The gains ``(K_R, K_V)`` of :class:`HillTracker` about ``R_p``: ``u = -K_R dR - K_V dV``."""
    return hill_hessian(R_p) + rate * rate * np.eye(3), 2.0 * rate * np.eye(3) - CORIOLIS


@dataclass(frozen=True)
class HillTracker:
    """CM station keeping on a path by the linear Hill feedback of the module docstring.

    ``path(t) -> (R_p, V_p)`` (Hill units), ``rate`` the closed-loop eigenvalue magnitude ``k``
    (multiples of n), ``execution`` the relative execution error of each axis.
    """

    path: Path
    rate: float
    execution: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def feedback(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray:
        """The delivered feedback acceleration (Hill units) at ``(t, R, V)``: ``-K_R dR - K_V dV`` of
        :func:`hill_gain`, written out on plain floats (it runs at every right-hand side)."""
        Rp, Vp = self.path(t)
        p0, p1, p2 = Rp.tolist()
        x0, x1, x2 = (R - Rp).tolist()
        w0, w1, w2 = (V - Vp).tolist()
        k = self.rate
        kk, k2 = k * k, 2.0 * k
        r2 = p0 * p0 + p1 * p1 + p2 * p2
        inv = r2**-2.5
        dot3 = 3.0 * (p0 * x0 + p1 * x1 + p2 * x2)
        # G dR (the Hill Hessian), then u = -(G dR + k^2 dR) - (2 k dV - C dV) with C dV = (-2 w1, 2 w0, 0).
        g0 = (dot3 * p0 - r2 * x0) * inv + 3.0 * x0
        g1 = (dot3 * p1 - r2 * x1) * inv
        g2 = (dot3 * p2 - r2 * x2) * inv - x2
        e0, e1, e2 = self.execution
        return np.array([(1.0 + e0) * (-(g0 + kk * x0) - (k2 * w0 + 2.0 * w1)),
                         (1.0 + e1) * (-(g1 + kk * x1) - (k2 * w1 - 2.0 * w0)),
                         (1.0 + e2) * (-(g2 + kk * x2) - k2 * w2)])

    def feedback_on(self, t: np.ndarray, R: np.ndarray, V: np.ndarray) -> np.ndarray:
        """:meth:`feedback` at ``N`` times at once: ``t`` ``(N,)``, ``R, V`` ``(N, 3)``; ``(N, 3)``."""
        t = np.asarray(t, float)
        on = getattr(self.path, "on", None)
        RV = on(t) if on is not None else np.array([np.concatenate(self.path(float(x))) for x in t])
        Rp = RV[:, 0:3]
        dR, dV = np.asarray(R, float) - Rp, np.asarray(V, float) - RV[:, 3:6]
        k = self.rate
        r2 = np.einsum("ij,ij->i", Rp, Rp)
        G_dR = (3.0 * np.einsum("ij,ij->i", Rp, dR)[:, None] * Rp - r2[:, None] * dR) / r2[:, None] ** 2.5
        G_dR[:, 0] += 3.0 * dR[:, 0]
        G_dR[:, 2] -= dR[:, 2]
        C_dV = np.column_stack([-2.0 * dV[:, 1], 2.0 * dV[:, 0], np.zeros(t.size)])
        u = -(G_dR + k * k * dR) - (2.0 * k * dV - C_dV)
        return (1.0 + np.asarray(self.execution))[None, :] * u


@dataclass(frozen=True, eq=False)
class SplinePath:
    """A CM path ``t -> (R, V)`` from samples, by a cubic spline of each component (cheap to evaluate).

    Sampled densely from a trajectory's dense output it follows that output to the spline's
    ``O(h^4)`` error; times outside the samples are clamped to the ends. One time is evaluated by
    :class:`~planner.simulation.polyeval.ClampedPoly`, many by :meth:`on`.
    """

    t: np.ndarray
    RV: np.ndarray
    _spline: ClampedPoly = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_spline", ClampedPoly(CubicSpline(self.t, self.RV, axis=0), exact=False))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        y = self._spline(t)
        return y[0:3], y[3:6]

    def on(self, t: np.ndarray) -> np.ndarray:
        """``(R, V)`` side by side, ``(N, 6)``, at the times ``t`` ``(N,)``."""
        return self._spline.on(t)
