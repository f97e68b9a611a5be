"""The simulator's right-hand side: one compiled CasADi call, then ``A T = b`` solved with NumPy.

State vector layout (Hill time ``t``): ``y = (R, V, r_1, ..., r_S, v_1, ..., v_S)`` with ``R, V``
in Hill units and ``r_i, v_i`` in metres and metres per Hill time (``6 + 6 S`` entries).

The compiled function takes ``p = (y, l, ldot, lddot, u_sk, vec(w), t)`` and returns, in one
vector, the tension-free derivative ``(V, R'', v, f)`` (``f`` the free relative
accelerations), the tension system ``A, b`` of :func:`planner.physics.formation.tension_system`,
the map ``B`` with ``r'' = f + B T`` (the Jacobian of the tether accelerations, which are
linear in ``T``), and the current tether lengths and length rates. The time ``t`` enters only
through the formation's force model (the elliptic orbit's Sun); the planning model ignores it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np
from scipy.linalg import lapack

from planner.physics import formation as fm
from planner.problem.reels import PiecewisePolynomialReel, ReelProfile, ReelValues
from planner.simulation.polyeval import IndexedPoly

UskFn = Callable[[float], np.ndarray]
WFn = Callable[[float], np.ndarray]


@functools.lru_cache(maxsize=32)
def rhs_function(formation: fm.Formation) -> ca.Function:
    """The compiled per-sample function described in the module docstring."""
    S, K = formation.n_satellites, formation.n_tethers
    p = ca.SX.sym("p", 6 + 6 * S + 3 * K + 3 + 3 * S + 1)
    R, V = p[0:3], p[3:6]
    r = ca.reshape(p[6:6 + 3 * S], 3, S)
    v = ca.reshape(p[6 + 3 * S:6 + 6 * S], 3, S)
    o = 6 + 6 * S
    length, ldot, lddot = p[o:o + K], p[o + K:o + 2 * K], p[o + 2 * K:o + 3 * K]
    usk = p[o + 3 * K:o + 3 * K + 3]
    w = ca.reshape(p[o + 3 * K + 3:o + 3 * K + 3 + 3 * S], 3, S)
    t = p[-1]
    A, b = fm.tension_system(formation, R, r, v, length, ldot, lddot, w, t)
    T = ca.SX.sym("T", K)
    B = ca.jacobian(ca.vec(fm.tether_accelerations(formation, r, T)), T)
    dist = fm.tether_lengths(formation, r)
    rates = ca.jtimes(dist, p[6:6 + 3 * S], p[6 + 3 * S:6 + 6 * S])
    free = fm.free_accelerations(formation, R, r, v, w, t)
    out = ca.vertcat(V, fm.cm_acceleration(formation, R, V, r, usk, t), ca.vec(v), ca.vec(free),
                     ca.vec(A), b, ca.vec(B), dist, rates)
    return ca.Function("formation_rhs", [p], [ca.densify(out)], {"cse": True})


class CmFeedback(Protocol):
    """A CM feedback law: the acceleration (Hill units) added to ``u_sk`` at ``(t, R, V)``."""

    def feedback(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray: ...


class CmBurns(Protocol):
    """Impulsive CM station keeping: the CM velocity change (Hill units) at each of its burn times."""

    @property
    def times(self) -> tuple[float, ...]: ...

    def burn(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class CmHold:
    """Station keeping that holds the CM on a path: ``u = k^2 (R_p - R) + 2 k (V_p - V)``.

    A critically damped linear feedback at rate ``k`` (multiples of n) towards the path
    ``path(t) -> (R_p, V_p)`` (Hill units). With ``k`` well above the fastest rate of the motion about
    L2 (about 2.5 n) the CM stays on the path to ``|a_dist| / k^2`` for a disturbing acceleration
    ``a_dist``, and ``integral |u| dt`` is the delta-v that holding it costs.
    """

    path: Callable[[float], tuple[np.ndarray, np.ndarray]]
    rate: float = 30.0

    def feedback(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Feedback acceleration (Hill units) at ``(t, R, V)``."""
        Rp, Vp = self.path(t)
        k = self.rate
        return k * k * (np.ravel(Rp) - R) + 2.0 * k * (np.ravel(Vp) - V)


