"""Propagation and symmetric differential correction for periodic orbits of Hill's problem.

The equations of motion and the variational equations come from
:mod:`planner.physics.hill` (``state_rhs_fn`` and ``variational_rhs_fn``); this module only
integrates them (``scipy.integrate.solve_ivp``, DOP853) and solves the half-period boundary
conditions of symmetric periodic orbits by Newton's method on the state transition matrix.

Symmetric orbits used here (Hill's problem is reversible):

* ``y = 0`` plane symmetry ``(x, y, z, vx, vy, vz, t) -> (x, -y, z, -vx, vy, -vz, -t)``: an orbit
  that crosses ``y = 0`` perpendicularly (``vx = vz = 0``) twice is periodic; the second crossing is
  at half the period (planar Lyapunov and halo families).
* ``x``-axis symmetry ``(x, y, z, vx, vy, vz, t) -> (x, -y, -z, -vx, vy, vz, -t)``: an orbit that
  passes the ``x`` axis (``y = z = 0``) twice with ``vx = 0`` is periodic (vertical family).

With ``k`` the coordinate whose zero ends the half orbit, the sensitivity of the final state to
the initial state at the crossing (the event time moves too) is
``D = Phi - f(s_h) Phi[k, :] / f_k(s_h)`` (e.g. Howell 1984, Celest. Mech. 32, eq. 13).

Two correctors use it: :func:`correct` holds every component but the free ones fixed (natural
parameter), :func:`correct_on_plane` frees one more component and adds the pseudo-arclength
condition ``n . (u - u_p) = 0`` (Keller 1977; e.g. Doedel et al. 2003, Int. J. Bifurcation Chaos
13, 1353, section 2), which stays regular where the natural parameter folds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from planner.lazy import lazy_module
from planner.physics.hill import state_rhs_fn, variational_rhs_fn

if TYPE_CHECKING:
    import casadi as ca
    from scipy import integrate, optimize
    from scipy.integrate import OdeSolution
else:
    ca = lazy_module("casadi")
    integrate = lazy_module("scipy.integrate")
    optimize = lazy_module("scipy.optimize")

RTOL = 1.0e-12
"""Relative tolerance of every corrector integration."""

ATOL = 1.0e-13
"""Absolute tolerance of every corrector integration (Hill units)."""

RTOL_DENSE = 1.0e-13
"""Relative tolerance of the final one-period integration that backs the dense interpolant."""

ATOL_DENSE = 1.0e-14
"""Absolute tolerance of that integration."""

T_MAX = 20.0
"""No half orbit of the supported families is longer than this (Hill time)."""

R_MIN = 1.0e-3
"""Closest approach to the Earth (Hill lengths, 2,160 km) before a trial orbit is abandoned:
a third of the Earth's radius, where every family here is already cut off."""


class CorrectionFailed(RuntimeError):
    """The differential corrector did not converge (caught by the continuation code)."""


def _numeric(fn: ca.Function) -> Callable[[float, np.ndarray], np.ndarray]:
    """Fast numeric evaluation of a compiled CasADi function through its buffer interface."""
    buf, trigger = fn.buffer()
    size = fn.size1_in(0)
    arg = np.zeros(size)
    res = np.zeros(size)
    buf.set_arg(0, arg.data)
    buf.set_res(0, res.data)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        del t
        arg[:] = y
        trigger()
        return res.copy()

    rhs.keepalive = buf  # type: ignore[attr-defined]
    return rhs


def state_derivative(s: np.ndarray) -> np.ndarray:
    """``f(s)`` of the ballistic Hill problem for one state (6,)."""
    return _numeric(state_rhs_fn())(0.0, np.asarray(s, dtype=float))


def _near_earth(t: float, y: np.ndarray) -> float:
    return float(y[0] ** 2 + y[1] ** 2 + y[2] ** 2 - R_MIN**2)


_near_earth.terminal = True  # type: ignore[attr-defined]


