"""Impulsive CM station keeping: a burn every interval that puts the CM back on its planned path.

**The law.** Linearised about the planned CM path ``(R_p(t), V_p(t))`` Hill's equations are, in the
errors ``x = (dR, dV)`` (``G`` the Hessian of the Hill potential on the path,
:func:`~planner.simulation.closed_loop.hill_hessian`, and ``C dV = 2 z x dV``)::

    x' = A(t) x + B u,      A(t) = [[0, I], [G(R_p(t)), -C]],      B = [0; I].

A burn is an instantaneous velocity change, ``x+ = x + B dv``. Over ``[t_j, tau_j]`` the state
transition matrix ``Phi_j = Phi(tau_j, t_j) = [[Phi_rr, Phi_rv], [Phi_vr, Phi_vv]]`` (integrated along
the path, :func:`hill_stm`) carries the error after the burn to ``tau_j``. The burn at ``t_j``
measures ``(dR_j, dV_j)`` and targets the path at ``tau_j``, ``dR(tau_j) = Phi_rr dR_j +
Phi_rv (dV_j + dv_j) = 0``::

    dv_j = -Phi_rv^-1 Phi_rr dR_j - dV_j,       i.e.  dv_j = K_j x_j,  K_j = [-Phi_rv^-1 Phi_rr, -I].

Burns fly at ``t_j = j T`` (``T`` the interval), ``j = 0 .. J - 1`` with ``J = floor(D / T)`` for a
plan of duration ``D``; burn ``j`` targets the next burn time, ``tau_j = t_{j+1}``, and the last one
the end of the plan, ``tau_{J-1} = D`` (between ``T`` and ``2 T`` ahead), so every targeting span is
at least one interval. An execution error scales each axis of the delivered burn, ``(1 + epsilon) dv``.

**Its closed loop.** Between burns, from the error just before burn ``j`` to the one just before
burn ``j + 1`` (``tau_j = t_{j+1}``)::

    x_{j+1} = Phi_j (I + B K_j) x_j = M_j x_j,    M_j = [[0, 0], [Phi_vr - Phi_vv Phi_rv^-1 Phi_rr, 0]],

so ``M_{j+1} M_j = 0``: the loop is deadbeat. On a constant linearisation (a fixed point such as
L2) ``M^2 = 0`` and all six eigenvalues of ``M`` are zero; on any path an error is removed in two
burns: after the first the CM is on the path at the next burn time (to the linearisation's
order), where the velocity error it arrives with is cancelled by the next burn (the second
impulse of a two-impulse transfer, merged with the next targeting burn). With three inputs for
six states no linear law can do it in fewer than two burns (the controllability index of
``(Phi, B)`` is two), so this is the minimum-time deadbeat controller of the sampled system.

**Why this law.** It is the linear targeter of libration-point mission design, position targeting
with the state transition matrix along the reference (the single-target-point, position-only
case of the target point method: Howell and Pernicka, "Stationkeeping method for libration point
trajectories", J. Guidance, Control, and Dynamics 16 (1), 1993, 151-159): it has no gains to tune
beyond the interval, and the interval trades the CM's excursion between burns against the number
of burns. ``Phi_rv`` must be invertible: it is about ``T I`` for short spans and singular at the
half-periods of the motion about L2 (``pi / 2`` Hill times, 91 days, for the out-of-plane
oscillation at ``2 n``), so spans are kept well below them (the uncertainty file bounds the
interval) and a near-singular ``Phi_rv`` is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from planner.simulation.closed_loop import CORIOLIS, hill_hessian

Path = Callable[[float], tuple[np.ndarray, np.ndarray]]

MAX_CONDITION = 1e8
"""Largest condition number of ``Phi_rv`` accepted by :meth:`BurnSchedule.targeting`."""


def hill_stm(path: Path, t0: float, t1: float, rtol: float = 1e-11) -> np.ndarray:
    """``Phi(t1, t0)`` ``(6, 6)`` of Hill's equations linearised about ``path`` (module docstring).

    Integrates ``Phi' = A(t) Phi``, ``Phi(t0) = I`` (DOP853 at ``rtol``, absolute tolerance
    ``rtol`` on entries of order one).
    """
    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        phi = y.reshape(6, 6)
        G = hill_hessian(path(t)[0])
        return np.concatenate([phi[3:6], G @ phi[0:3] - CORIOLIS @ phi[3:6]]).ravel()

    sol = solve_ivp(rhs, (t0, t1), np.eye(6).ravel(), method="DOP853", rtol=rtol, atol=rtol)
    if sol.status != 0:
        raise RuntimeError(f"the state transition matrix failed on [{t0:.6g}, {t1:.6g}]: {sol.message}")
    return np.asarray(sol.y[:, -1]).reshape(6, 6)


def burn_times(interval: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Burn times ``t_j = j T`` and target times ``tau_j`` (module docstring), Hill time.

    ``J = floor(D / T)`` burns (a ratio within 1e-9 of an integer counts as that integer); none
    when the interval exceeds the duration.
    """
    if not (math.isfinite(interval) and interval > 0.0 and math.isfinite(duration) and duration > 0.0):
        raise ValueError("the burn interval and the duration must be positive")
    J = int(math.floor(duration / interval * (1.0 + 1e-9)))
    times = interval * np.arange(J, dtype=float)
    targets = np.append(times[1:], duration) if J else np.zeros(0)
    return times, targets