def scalar_profile(reel: ReelProfile) -> Callable[[float], ReelValues]:
    """``reel.profile`` at one time, by :class:`~planner.simulation.polyeval.IndexedPoly` for a
    :class:`~planner.problem.reels.PiecewisePolynomialReel` (the same values to rounding)."""
    flat = flat_profile(reel)
    K = reel.n_tethers

    def profile(t: float) -> ReelValues:
        v = flat(t)
        return v[0:K], v[K:2 * K], v[2 * K:3 * K]

    return profile


def flat_profile(reel: ReelProfile) -> Callable[[float], np.ndarray]:
    """:func:`scalar_profile` as one vector ``(l, ldot, lddot)`` ``(3 K,)``, a fresh array per call
    (the layout of the right-hand side's inputs)."""
    if not isinstance(reel, PiecewisePolynomialReel):
        return lambda t: np.concatenate([np.ravel(x) for x in reel.profile(t)])
    fast = IndexedPoly(reel.polynomial, exact=False)
    t_end = reel.t_end
    hold = np.concatenate([np.ravel(x) for x in reel.profile(t_end)])

    def profile(t: float) -> np.ndarray:
        if t >= t_end:
            return hold.copy()
        return fast(max(t, 0.0)).ravel()

    return profile


class Evaluator:
    """Buffered evaluation of :func:`rhs_function` for one simulation (not thread safe)."""

    def __init__(self, formation: fm.Formation, reel: ReelProfile, usk: UskFn | None, w: WFn | None,
                 max_condition: float, cm_hold: CmFeedback | None = None) -> None:
        S, K = formation.n_satellites, formation.n_tethers
        if reel.n_tethers != K:
            raise ValueError(f"the reel drives {reel.n_tethers} tethers but the formation has {K}")
        self.formation, self.reel, self.usk, self.w = formation, reel, usk, w
        self.max_condition = max_condition
        self.cm_hold = cm_hold
        self.n_state, self.S, self.K = 6 + 6 * S, S, K
        fn = rhs_function(formation)
        self.inp = np.zeros(fn.size1_in(0))
        self.out = np.zeros(fn.size1_out(0))
        self._buf, self._eval = fn.buffer()
        self._buf.set_arg(0, self.inp.data)
        self._buf.set_res(0, self.out.data)
        n = self.n_state
        self._iA, self._ib = n, n + K * K
        self._iB = self._ib + K
        self._id = self._iB + 3 * S * K
        # Views of the output buffer, filled in place by every evaluation.
        self._A = self.out[self._iA:self._ib].reshape(K, K, order="F")
        self._b = self.out[self._ib:self._iB]
        self._B = self.out[self._iB:self._id].reshape(3 * S, K, order="F")
        self.calls = 0
        self._profile = scalar_profile(reel)
        self._flat = flat_profile(reel)
        self._maps: dict[int, tuple[Any, Callable[[], None], np.ndarray, np.ndarray]] = {}

    def profile(self, t_reel: float) -> ReelValues:
        """The reel's ``(l, ldot, lddot)`` at one time (:func:`scalar_profile`)."""
        return self._profile(t_reel)

    def evaluate(self, t: float, y: np.ndarray, t_reel: float) -> None:
        """Fill ``self.out`` for state ``y`` at time ``t`` with the reel and thrust sampled at ``t_reel``."""
        n, K = self.n_state, self.K
        o = n + 3 * K
        inp = self.inp
        inp[0:n] = y
        inp[n:o] = self._flat(t_reel)
        # The thrust inputs are sampled on the same side of a breakpoint as the reel.
        if self.cm_hold is not None:
            fb = self.cm_hold.feedback(t, y[0:3], y[3:6])
            inp[o:o + 3] = fb if self.usk is None else np.ravel(self.usk(t_reel)) + fb
        elif self.usk is not None:
            inp[o:o + 3] = np.ravel(self.usk(t_reel))
        if self.w is not None:
            inp[n + 3 * K + 3:n + 3 * K + 3 + 3 * self.S] = np.asarray(self.w(t_reel), float).reshape(
                3, self.S).ravel(order="F")
        inp[-1] = t
        self._eval()
        self.calls += 1

    def systems_on(self, t: np.ndarray, y: np.ndarray, t_reel: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tension systems at ``m`` points at once, one mapped call of :func:`rhs_function`.

        ``t``, ``t_reel`` ``(m,)`` and the states ``y`` ``(n, m)`` (as a dense output gives them);
        returns ``A`` ``(m, K, K)``, ``b`` ``(m, K)``, the tether distances ``(m, K)`` and the reel
        lengths ``(m, K)``, with the reel sampled as :meth:`evaluate` samples it. The station-keeping
        inputs are left at zero: the tension system and the distances do not depend on them.
        """
        m, n, K = t.size, self.n_state, self.K
        if m not in self._maps:
            fn = rhs_function(self.formation)
            buf, evaluate = mapped_function(self.formation, m).buffer()
            inp = np.zeros((m, fn.size1_in(0)))  # C order (m, n) is CasADi's column-major (n, m)
            res = np.zeros((m, fn.size1_out(0)))
            buf.set_arg(0, inp.data)
            buf.set_res(0, res.data)
            self._maps[m] = (buf, evaluate, inp, res)
        _, evaluate, inp, res = self._maps[m]
        inp[:, 0:n] = y.T
        for j in range(m):
            length, ldot, lddot = self._profile(float(t_reel[j]))
            inp[j, n:n + K] = length
            inp[j, n + K:n + 2 * K] = ldot
            inp[j, n + 2 * K:n + 3 * K] = lddot
            if self.w is not None:
                inp[j, n + 3 * K + 3:n + 3 * K + 3 + 3 * self.S] = np.asarray(
                    self.w(float(t_reel[j])), float).reshape(3, self.S).ravel(order="F")
        inp[:, -1] = t
        evaluate()
        self.calls += m
        A = res[:, self._iA:self._ib].reshape(m, K, K).transpose(0, 2, 1)
        return (A, res[:, self._ib:self._iB].copy(), res[:, self._id:self._id + K].copy(),
                inp[:, n:n + K].copy())

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, b, B)`` of the last evaluation (views of the output buffer)."""
        return self._A, self._b, self._B

    def lengths_and_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """Current tether distances (m) and their rates (m per Hill time) of the last evaluation."""
        K = self.K
        return self.out[self._id:self._id + K].copy(), self.out[self._id + K:self._id + 2 * K].copy()

    def solve(self, A: np.ndarray, rhs: np.ndarray, t: float) -> np.ndarray:
        """Solve ``A x = rhs`` (LAPACK LU), refusing a nearly singular ``A``.

        The 1-norm condition number is estimated from the LU factors (``dgecon``) and must
        stay below ``max_condition``; a NaN or singular ``A`` is refused as well.
        """
        lu, _, x, info = lapack.dgesv(A, rhs)
        rcond = 0.0
        if info == 0:
            anorm = lapack.dlange("1", A)
            rcond = lapack.dgecon(lu, anorm)[0] if np.isfinite(anorm) else 0.0
        if not (rcond * self.max_condition > 1.0):
            days = self.formation.units.hill_to_days(t)
            cond = 1.0 / rcond if rcond > 0.0 else np.inf
            raise fm.DegenerateFormationError(
                f"tether geometry is degenerate at t = {t:.6g} (Hill time, {days:.4g} d): tension matrix "
                f"condition number {cond:.3g} exceeds {self.max_condition:.3g} "
                "(collinear or collapsed formation)")
        return x

    def tensions(self, t: float, y: np.ndarray, t_reel: float) -> np.ndarray:
        """Tensions ``T`` (kg m n^2) at ``(t, y)``."""
        self.evaluate(t, y, t_reel)
        A, b, _ = self.matrices()
        return self.solve(A, b, t)

    def rhs(self, t: float, y: np.ndarray, t_reel: float) -> np.ndarray:
        """``y'`` with the tensions of ``A T = b``."""
        self.evaluate(t, y, t_reel)
        A, b, B = self.matrices()
        T = self.solve(A, b, t)
        ydot = self.out[0:self.n_state].copy()
        ydot[6 + 3 * self.S:] += B @ T
        return ydot

    def impulse(self, t: float, y: np.ndarray, t_reel: float) -> tuple[np.ndarray, np.ndarray]:
        """Tether impulses ``J`` (kg m n) giving every tether the reel rate at ``t_reel``, and the new ``y``.

        The velocity change ``B J`` satisfies ``A J = |d_k| (ldot_k - d|d_k|/dt)``, the
        velocity-level constraint after an instantaneous rate change (same ``A`` as the
        tension system, since an impulse acts along the tethers like a tension).
        """
        self.evaluate(t, y, t_reel)
        A, _, B = self.matrices()
        dist, rates = self.lengths_and_rates()
        _, ldot, _ = self.reel.profile(t_reel)
        J = self.solve(A, dist * (ldot - rates), t)
        y_new = y.copy()
        y_new[6 + 3 * self.S:] += B @ J
        return J, y_new


MAP_CHUNK = 512
"""Samples per call of the mapped right-hand side in :func:`mapped_systems`."""


@functools.lru_cache(maxsize=32)
def mapped_function(formation: fm.Formation, m: int) -> ca.Function:
    """:func:`rhs_function` mapped over ``m`` samples (built once per formation and size)."""
    return rhs_function(formation).map(m)


def _mapped(formation: fm.Formation, p: np.ndarray) -> np.ndarray:
    """:func:`rhs_function` at every row of ``p`` ``(N, n)``: ``(N, n_out)``, by a map of
    :data:`MAP_CHUNK` samples evaluated in place on NumPy buffers (no conversion of large matrices to
    and from CasADi's)."""
    fn = rhs_function(formation)
    N = p.shape[0]
    M = min(MAP_CHUNK, max(N, 1))
    buf, evaluate = mapped_function(formation, M).buffer()
    inp = np.zeros((M, fn.size1_in(0)))  # C order (M, n) is CasADi's column-major (n, M)
    res = np.zeros((M, fn.size1_out(0)))
    buf.set_arg(0, inp.data)
    buf.set_res(0, res.data)
    out = np.empty((N, res.shape[1]))
    for start in range(0, N, M):
        stop = min(start + M, N)
        inp[:stop - start] = p[start:stop]
        inp[stop - start:] = p[stop - 1]  # the last chunk's padding repeats its last sample
        evaluate()
        out[start:stop] = res[:stop - start]
    return out


def mapped_tensions(formation: fm.Formation, y: np.ndarray, length: np.ndarray, ldot: np.ndarray,
                    lddot: np.ndarray, usk: np.ndarray, w: np.ndarray,
                    t: np.ndarray | None = None) -> np.ndarray:
    """Tensions (kg m n^2, ``(N, K)``) at ``N`` samples with one mapped call and a batched solve.

    ``y`` is ``(N, 6 + 6 S)``, reel values ``(N, K)``, ``usk`` ``(N, 3)``, ``w`` ``(N, 3 S)``
    (satellite-major), ``t`` ``(N,)`` Hill times (needed only by a time-dependent force model).
    """
    A, b = mapped_systems(formation, y, length, ldot, lddot, usk, w, t)
    return np.linalg.solve(A, b[:, :, None])[:, :, 0]


def mapped_systems(formation: fm.Formation, y: np.ndarray, length: np.ndarray, ldot: np.ndarray,
                   lddot: np.ndarray, usk: np.ndarray, w: np.ndarray,
                   t: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The tension systems ``A`` ``(N, K, K)`` and ``b`` ``(N, K)`` at ``N`` samples (one mapped call);
    the arguments as in :func:`mapped_tensions`."""
    N = y.shape[0]
    K = formation.n_tethers
    if t is None:
        if formation.forces.time_dependent:
            raise ValueError("a time-dependent force model needs the sample times")
        t = np.zeros(N)
    p = np.hstack([y, length, ldot, lddot, usk, w, np.reshape(t, (N, 1))])
    out = _mapped(formation, p)
    i0 = y.shape[1]
    A = out[:, i0:i0 + K * K].reshape(N, K, K).transpose(0, 2, 1)
    return A, out[:, i0 + K * K:i0 + K * K + K]
