"""A hand-written CasADi transcription of bench-planar-deploy, timed beside the package's solve.

Usage::

    python benchmarks/baseline.py [--intervals 40 160] [--repeats 5]

The baseline is what a careful user would write directly from the benchmark's definition, without the
package: Radau IIA collocation of degree 3 (CasADi's own collocation points) on a uniform mesh,
the 24 states of the three satellites (positions, velocities) and the three tethers (lengths,
rates) at every node, the reel accelerations and the tensions at the collocation points, the
equations of motion at L2 in units of l0 = 1 km, 1/n and 100 kg (``r'' + 2 z x r' = diag(9, -3,
-4) r + sum_k T_k s_ik e_k / m``; the second-order gravity terms, of relative size l0 / L_Hill ~
1e-6, are left out), the tether constraint at acceleration level at every collocation point,
continuity rows between the intervals, the tension floor and the length, rate and terminal
conditions as bounds, the triangle inequalities as rows, and the objective
``int 10 sin^2 alpha + 0.01 sum lddot^2`` by the Radau quadrature. It shares no code with
the package's transcription; it is solved with IPOPT + MUMPS from the same starting point as the
package (the package's simulated guess, converted), once with IPOPT's defaults (``tol`` 1e-8)
and once with the package's IPOPT options, SX graph expanded.

Printed per mesh: variables, constraints, build time, solve time (median, min, max of the
repeats), iterations and objective of the baseline variants and of ``tetherplan``'s solve of
the same problem with its tension checks only at the collocation points (``check_points = 0``,
the baseline's constraint set) and with its defaults (tensions also between the nodes), plain
and with compiled derivatives.
"""

from __future__ import annotations

import argparse
import statistics
import time

import casadi as ca
import numpy as np
from machine_info import machine_summary

from planner.problem.files import load_problem
from planner.solving.solve import DEFAULT_OPTIONS, prepare, run
from planner.solving.verified_solve import plain_floor
from planner.transcription.guess import simulated_guess

L0_M = 1000.0
MASS_KG = 100.0
SPIN_REL = 10.0
FLOOR = 0.5  # m l0 n^2
RATE_MAX = 2.0  # l0 n
DURATION = 2.0  # 1/n
TETHERS = ((1, 2), (2, 0), (0, 1))  # tether k opposite satellite k
G_L2 = np.diag([9.0, -3.0, -4.0])


def _accelerations(r: ca.SX, v: ca.SX, T: ca.SX) -> list[ca.SX]:
    """Relative accelerations of the three satellites (units l0, 1/n, 100 kg)."""
    acc = []
    for i in range(3):
        ri, vi = r[3 * i:3 * i + 3], v[3 * i:3 * i + 3]
        a = ca.mtimes(ca.DM(G_L2), ri) - 2.0 * ca.vertcat(-vi[1], vi[0], 0.0)
        for k, (p, q) in enumerate(TETHERS):
            if i in (p, q):
                d = r[3 * q:3 * q + 3] - r[3 * p:3 * p + 3]
                e = d / ca.norm_2(d)
                a += T[k] * e if i == p else -T[k] * e
        acc.append(a)
    return acc


