"""The feasibility figures quoted in the named problem files, computed.

For each problem in ``problems/`` (or those named on the command line) it prints the initial
spin, the torque-free final spin ``W_1 = W_0 I_0 / I_1`` (``I = n^T J n``, docs/model.md
section 6: ``W L^2`` conserved for an equilateral triangle of equal masses), and the rigid-spin
tensions of the initial and of the final configuration over every orientation: every in-plane
angle (closed form), 12 azimuths of the normal about +z and the CM at L2 and at 240 points of
one period of the reference orbit. Reported: the range ``[min, max]`` at L2, the least tension
over the orbit with the orbit phase (fraction of a period after the orbit's far crossing,
``state0``) where it occurs, and the spin the final state needs there to keep the floor,
``sqrt(kappa + 3 T_floor / (m L n^2))`` for an equilateral triangle of equal masses
(``kappa`` the critical squared spin at that point, :func:`planner.physics.rigid_spin.
critical_spin_squared`).

Usage: ``python benchmarks/feasibility.py [problem ...]`` (about 10 s per problem).
"""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np

from planner.physics import formation as fm
from planner.physics.hill import L2_X
from planner.physics.rigid_spin import critical_spin_squared
from planner.problem.files import list_problems, load_problem
from planner.problem.initial import triangle_state
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem

AZIMUTHS = 12
ORBIT_POINTS = 240
_Z = np.array([0.0, 0.0, 1.0])


def _rotate(axis: np.ndarray | ca.SX, angle: float, r: ca.SX) -> ca.SX:
    c, s = np.cos(angle), np.sin(angle)
    return ca.horzcat(*[c * r[:, i] + s * ca.cross(axis, r[:, i]) + (1 - c) * ca.dot(axis, r[:, i]) * axis
                        for i in range(r.shape[1])])


def _range_function(f: fm.Formation) -> ca.Function:
    """``(r, v, R) -> (min, max)`` of the rigid-spin tension over in-plane angle, azimuth and tether."""
    r, v, R = ca.SX.sym("r", 3, 3), ca.SX.sym("v", 3, 3), ca.SX.sym("R", 3)
    nvec = fm.triangle_normal(r)
    spin = fm.inertial_spin_rate(f, r, v, nvec)
    zero = ca.DM.zeros(3)
    lows, highs = [], []
    for j in range(AZIMUTHS):
        psi = np.pi * j / AZIMUTHS
        Rz = ca.DM([[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]])
        n_psi, r_psi = Rz @ nvec, Rz @ r
        omega = spin * n_psi - ca.DM(_Z)
        T = []
        for theta in (0.0, np.pi / 4, np.pi / 2):  # T_k(theta) = a + b cos 2 theta + c sin 2 theta
            rt = _rotate(n_psi, theta, r_psi)
            vt = ca.horzcat(*[ca.cross(omega, rt[:, i]) for i in range(3)])
            A, b = fm.tension_system(f, R, rt, vt, fm.tether_lengths(f, rt), zero, zero)
            T.append(ca.solve(A, b))
        a = 0.5 * (T[0] + T[2])
        amp = ca.sqrt((0.5 * (T[0] - T[2])) ** 2 + (T[1] - a) ** 2)
        lows.append(ca.mmin(a - amp))
        highs.append(ca.mmax(a + amp))
    return ca.Function("rigid_range", [r, v, R], [ca.mmin(ca.vertcat(*lows)), ca.mmax(ca.vertcat(*highs))])


def _state(p: Problem, sides: tuple[float, ...], spin_n: float) -> tuple[np.ndarray, np.ndarray]:
    f = p.formation.formation(p.units)
    s = triangle_state(f, sides, p.formation.normal, 0.0, spin_n, None, np.array([L2_X, 0, 0, 0, 0, 0]))
    return s.r, s.v


def _inertia(p: Problem, r: np.ndarray) -> float:
    n = np.asarray(fm.triangle_normal(ca.DM(r))).ravel()
    return float(n @ np.asarray(fm.inertia_tensor(p.formation.formation(p.units), ca.DM(r))) @ n)


def report(name: str) -> list[str]:
    """Lines of figures for one problem (see the module docstring)."""
    p = load_problem(name)
    units, f = p.units, p.formation.formation(p.units)
    ref = reference_orbit(p.orbit, units)
    w0 = p.formation.spin_rate_radps / units.n_radps
    sides0 = tuple(p.formation.initial_lengths_m)
    sides1 = tuple(p.final.lengths_m) if p.final.lengths_m is not None else sides0
    r0, _ = _state(p, sides0, w0)
    r1, _ = _state(p, sides1, w0)
    w1 = w0 * _inertia(p, r0) / _inertia(p, r1)
    fn = _range_function(f)
    periodic = np.isfinite(ref.period)
    phases = np.arange(ORBIT_POINTS) / ORBIT_POINTS
    orbit = (ref.orbit.state(phases * ref.period)[:, 0:3] if periodic and ref.orbit is not None
             else np.array([[L2_X, 0.0, 0.0]]))
    mapped = fn.map(orbit.shape[0])
    floor = p.bounds.tension_min_N
    lines = [f"{name}: floor {floor:.3g} N, orbit {p.orbit.family}, "
             f"spin {w0:.4g} n -> torque-free {w1:.4g} n"]
    for label, sides, spin in (("initial", sides0, w0), ("final", sides1, w1)):
        r, v = _state(p, sides, spin)
        lo, hi = (units.force_rel_to_n(float(x)) for x in fn(ca.DM(r), ca.DM(v), ca.DM([L2_X, 0.0, 0.0])))
        shape = "/".join(f"{s:g}" for s in sides)
        line = (f"  {label} {shape} m at {spin:.4g} n: at L2 [{lo:.3g}, {hi:.3g}] N"
                f" ({lo / floor:.3g} x floor)")
        if periodic:
            k = ca.repmat(ca.DM(r), 1, orbit.shape[0]), ca.repmat(ca.DM(v), 1, orbit.shape[0])
            lows = units.force_rel_to_n(np.asarray(mapped(k[0], k[1], ca.DM(orbit.T))[0]).ravel())
            i = int(np.argmin(lows))
            kappa = critical_spin_squared(orbit[i], np.asarray(p.formation.normal, float))
            mean_side, mass = float(np.mean(sides)), float(np.mean(p.formation.masses_kg))
            need = np.sqrt(kappa + 3.0 * floor / (mass * mean_side * units.n_radps**2))
            line += (f"; over the orbit min {lows[i]:.3g} N ({lows[i] / floor:.3g} x floor) at phase "
                     f"{phases[i]:.3f}, critical {np.sqrt(kappa):.3f} n there, floor needs {need:.3f} n")
        lines.append(line)
    return lines


def main() -> None:
    names = sys.argv[1:] or [name for name, _ in list_problems()]
    for name in names:
        print("\n".join(report(name)))


if __name__ == "__main__":
    main()
