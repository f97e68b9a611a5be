"""Complementarity conditions of unilateral tethers: which tethers are taut, and the impact impulses.

A tether can pull but not push. For the tethers at their length, the tensions ``T`` and the
impulses ``J`` satisfy linear complementarity problems built from the tension matrix ``A`` of
:func:`planner.physics.formation.tension_system` (``A = -D N`` with ``D = diag |d_k|`` and
``N = J M^-1 J^T`` the symmetric positive definite Delassus matrix of the tether directions, so
each problem has exactly one solution for a non-degenerate geometry):

- acceleration level: ``T_k >= 0``, ``a_k = (A T - b)_k = (|d_k|^2 - l_k^2)'' / 2 <= 0``,
  ``T_k a_k = 0`` (a tether either pulls and stays at its length, or exerts nothing and its
  ends do not separate beyond it);
- velocity level (an impact): with ``u_k = d|d_k|/dt - l_k'`` the separation rate beyond the
  reel, ``J_k >= 0``, ``u_k^+ + e_k u_k^- <= 0``, ``J_k (u_k^+ + e_k u_k^-) = 0`` and
  ``u^+ = u^- + D^-1 A J`` (Newton's law of restitution along each tether).

Both are solved by enumerating the subsets of the candidate tethers (at most
:data:`MAX_ENUMERATED` of them), which is exact and cheap for the few tethers of a formation. When
rounding makes several subsets admissible (a tension exactly at zero), the one closest to a
preferred set is taken, so a tether keeps its state unless the event says otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

MAX_ENUMERATED = 12
"""Largest number of candidate tethers the subset enumeration accepts (4096 subsets)."""


def _subsets(candidates: np.ndarray) -> Iterator[np.ndarray]:
    idx = np.flatnonzero(candidates)
    if idx.size > MAX_ENUMERATED:
        raise ValueError(f"{idx.size} tethers at their length at once; at most {MAX_ENUMERATED} supported")
    for bits in range(1 << idx.size):
        mask = np.zeros(candidates.size, dtype=bool)
        mask[idx[[(bits >> j) & 1 == 1 for j in range(idx.size)]]] = True
        yield mask


def _best(candidates: np.ndarray, preferred: np.ndarray,
          violation: Callable[[np.ndarray], tuple[float, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """The admissible subset closest to ``preferred`` (the least violating one if none is admissible).

    The preferred set itself is tried first: when it is admissible no other subset is closer.
    """
    viol, x = violation(preferred & candidates)
    if viol == 0.0:
        return preferred & candidates, x
    best_key: tuple[bool, int, float] | None = None
    best: tuple[np.ndarray, np.ndarray] | None = None
    for mask in _subsets(candidates):
        viol, x = violation(mask)
        key = (viol > 0.0, int(np.sum(mask != (preferred & candidates))), viol)
        if best_key is None or key < best_key:
            best_key, best = key, (mask, x)
    assert best is not None
    return best


def taut_set(A: np.ndarray, b: np.ndarray, candidates: np.ndarray, preferred: np.ndarray,
             tol_T: float, tol_a: float,
             solve: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The taut tethers and their tensions: the acceleration-level complementarity problem.

    Parameters
    ----------
    A, b
        The full tension system ``A T = b`` (``K x K``, ``K``).
    candidates
        Tethers at their length with no separation rate (the others are slack whatever happens).
    preferred
        The taut set to keep where rounding leaves the choice open.
    tol_T, tol_a
        Tolerances on ``T_k >= 0`` (tension units) and ``a_k <= 0`` (units of ``b``).
    solve
        ``solve(A_SS, b_S)`` for a square subsystem (refuses a singular one).

    Returns
    -------
    taut, T
        The boolean taut mask and the ``K`` tensions (zero for every slack tether).
    """
    def violation(mask: np.ndarray) -> tuple[float, np.ndarray]:
        T = np.zeros(b.size)
        if mask.any():
            T[mask] = solve(A[np.ix_(mask, mask)], b[mask])
        a = A @ T - b
        free = candidates & ~mask
        v = max(0.0, float(np.max(-T[mask], initial=0.0)) - tol_T) / max(tol_T, 1e-300)
        v = max(v, (float(np.max(a[free], initial=0.0)) - tol_a) / max(tol_a, 1e-300))
        return max(v, 0.0), T

    return _best(candidates, preferred, violation)


def impact_impulses(A: np.ndarray, dist: np.ndarray, u: np.ndarray, restitution: np.ndarray,
                    candidates: np.ndarray, preferred: np.ndarray, tol_u: float, resting: float,
                    solve: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """Tether impulses ``J`` (``K``, zero off the chosen set) of the velocity-level problem.

    Parameters
    ----------
    A
        The tension matrix (an impulse acts along the tethers like a tension).
    dist
        Tether distances ``|d_k|``.
    u
        Separation rates beyond the reel before the impact, ``u_k^- = d|d_k|/dt - l_k'``.
    restitution
        ``e_k`` per tether (0 for a tether that was already taut).
    candidates
        Tethers at their length that may pull.
    preferred
        The set to keep where rounding leaves the choice open.
    tol_u
        Tolerance on ``u_k^+ + e_k u_k^- <= 0`` and on ``J_k >= 0`` (as a rate).
    resting
        A candidate left with an inward rate slower than this (``-resting < u_k^+ < -tol_u``)
        is held at its length too (``u_k^+ = 0``, the impulses re-solved jointly): this ends
        the geometric sequence of ever smaller impacts with which two tethers would otherwise
        take turns recoiling (an infinite number in finite time), at the price of an impulse
        that may be slightly negative.
    solve
        ``solve(A_SS, rhs_S)`` for a square subsystem.
    """
    target = -restitution * u

    def violation(mask: np.ndarray) -> tuple[float, np.ndarray]:
        J = np.zeros(u.size)
        if mask.any():
            J[mask] = solve(A[np.ix_(mask, mask)], dist[mask] * (target[mask] - u[mask]))
        u_plus = u + (A @ J) / dist
        free = candidates & ~mask
        # A negative impulse as the rate it would change: J_k |A_kk| / |d_k|.
        neg = -J[mask] * np.abs(np.diag(A))[mask] / dist[mask]
        v = max(float(np.max(neg, initial=0.0)), float(np.max(u_plus[free] - target[free], initial=0.0)))
        return max(0.0, v - tol_u) / max(tol_u, 1e-300), J

    J = _best(candidates, preferred, violation)[1]
    u_plus = u + (A @ J) / dist
    lock = candidates & (u_plus < -tol_u) & (u_plus > -resting)
    if lock.any():
        held = (J != 0.0) | lock
        J = np.zeros(u.size)
        J[held] = solve(A[np.ix_(held, held)], dist[held] * (target[held] - u[held]))
    return J