@dataclass(frozen=True, eq=False)
class BurnSchedule:
    """The burns of the targeting law: times, target times and ``Phi_rv^-1 Phi_rr`` per burn.

    ``gains[j]`` ``(3, 3)`` is ``Phi_rv^-1 Phi_rr`` over ``[times[j], targets[j]]``, so that
    ``dv_j = -gains[j] dR_j - dV_j``; ``path`` the planned CM path (Hill units).
    """

    times: tuple[float, ...]
    targets: tuple[float, ...]
    gains: np.ndarray = field(repr=False)
    path: Path = field(repr=False)

    @classmethod
    def targeting(cls, path: Path, interval: float, duration: float, rtol: float = 1e-11) -> BurnSchedule:
        """The schedule of burns every ``interval`` over ``[0, duration]`` (Hill time) on ``path``.

        Raises ``ValueError`` when no burn fits (the interval exceeds the duration) or a span's
        ``Phi_rv`` is singular to within :data:`MAX_CONDITION`.
        """
        times, targets = burn_times(interval, duration)
        if times.size == 0:
            raise ValueError(f"a burn interval of {interval:.6g} exceeds the duration {duration:.6g}")
        gains = np.empty((times.size, 3, 3))
        for j, (a, b) in enumerate(zip(times, targets, strict=True)):
            phi = hill_stm(path, float(a), float(b), rtol)
            rv = phi[0:3, 3:6]
            if not np.linalg.cond(rv) < MAX_CONDITION:
                raise ValueError(f"the targeting span [{a:.6g}, {b:.6g}] (Hill time) is near a half-period "
                                 "of the motion about the path; shorten the burn interval")
            gains[j] = np.linalg.solve(rv, phi[0:3, 0:3])
        return cls(tuple(float(t) for t in times), tuple(float(t) for t in targets), gains, path)


@dataclass(frozen=True, eq=False)
class ImpulsiveTracker:
    """CM station keeping by the burns of a :class:`BurnSchedule` (the module docstring's law).

    ``execution`` is the relative execution error of each axis; the simulator calls :meth:`burn`
    at each of :attr:`times` and adds the result to the CM velocity.
    """

    schedule: BurnSchedule
    execution: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _index: dict[float, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {t: j for j, t in enumerate(self.schedule.times)})

    @property
    def times(self) -> tuple[float, ...]:
        """The burn times (Hill time)."""
        return self.schedule.times

    def commanded(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray:
        """The commanded burn (Hill velocity) at burn time ``t`` for the CM state ``(R, V)``."""
        j = self._index[t]
        Rp, Vp = self.schedule.path(t)
        dR = np.asarray(R, float) - np.ravel(Rp)
        dV = np.asarray(V, float) - np.ravel(Vp)
        return np.asarray(-(self.schedule.gains[j] @ dR) - dV)

    def burn(self, t: float, R: np.ndarray, V: np.ndarray) -> np.ndarray:
        """The delivered burn ``(1 + epsilon) dv`` (Hill velocity), each axis scaled by its error."""
        return (1.0 + np.asarray(self.execution, float)) * self.commanded(t, R, V)