def build(n: int) -> tuple[dict, dict, dict[str, list]]:
    """The baseline NLP on ``n`` intervals: ``(nlp, bounds, index lists)``."""
    d = 3
    tau = [0.0, *ca.collocation_points(d, "radau")]
    C = np.zeros((d + 1, d + 1))  # C[m, j]: derivative of basis m at tau_j
    for m in range(d + 1):
        coeff = np.poly1d([1.0])
        for k in range(d + 1):
            if k != m:
                coeff *= np.poly1d([1.0, -tau[k]]) / (tau[m] - tau[k])
        C[m] = np.polyder(coeff)(tau)
    B = np.zeros(d)  # Radau quadrature weights: integrals of the collocation-point bases
    for j in range(1, d + 1):
        coeff = np.poly1d([1.0])
        for k in range(1, d + 1):
            if k != j:
                coeff *= np.poly1d([1.0, -tau[k]]) / (tau[j] - tau[k])
        B[j - 1] = np.polyint(coeff)(1.0)
    h = DURATION / n
    w, lbw, ubw, g, lbg, ubg = [], [], [], [], [], []
    idx: dict[str, list] = {"X": [], "U": [], "T": []}
    count = 0

    def var(name: str, size: int, lo: np.ndarray, hi: np.ndarray) -> ca.SX:
        nonlocal count
        s = ca.SX.sym(name, size)
        w.append(s)
        lbw.extend(np.broadcast_to(lo, (size,)))
        ubw.extend(np.broadcast_to(hi, (size,)))
        count += size
        return s

    inf = np.inf
    state_lo = np.r_[np.full(18, -inf), np.full(3, 0.9), np.full(3, -RATE_MAX)]
    state_hi = np.r_[np.full(18, inf), np.full(3, 2.2), np.full(3, RATE_MAX)]
    x0 = initial_state()
    J = 0.0
    Xk = var("X0", 24, x0, x0)
    idx["X"].append([count - 24 + k for k in range(24)])
    for i in range(n):
        Xc, Uc, Tc = [], [], []
        for j in range(1, d + 1):
            final = i == n - 1 and j == d
            lo, hi = state_lo.copy(), state_hi.copy()
            if final:
                lo[18:21] = hi[18:21] = 2.0
                lo[21:24] = hi[21:24] = 0.0
            Xc.append(var(f"X{i}_{j}", 24, lo, hi))
            idx["X"].append(list(range(count - 24, count)))
            Uc.append(var(f"U{i}_{j}", 3, -inf, inf))
            idx["U"].append(list(range(count - 3, count)))
            Tc.append(var(f"T{i}_{j}", 3, FLOOR, inf))
            idx["T"].append(list(range(count - 3, count)))
        nodes = [Xk, *Xc]
        for j in range(1, d + 1):
            x, u, T = nodes[j], Uc[j - 1], Tc[j - 1]
            dx = sum(C[m, j] * nodes[m] for m in range(d + 1))
            r, v, ln, ld = x[0:9], x[9:18], x[18:21], x[21:24]
            acc = _accelerations(r, v, T)
            g.append(dx - h * ca.vertcat(v, *acc, ld, u))
            for k, (p, q) in enumerate(TETHERS):
                dr = r[3 * q:3 * q + 3] - r[3 * p:3 * p + 3]
                dv = v[3 * q:3 * q + 3] - v[3 * p:3 * p + 3]
                g.append(ca.dot(dr, acc[q] - acc[p]) + ca.dot(dv, dv) - ln[k] * u[k] - ld[k] ** 2)
            for k in range(3):
                g.append(ln[(k + 1) % 3] + ln[(k + 2) % 3] - ln[k])
            lbg.extend([0.0] * 27 + [0.0] * 3)
            ubg.extend([0.0] * 27 + [inf] * 3)
            nrm = ca.cross(r[3:6] - r[0:3], r[6:9] - r[0:3])
            nrm = nrm / ca.norm_2(nrm)
            J += h * B[j - 1] * (10.0 * (nrm[0] ** 2 + nrm[1] ** 2) + 0.01 * ca.sumsqr(u))
        if i < n - 1:
            Xk = var(f"X{i + 1}", 24, -inf, inf)
            idx["X"].append(list(range(count - 24, count)))
            g.append(Xk - Xc[-1])
            lbg.extend([0.0] * 24)
            ubg.extend([0.0] * 24)
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    bounds = {"lbx": np.array(lbw), "ubx": np.array(ubw), "lbg": np.array(lbg), "ubg": np.array(ubg)}
    return nlp, bounds, idx


def initial_state() -> np.ndarray:
    """Equilateral triangle of side 1, satellite 1 at 90 deg, spinning at 10 n relative to the frame."""
    rad = 1.0 / np.sqrt(3.0)
    ang = np.radians([90.0, 210.0, 330.0])
    r = np.stack([rad * np.cos(ang), rad * np.sin(ang), np.zeros(3)], axis=1)
    v = SPIN_REL * np.stack([-r[:, 1], r[:, 0], np.zeros(3)], axis=1)
    return np.r_[r.ravel(), v.ravel(), np.ones(3), np.zeros(3)]