def propagate(
    s0: np.ndarray, t_end: float, *, stm: bool = False, dense: bool = False, tight: bool = False
) -> tuple[np.ndarray, np.ndarray | None, OdeSolution | None]:
    """Integrate from ``s0`` over ``[0, t_end]``.

    Returns the final state (6,), the state transition matrix (6, 6) when ``stm`` and the dense
    solution (states, or states followed by the column-major STM) when ``dense``. ``tight``
    uses :data:`RTOL_DENSE` / :data:`ATOL_DENSE`.
    """
    fn = variational_rhs_fn() if stm else state_rhs_fn()
    y0 = np.concatenate([s0, np.eye(6).ravel(order="F")]) if stm else np.asarray(s0, dtype=float)
    rtol, atol = (RTOL_DENSE, ATOL_DENSE) if tight else (RTOL, ATOL)
    sol = integrate.solve_ivp(
        _numeric(fn), (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol, dense_output=dense,
        events=_near_earth,
    )
    if sol.status != 0:
        raise CorrectionFailed(f"integration stopped early: {sol.message}")
    y = sol.y[:, -1]
    phi = y[6:].reshape(6, 6, order="F") if stm else None
    return y[:6], phi, sol.sol if dense else None


@dataclass(frozen=True)
class HalfOrbit:
    """The half orbit from a symmetric initial state to its next symmetric crossing."""

    state0: np.ndarray
    t_half: float
    state_half: np.ndarray
    stm_half: np.ndarray | None


def half_orbit(s0: np.ndarray, axis: int, *, stm: bool = True) -> HalfOrbit:
    """Integrate to the next zero of coordinate ``axis`` (1 for ``y``, 2 for ``z``).

    The initial state must be on that coordinate's zero plane; the crossing sought is the
    first one in the direction opposite to the initial velocity component.
    """
    s0 = np.asarray(s0, dtype=float)
    direction = -float(np.sign(s0[3 + axis]))
    if direction == 0.0:
        raise CorrectionFailed("initial velocity is tangent to the symmetry plane")

    def crossing(t: float, y: np.ndarray) -> float:
        return float(y[axis])

    crossing.terminal = True  # type: ignore[attr-defined]
    crossing.direction = direction  # type: ignore[attr-defined]
    fn = variational_rhs_fn() if stm else state_rhs_fn()
    y0 = np.concatenate([s0, np.eye(6).ravel(order="F")]) if stm else s0
    sol = integrate.solve_ivp(
        _numeric(fn), (0.0, T_MAX), y0, method="DOP853", rtol=RTOL, atol=ATOL,
        events=(crossing, _near_earth),
    )
    if sol.t_events[0].size == 0:
        raise CorrectionFailed("no symmetric crossing found")
    y = sol.y_events[0][0]
    phi = y[6:].reshape(6, 6, order="F") if stm else None
    return HalfOrbit(s0, float(sol.t_events[0][0]), y[:6].copy(), phi)


def correct(
    s0: np.ndarray,
    free: Sequence[int],
    targets: Sequence[int],
    axis: int,
    *,
    tol: float = 1.0e-12,
    max_iter: int = 20,
) -> HalfOrbit:
    """Newton differential correction of a symmetric periodic orbit.

    Adjusts the components ``free`` of ``s0`` until the components ``targets`` vanish at the
    next zero of coordinate ``axis``; every other component of ``s0`` is held fixed (it is the
    continuation parameter). Converged when the residual is below ``tol`` or the Newton step
    falls below ``1e-14`` relative; raises :class:`CorrectionFailed` otherwise.
    """
    s = np.array(s0, dtype=float)
    free_i, targ_i = list(free), list(targets)
    step_norm = np.inf
    for _ in range(max_iter):
        h = half_orbit(s, axis)
        assert h.stm_half is not None
        r = h.state_half[targ_i]
        res = float(np.max(np.abs(r)))
        if res < tol or step_norm < 1.0e-14 * (1.0 + float(np.max(np.abs(s)))):
            if res > 1.0e-9:
                break
            return h
        d = crossing_sensitivity(h, axis)
        step = np.linalg.solve(d[np.ix_(targ_i, free_i)], -r)
        s[free_i] += step
        step_norm = float(np.max(np.abs(step)))
    raise CorrectionFailed(f"differential correction did not converge (residual {res:.1e})")


def crossing_sensitivity(h: HalfOrbit, axis: int) -> np.ndarray:
    """``D = Phi - f(s_h) Phi[axis, :] / f_axis(s_h)``: the half-orbit end state's sensitivity to
    the initial state with the crossing time free (module docstring)."""
    assert h.stm_half is not None
    f = state_derivative(h.state_half)
    return h.stm_half - np.outer(f, h.stm_half[axis, :]) / f[axis]


def correct_on_plane(
    s0: np.ndarray,
    unknowns: Sequence[int],
    targets: Sequence[int],
    axis: int,
    normal: ArrayLike,
    *,
    tol: float = 1.0e-12,
    max_iter: int = 12,
) -> tuple[HalfOrbit, np.ndarray, int]:
    """Pseudo-arclength correction: Newton on ``[F(u); n . (u - u0)] = 0``.

    ``u`` are the components ``unknowns`` of the state (one more than ``targets``), ``u0`` their
    values in ``s0`` (the predicted point) and ``n`` the ``normal`` of the hyperplane through it;
    ``F`` the components ``targets`` at the next zero of coordinate ``axis``. The square Jacobian
    ``[D[targets, unknowns]; n]`` is regular at a fold of any single component. Returns the half
    orbit, ``D[targets, unknowns]`` there (whose null vector is the family's tangent) and the
    number of Newton steps; raises :class:`CorrectionFailed` if it does not converge.
    """
    s = np.array(s0, dtype=float)
    unk, targ = list(unknowns), list(targets)
    n = np.asarray(normal, dtype=float)
    u0 = s[unk].copy()
    res, step_norm = math.inf, math.inf
    for it in range(max_iter + 1):
        h = half_orbit(s, axis)
        jac = crossing_sensitivity(h, axis)[np.ix_(targ, unk)]
        r = h.state_half[targ]
        res = float(np.max(np.abs(r)))
        scale = 1.0 + float(np.max(np.abs(s[unk])))
        # Converged at the tolerance, or at the integrator's noise floor (a last step at rounding
        # level with the residual still small: near-collision crossings are fast).
        at_tol = res < tol and step_norm < 1.0e-8 * scale
        at_floor = res < 1.0e-10 and step_norm < 1.0e-11 * scale
        if it > 0 and (at_tol or at_floor):
            return h, jac, it
        if it == max_iter:
            break
        lhs = np.vstack([jac, n])
        rhs = -np.concatenate([r, [float(n @ (s[unk] - u0))]])
        step = np.linalg.solve(lhs, rhs)
        if not np.all(np.isfinite(step)):
            break
        s[unk] += step
        step_norm = float(np.max(np.abs(step)))
    raise CorrectionFailed(f"pseudo-arclength correction did not converge (residual {res:.1e})")


def extrema(sol: OdeSolution, t_end: float, g: Callable[[np.ndarray], np.ndarray]) -> tuple[float, float]:
    """Minimum and maximum of ``g(states)`` over ``[0, t_end]`` of a dense solution.

    ``g`` maps states (6, N) to N values. Sampled on 400 intervals, then each interior extremum
    refined by a bounded scalar search on the dense output (the extremum value's error is
    quadratic in the location error); an extremum at an end of the interval is exact.
    """
    ts = np.linspace(0.0, t_end, 401)
    vals = g(sol(ts)[:6])
    out = []
    for sign in (1.0, -1.0):
        i = int(np.argmin(sign * vals))
        best = sign * float(vals[i])
        if 0 < i < ts.size - 1:

            def h(t: float, sign: float = sign) -> float:
                return sign * float(g(sol(t)[:6].reshape(6, 1))[0])

            bounds = (ts[i - 1], ts[i + 1])
            r = optimize.minimize_scalar(h, bounds=bounds, method="bounded", options={"xatol": 1.0e-10})
            best = min(best, float(r.fun))
        out.append(sign * best)
    return out[0], out[1]
