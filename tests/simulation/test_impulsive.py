"""Impulsive station keeping (planner.simulation.impulsive) on Hill's problem about L2.

At L2 of Hill's problem, ``R = (3^(-1/3), 0, 0)`` (Hill 1878; docs/model.md), ``1 / r^3 = 3`` and the
Hessian of the potential is ``diag(3 + 2 / r^3, -1 / r^3, -1 - 1 / r^3) = diag(9, -3, -4)``, so the
linearised motion is the constant system ``x' = A x`` with ``A = [[0, I], [G, -C]]``; its state
transition matrix is ``expm(A T)``. The targeting law's closed loop there is
``M = Phi (I + B K)`` with ``K = [-Phi_rv^-1 Phi_rr, -I]``, whose first three rows vanish and whose
square is zero (the module docstring's derivation): all eigenvalues zero, an error removed in two
burns.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from planner.simulation.impulsive import BurnSchedule, ImpulsiveTracker, burn_times, hill_stm

L2 = np.array([3.0 ** (-1.0 / 3.0), 0.0, 0.0])
G_L2 = np.diag([9.0, -3.0, -4.0])
C = np.array([[0.0, -2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # C dV = 2 z x dV
A_L2 = np.block([[np.zeros((3, 3)), np.eye(3)], [G_L2, -C]])
INTERVAL = 0.12  # Hill time, 7 days


def _at_l2(t: float) -> tuple[np.ndarray, np.ndarray]:
    return L2, np.zeros(3)


def _hill_rhs(t: float, x: np.ndarray) -> np.ndarray:
    """Hill's equations written out: x'' - 2y' = 3x - x/r^3, y'' + 2x' = -y/r^3, z'' = -z - z/r^3."""
    R, V = x[0:3], x[3:6]
    r3 = np.linalg.norm(R) ** 3
    return np.concatenate([V, [2 * V[1] + 3 * R[0] - R[0] / r3, -2 * V[0] - R[1] / r3, -R[2] - R[2] / r3]])


def test_the_state_transition_matrix_at_l2_is_the_matrix_exponential() -> None:
    # expm is accurate to roundoff; the variational integration runs at rtol 1e-11 on entries of
    # order one to a few (the unstable mode grows by exp(2.5 T)), so 1e-9 absolute is asserted.
    for T in (0.03, INTERVAL, 0.5):
        np.testing.assert_allclose(hill_stm(_at_l2, 0.0, T), expm(A_L2 * T), rtol=0, atol=1e-9)


def test_the_targeting_loop_at_l2_is_deadbeat() -> None:
    schedule = BurnSchedule.targeting(_at_l2, INTERVAL, 10 * INTERVAL)
    Phi = expm(A_L2 * INTERVAL)
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    K = np.hstack([-schedule.gains[0], -np.eye(3)])
    np.testing.assert_allclose(schedule.gains[0], np.linalg.solve(Phi[0:3, 3:6], Phi[0:3, 0:3]), atol=1e-8)
    M = Phi @ (np.eye(6) + B @ K)
    scale = np.linalg.norm(M)
    # The rows of the position error vanish and M^2 = 0 (eigenvalues of a nilpotent matrix are
    # ill-conditioned, so its characteristic polynomial lambda^6 is compared by its coefficients).
    assert np.max(np.abs(M[0:3])) <= 1e-8 * scale
    assert np.linalg.norm(M @ M) <= 1e-8 * scale**2
    np.testing.assert_allclose(np.poly(M)[1:], 0.0, atol=1e-6 * max(scale, 1.0) ** 6)
    # Not a law that leaves the loop alone: without burns the error grows (exp(2.5 T) = 1.35).
    assert max(abs(np.linalg.eigvals(Phi))) > 1.3


def test_a_small_error_is_removed_in_two_burns_on_hills_equations() -> None:
    # Hill's equations themselves (nonlinear, written out above) from 2 km and 0.4 mm/s off L2, the
    # burns of the law applied at their times: the CM is on L2 at the second burn to the
    # linearisation's order (|x0|^2 ~ 1e-12 of the Hill unit against |x0| ~ 1e-6), the second burn
    # cancels the velocity it arrives with, and the later burns are as small.
    schedule = BurnSchedule.targeting(_at_l2, INTERVAL, 5 * INTERVAL)
    tracker = ImpulsiveTracker(schedule)
    assert schedule.times == pytest.approx([0.0, 0.12, 0.24, 0.36, 0.48])
    assert schedule.targets == pytest.approx([0.12, 0.24, 0.36, 0.48, 0.6])
    x = np.concatenate([L2 + np.array([1e-6, -5e-7, 3e-7]), [1e-6, 5e-7, -8e-7]])
    x0 = np.linalg.norm(x - np.concatenate([L2, np.zeros(3)]))
    burns, arrivals = [], []
    for t, end in zip(schedule.times, schedule.targets, strict=True):
        dv = tracker.burn(t, x[0:3], x[3:6])
        burns.append(np.linalg.norm(dv))
        x = x.copy()
        x[3:6] += dv
        x = solve_ivp(_hill_rhs, (t, end), x, method="DOP853", rtol=1e-13, atol=1e-16).y[:, -1]
        arrivals.append(x.copy())
    assert np.linalg.norm(arrivals[0][0:3] - L2) <= 1e-4 * x0
    assert burns[0] > 0.1 * x0 / INTERVAL and burns[1] > 0.1 * x0
    for j in range(1, 5):
        assert np.linalg.norm(arrivals[j] - np.concatenate([L2, np.zeros(3)])) <= 1e-4 * x0
    assert max(burns[2:]) <= 1e-4 * burns[0]


def test_execution_error_scales_each_axis_of_the_burn() -> None:
    schedule = BurnSchedule.targeting(_at_l2, INTERVAL, 3 * INTERVAL)
    R, V = L2 + np.array([1e-6, 2e-6, -1e-6]), np.array([3e-7, -1e-7, 2e-7])
    exact = ImpulsiveTracker(schedule).burn(INTERVAL, R, V)
    off = ImpulsiveTracker(schedule, (0.01, -0.02, 0.5)).burn(INTERVAL, R, V)
    np.testing.assert_allclose(off, exact * np.array([1.01, 0.98, 1.5]), rtol=1e-15)
    # The law by hand: dv = -Phi_rv^-1 Phi_rr dR - dV with Phi = expm(A T).
    Phi = expm(A_L2 * INTERVAL)
    np.testing.assert_allclose(exact, -np.linalg.solve(Phi[0:3, 3:6], Phi[0:3, 0:3] @ (R - L2)) - V,
                               rtol=1e-8)


@pytest.mark.parametrize(("interval", "duration", "count"), [(1.0, 10.0, 10), (3.0, 10.0, 3), (0.7, 2.1, 3),
                                                               (5.0, 4.0, 0)])
def test_burn_count_is_the_floor_of_duration_over_interval(interval: float, duration: float,
                                                           count: int) -> None:
    times, targets = burn_times(interval, duration)
    assert times.size == count
    if count:
        assert targets[-1] == duration and targets[-1] - times[-1] >= interval * (1 - 1e-9)
        np.testing.assert_allclose(times, interval * np.arange(count))


def test_a_span_near_the_out_of_plane_half_period_is_refused() -> None:
    # At L2 z'' = -4 z: Phi_rv has sin(2 T) / 2 on the z axis, singular at T = pi / 2.
    with pytest.raises(ValueError, match="half-period"):
        BurnSchedule.targeting(_at_l2, np.pi / 2, np.pi / 2)