def converted_guess(n: int, idx: dict[str, list], nw: int) -> np.ndarray:
    """The package's simulated guess on the same mesh, in the baseline's layout and units."""
    problem = plain_floor(load_problem("bench-planar-deploy"))
    prep = prepare(problem, intervals=n, check_points=0)
    tr = prep.transcription
    X, U, Z = tr.unpack(simulated_guess(tr, prep.initial).x)
    x = np.zeros(nw)
    nodes = [X[0, 0]] + [X[i, j] for i in range(n) for j in range(1, 4)]
    starts = [X[i, 0] for i in range(1, n)]
    # the baseline's state order: X0, X0_1..X0_3, X1 (start), X1_1, ...
    order = [nodes[0]]
    for i in range(n):
        order += nodes[1 + 3 * i:4 + 3 * i]
        if i < n - 1:
            order.append(starts[i])
    for k, xs in zip(idx["X"], order, strict=True):
        x[k] = xs / L0_M  # metres, m per Hill time -> l0, l0 n
    for k, us in zip(idx["U"], U.reshape(-1, 3), strict=True):
        x[k] = us / L0_M
    for k, zs in zip(idx["T"], Z.reshape(-1, 3), strict=True):
        x[k] = zs / (MASS_KG * L0_M)  # kg m n^2 -> m0 l0 n^2
    return x


BASELINE_VARIANTS = {"baseline, IPOPT defaults": {},
                     "baseline, package IPOPT options":
                         {k: v for k, v in DEFAULT_OPTIONS.items() if k.startswith("ipopt.")}}
PACKAGE_CASES = {"tetherplan, check_points = 0": {"check_points": 0},
                 "tetherplan, check_points = 0, compiled": {"check_points": 0, "codegen": True},
                 "tetherplan, defaults": {}, "tetherplan, defaults, compiled": {"codegen": True}}


def baseline_rows(n: int, repeats: int, variants: tuple[str, ...] = tuple(BASELINE_VARIANTS)
                  ) -> list[dict[str, object]]:
    """The baseline on ``n`` intervals, per IPOPT option set of :data:`BASELINE_VARIANTS`."""
    rows = []
    for variant in variants:
        extra = BASELINE_VARIANTS[variant]
        t0 = time.perf_counter()
        nlp, bounds, idx = build(n)
        opts = {"ipopt.tol": 1e-8, "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                "ipopt.linear_solver": "mumps", **extra}
        solver = ca.nlpsol("baseline", "ipopt", nlp, opts)
        build_s = time.perf_counter() - t0
        x0 = np.clip(converted_guess(n, idx, nlp["x"].numel()), bounds["lbx"], bounds["ubx"])
        times, res = [], {}
        for _ in range(repeats):  # the solver call alone, as the package's solve_time_s
            t0 = time.perf_counter()
            res = solver(x0=x0, **bounds)
            times.append(time.perf_counter() - t0)
        stats = solver.stats()
        rows.append({"case": variant, "N": n, "vars": nlp["x"].numel(), "cons": nlp["g"].numel(),
                     "build_s": build_s, "times": times, "iter": stats["iter_count"],
                     "objective": float(res["f"]), "status": stats["return_status"]})
    return rows


def package_rows(n: int, repeats: int, cases: tuple[str, ...] = tuple(PACKAGE_CASES)
                 ) -> list[dict[str, object]]:
    """``tetherplan``'s solve of the benchmark per case of :data:`PACKAGE_CASES`: tension limits
    at the collocation points only (the baseline's constraints) and the defaults."""
    defaults = load_problem("bench-planar-deploy")
    rows = []
    for case in cases:
        kw = PACKAGE_CASES[case]
        # The baseline's constraints: the plain floor at the collocation points (no tension margin).
        problem = plain_floor(defaults) if kw.get("check_points") == 0 else defaults
        if kw.get("codegen"):  # compile (or load) the layout's library outside the timed build
            prepare(problem, intervals=2, **kw)
        prep = prepare(problem, intervals=n, **kw)
        tr = prep.transcription
        guess = simulated_guess(tr, prep.initial)
        sols = [run(prep, guess) for _ in range(repeats)]
        sol = sols[-1]
        rows.append({"case": case, "N": n, "vars": tr.nw, "cons": tr.ng, "build_s": prep.build_time_s,
                     "times": [s.solve_time_s for s in sols], "iter": sol.iterations,
                     "objective": sol.objective, "status": sol.status})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--intervals", type=int, nargs="+", default=[40, 160])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {machine_summary()}")
    print("| case | N | vars | cons | build_s | median_s | min_s | max_s | iter | objective | status |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.intervals:
        for row in baseline_rows(n, args.repeats) + package_rows(n, args.repeats):
            t = row["times"]
            print(f"| {row['case']} | {n} | {row['vars']} | {row['cons']} | {row['build_s']:.2f} | "
                  f"{statistics.median(t):.3f} | {min(t):.3f} | {max(t):.3f} | {row['iter']} | "
                  f"{row['objective']:.10f} | {row['status']} |", flush=True)


if __name__ == "__main__":
    main()
