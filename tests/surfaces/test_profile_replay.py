"""Independent re-simulation of exported plans from profile.csv and summary.json alone.

Written from docs/model.md (sections 2 to 5) and docs/outputs.md only, with plain NumPy and
SciPy (the planner is used only to produce a fresh results folder through the command line):
the reel profiles are rebuilt by quintic Hermite interpolation of (l, ldot, lddot) through the
rows, the relative and CM equations of docs/model.md section 4 are integrated from the first
row's state with the tensions of A T = b, and the tensions at the rows, the fine-grid minimum
tension, the satellite positions and the CM are compared with the file. The other columns are
recomputed from the file's own positions and velocities (lengths, length rates, tilt, spin,
velocities against the derivatives of the positions, station keeping against its delta-v).
This is how an exported plan is checked.

Nothing is taken from the ``summary.json`` under test but the tether pairs (checked against the
documented order) and the delta-v it reports: the physical constants come from their published
sources (below) and the masses and the floor from the problem file the plan solves.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly, CubicSpline

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = sorted(p.parent for p in (ROOT / "results").glob("*/profile.csv"))
FAST = "reshape"
"""The committed folder replayed in the fast tier (halo orbit, station keeping, unequal sides, 1 s)."""

SIDEREAL_YEAR_S = 365.256363004 * 86400.0
"""Sidereal year (J2000), The Astronomical Almanac (USNO/HMNAO), section K: 365.256 363 004 days."""

MU_EARTH_M3PS2 = 3.986004418e14
"""Geocentric gravitational constant GM_E (TT-compatible), IERS Conventions (2010), table 1.1."""

N_RADPS = 2.0 * math.pi / SIDEREAL_YEAR_S
"""Mean motion of the Hill frame (docs/model.md section 2)."""

L_H_M = (MU_EARTH_M3PS2 / N_RADPS**2) ** (1.0 / 3.0)
"""Hill length unit (GM_E / n^2)^(1/3) (docs/model.md section 2)."""

TRIANGLE_TETHERS = [[2, 3], [3, 1], [1, 2]]
"""Tether k of a triangle joins the two satellites other than k (docs/model.md section 5)."""

TENSION_TOL = 1e-3
"""Tensions must match to 1e-3 of the floor (the plan is rebuilt from profile.csv alone, docs/outputs.md)."""

FLOOR_MARGIN = 1e-3
"""The fine-grid minimum tension may be 0.1 % below the floor (docs/model.md, section 13)."""

POSITION_TOL = 1e-6
"""Satellite positions must agree to 1e-6 of the formation size: both integrations start from
the same 17-digit state with the same reel polynomials (quintic Hermite is exact for the
degree d + 1 <= 5 length polynomials of a Radau plan) at rtol 1e-10, so only integrator error
(~1e-10 per unit time, a few hundred steps) separates them; a wrong model term (a missing
Coriolis or gravity-gradient term, a wrong tension) moves the satellites by far more."""


# --------------------------------------------------------------------------- file reading
def read_profile(folder: Path) -> tuple[dict[str, np.ndarray], dict]:
    lines = (folder / "profile.csv").read_text().splitlines()
    header = lines[0].split(",")
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    cols = {name: table[:, i] for i, name in enumerate(header)}
    return cols, json.loads((folder / "summary.json").read_text())


# ------------------------------------------------------------- model (docs/model.md, sections 3 to 5)
def grad_phi(R: np.ndarray) -> np.ndarray:
    x, y, z = R
    r3 = np.linalg.norm(R) ** 3
    return np.array([3 * x - x / r3, -y / r3, -z - z / r3])


def hessian_phi(R: np.ndarray) -> np.ndarray:
    """G(R) for R of shape (N, 3): (N, 3, 3)."""
    r = np.linalg.norm(R, axis=-1)[:, None, None]
    return np.diag([3.0, 0.0, -1.0]) + (3 * R[:, :, None] * R[:, None, :] - r**2 * np.eye(3)) / r**5


def d3phi_aa(R: np.ndarray, a: np.ndarray) -> np.ndarray:
    """D3Phi(R)[a, a] of the 1/|R| term (the quadratic terms have no third derivative); (N, 3)."""
    r = np.linalg.norm(R, axis=-1)[:, None]
    Ra = np.sum(R * a, axis=-1)[:, None]
    aa = np.sum(a * a, axis=-1)[:, None]
    return -15 * R * Ra**2 / r**7 + 3 * (2 * a * Ra + R * aa) / r**5


class Model:
    """Formation of the summary: masses, tethers, units; r in m, time in Hill units (1/n).

    Arrays carry a leading sample axis: R (N, 3), r and v (N, 3, S), reel values (N, K).
    """

    def __init__(self, problem: dict) -> None:
        self.m = np.array(problem["formation"]["masses_kg"], float)
        self.edges = [(a - 1, b - 1) for a, b in TRIANGLE_TETHERS]
        self.n = N_RADPS
        self.LH = L_H_M
        self.S, self.K = self.m.size, len(self.edges)

    def free(self, R: np.ndarray, r: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Free relative accelerations f (N, 3, S) in m per Hill time^2 and a_couple (N, 3) in Hill units."""
        G = hessian_phi(R)
        q = np.stack([d3phi_aa(R, r[:, :, i] / self.LH) for i in range(self.S)], axis=2)
        qbar = q @ self.m / self.m.sum()
        c = 0.5 * self.LH * (q - qbar[:, :, None])
        cor = np.stack([2 * v[:, 1], -2 * v[:, 0], np.zeros_like(v[:, 0])], axis=1)
        return G @ r + cor + c, 0.5 * qbar

    def directions(self, r: np.ndarray) -> list[np.ndarray]:
        return [(r[:, :, b] - r[:, :, a]) / np.linalg.norm(r[:, :, b] - r[:, :, a], axis=1)[:, None]
                for a, b in self.edges]

    def tensions(self, R, r, v, l, ld, ldd) -> np.ndarray:
        """T (N, K) in kg m n^2 from A T = b (docs/model.md, section 5)."""
        f, _ = self.free(R, r, v)
        N = R.shape[0]
        A = np.zeros((N, self.K, self.K))
        b = np.zeros((N, self.K))
        e = self.directions(r)
        for k, (a, bb) in enumerate(self.edges):
            d = r[:, :, bb] - r[:, :, a]
            for j, (aj, bj) in enumerate(self.edges):
                # tension j pulls aj towards bj (+e_j) and bj towards aj (-e_j)
                acc_b = ((bb == aj) - (bb == bj)) / self.m[bb]
                acc_a = ((a == aj) - (a == bj)) / self.m[a]
                A[:, k, j] = np.sum(d * e[j], axis=1) * (acc_b - acc_a)
            dv = v[:, :, bb] - v[:, :, a]
            b[:, k] = (l[:, k] * ldd[:, k] + ld[:, k] ** 2 - np.sum(dv * dv, axis=1)
                       - np.sum(d * (f[:, :, bb] - f[:, :, a]), axis=1))
        return np.linalg.solve(A, b[:, :, None])[:, :, 0]

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(R, V, r, v) from states y of shape (n, N)."""
        S, N = self.S, y.shape[1]
        r = y[6:6 + 3 * S].T.reshape(N, S, 3).transpose(0, 2, 1)
        v = y[6 + 3 * S:].T.reshape(N, S, 3).transpose(0, 2, 1)
        return y[0:3].T, y[3:6].T, r, v

    def rhs(self, y: np.ndarray, reel: tuple, usk: np.ndarray) -> np.ndarray:
        R, V, r, v = self.unpack(y[:, None])
        T = self.tensions(R, r, v, *(x[None, :] for x in reel))[0]
        f, a_couple = self.free(R, r, v)
        acc = f[0].copy()
        for k, ((a, b), e) in enumerate(zip(self.edges, self.directions(r), strict=True)):
            acc[:, a] += T[k] * e[0] / self.m[a]
            acc[:, b] -= T[k] * e[0] / self.m[b]
        cm = grad_phi(R[0]) + np.array([2 * V[0, 1], -2 * V[0, 0], 0.0]) + a_couple[0] + usk
        return np.concatenate([V[0], cm, v[0].T.ravel(), acc.T.ravel()])


# --------------------------------------------------------------------------- replay
def segments(t: np.ndarray) -> list[tuple[int, int]]:
    """Row ranges [i, j] between repeated times (a repeated time closes one range and opens the next)."""
    cuts = [0, *[i + 1 for i in range(t.size - 1) if t[i + 1] == t[i]], t.size]
    return [(a, b - 1) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def replay(cols: dict[str, np.ndarray], model: Model, fine: int = 10) -> dict[str, np.ndarray]:
    n, LH, S, K = model.n, model.LH, model.S, model.K
    th = cols["t_s"] * n
    reel = [(cols[f"l{k}_m"], cols[f"ldot{k}_mps"] / n, cols[f"lddot{k}_mps2"] / n**2)
            for k in range(1, K + 1)]
    usk = np.stack([cols[f"usk_{a}_mps2"] for a in "xyz"], axis=1) / (LH * n**2)
    y = np.concatenate([cols["cm_x_km"][:1], cols["cm_y_km"][:1], cols["cm_z_km"][:1]]) * 1e3 / LH
    y = np.concatenate([y, np.array([cols[f"cm_v{a}_kmps"][0] for a in "xyz"]) * 1e3 / (LH * n)])
    y = np.concatenate([y, *[[cols[f"{a}{i}_m"][0] for a in "xyz"] for i in range(1, S + 1)],
                        *[[cols[f"v{a}{i}_mps"][0] / n for a in "xyz"] for i in range(1, S + 1)]])
    T_rows = np.zeros((th.size, K))
    r_rows = np.zeros((th.size, 3, S))
    R_rows = np.zeros((th.size, 3))
    T_fine_min = np.inf
    for i0, i1 in segments(th):
        ts = th[i0:i1 + 1]
        polys = [BPoly.from_derivatives(ts, np.stack([L[i0:i1 + 1], Ld[i0:i1 + 1], Ldd[i0:i1 + 1]], axis=1))
                 for L, Ld, Ldd in reel]
        u_seg = usk[i0:i1 + 1]

        def profile(t: np.ndarray, polys=polys) -> tuple:
            return tuple(np.stack([p(t, nu) for p in polys], axis=-1) for nu in (0, 1, 2))

        def fun(t: float, yy: np.ndarray, ts=ts, u_seg=u_seg, profile=profile) -> np.ndarray:
            u = np.array([np.interp(t, ts, u_seg[:, j]) for j in range(3)])
            return model.rhs(yy, profile(t), u)

        scale = np.concatenate([np.ones(6), np.full(3 * S, 1e3), np.full(3 * S, 1e4)])
        sol = solve_ivp(fun, (ts[0], ts[-1]), y, method="DOP853", rtol=1e-10, atol=1e-10 * scale,
                        dense_output=True)
        assert sol.success, sol.message
        grid = np.unique(np.concatenate([ts, np.linspace(ts[0], ts[-1], fine * ts.size)]))
        R, _, r, v = model.unpack(sol.sol(grid))
        T_fine_min = min(T_fine_min, float(np.min(model.tensions(R, r, v, *profile(grid))) * n**2))
        R, _, r, v = model.unpack(sol.sol(ts))
        T_rows[i0:i1 + 1] = model.tensions(R, r, v, *profile(ts)) * n**2
        r_rows[i0:i1 + 1] = r
        R_rows[i0:i1 + 1] = R
        y = sol.y[:, -1]
    return {"T": T_rows, "r": r_rows, "R": R_rows, "T_fine_min": np.array(T_fine_min)}


def problem_file(summary: dict) -> dict:
    """The problem file the plan solves (problems/<name>.toml), read with tomllib."""
    return tomllib.loads((ROOT / "problems" / f"{summary['problem']}.toml").read_text())


def check_folder(folder: Path) -> None:
    cols, summary = read_profile(folder)
    assert summary["status"] == "optimal"
    problem = problem_file(summary)
    assert summary["tethers"] == TRIANGLE_TETHERS
    model = Model(problem)
    out = replay(cols, model)
    floor = problem["bounds"]["tension_min_N"]
    T_file = np.stack([cols[f"T{k}_N"] for k in range(1, model.K + 1)], axis=1)
    assert np.max(np.abs(out["T"] - T_file)) <= TENSION_TOL * floor
    assert float(out["T_fine_min"]) >= (1.0 - FLOOR_MARGIN) * floor
    r_file = np.stack([np.stack([cols[f"{a}{i}_m"] for a in "xyz"], axis=1)
                       for i in range(1, model.S + 1)], axis=2)
    size = float(np.max(np.abs(r_file)))
    assert np.max(np.abs(out["r"] - r_file)) <= POSITION_TOL * size
    # The CM: the replay integrates it from the first row with the file's u_sk; CM_TOL of |R|.
    R_file = np.stack([cols[f"cm_{a}_km"] for a in "xyz"], axis=1) * 1e3 / model.LH
    R_size = float(np.max(np.linalg.norm(R_file, axis=1)))
    assert np.max(np.linalg.norm(out["R"] - R_file, axis=1)) <= CM_TOL * R_size
    check_columns(cols, summary, model)


CM_TOL = 1e-8
"""The replayed CM must match the file's to 1e-8 of its distance from the Earth (15 m near L2):
both integrate the same ballistic orbit at rtol 1e-10 (the station keeping of the named plans is
below 1e-13 m/s^2); m/s written as km/s moves it by 1e3 of the orbit's speed."""

DERIVATIVE_TOL = 1e-3
"""Velocity columns against the derivative of a cubic spline through the position rows (within
each interval, 12 rows), relative to the largest speed: the spline's error ~ (h w)^4 / 384 is far
below it; a wrong unit (1e3) or sign fails it."""


def _spline_derivative(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """d x / d t by a cubic spline through the rows of each segment (rows with repeated times split)."""
    out = np.zeros_like(x)
    for i0, i1 in segments(t):
        out[i0:i1 + 1] = CubicSpline(t[i0:i1 + 1], x[i0:i1 + 1], axis=0)(t[i0:i1 + 1], 1)
    return out


def check_columns(cols: dict[str, np.ndarray], summary: dict, model: Model) -> None:
    """Every other column from the file's own positions and velocities (docs/outputs.md)."""
    S = model.S
    t = cols["t_s"]
    assert np.all(np.diff(t) >= 0.0) and t[0] == 0.0
    assert set(np.unique(cols["node"])) <= {0.0, 1.0} and cols["node"][0] == 1.0
    r = np.stack([np.stack([cols[f"{a}{i}_m"] for a in "xyz"], axis=1) for i in range(1, S + 1)], axis=2)
    v = np.stack([np.stack([cols[f"v{a}{i}_mps"] for a in "xyz"], axis=1) for i in range(1, S + 1)], axis=2)
    R = np.stack([cols[f"cm_{a}_km"] for a in "xyz"], axis=1)
    V = np.stack([cols[f"cm_v{a}_kmps"] for a in "xyz"], axis=1)
    # Velocities are the time derivatives of the positions (Hill-frame components).
    # A CM held at L2 moves by ~1e-15 of its distance, the file's 17-digit resolution: the
    # derivative then carries round-off of 10 ulp of the position per row spacing.
    dt = float(np.min(np.diff(t)[np.diff(t) > 0.0]))
    for pos, vel in ((r, v), (R, V)):
        speed = float(np.max(np.abs(vel)))
        resolution = 10.0 * np.finfo(float).eps * float(np.max(np.abs(pos))) / dt
        err = np.max(np.abs(_spline_derivative(t, pos - pos[0]) - vel))
        assert err <= DERIVATIVE_TOL * speed + resolution
    # Tethers: length = distance (the constraint drift is below 1e-8), rate = its derivative.
    for k, (a, b) in enumerate(model.edges, start=1):
        d, dv = r[:, :, b] - r[:, :, a], v[:, :, b] - v[:, :, a]
        dist = np.linalg.norm(d, axis=1)
        assert np.max(np.abs(cols[f"l{k}_m"] - dist)) <= 1e-8 * float(np.max(dist))
        rate = np.sum(d * dv, axis=1) / dist
        assert np.max(np.abs(cols[f"ldot{k}_mps"] - rate)) <= 1e-6 * float(np.max(np.abs(dv))) + 1e-15
    # Tilt: the angle of the normal (r2 - r1) x (r3 - r1) from +z.
    normal = np.cross(r[:, :, 1] - r[:, :, 0], r[:, :, 2] - r[:, :, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    assert np.max(np.abs(cols["tilt_deg"] - np.degrees(np.arccos(np.clip(normal[:, 2], -1, 1))))) <= 1e-9
    # Spin: n . h / (n . I n), h = sum m_i r_i x (v_i + n_H z x r_i), the inertial velocity
    # relative to the CM (the Hill frame turns at n_H about +z).
    z = np.array([0.0, 0.0, 1.0])
    h = sum(model.m[i] * np.cross(r[:, :, i], v[:, :, i] + N_RADPS * np.cross(z, r[:, :, i]))
            for i in range(S))
    inertia = sum(model.m[i] * (np.sum(r[:, :, i] ** 2, axis=1) - np.sum(normal * r[:, :, i], axis=1) ** 2)
                  for i in range(S))
    spin = np.sum(normal * h, axis=1) / inertia
    assert np.max(np.abs(cols["spin_radps"] - spin)) <= 1e-9 * float(np.max(np.abs(spin)))
    # Station keeping: int |u_sk| dt by the trapezoid rule over the rows against the summary's
    # delta-v (Gauss-Legendre on the control polynomials): 2 % (rows 1/10 of an interval apart).
    usk = np.linalg.norm(np.stack([cols[f"usk_{a}_mps2"] for a in "xyz"], axis=1), axis=1)
    dv = float(np.sum(0.5 * (usk[1:] + usk[:-1]) * np.diff(t)))
    assert dv == pytest.approx(summary["station_keeping_delta_v_mps"], rel=2e-2, abs=1e-30)


@pytest.fixture(scope="module")
def fresh(fresh_reshape: tuple[Path, str]) -> Path:
    """A results folder written now by the command line (reshape on a coarse mesh, tests/conftest.py)."""
    return fresh_reshape[0]


@pytest.mark.slow
def test_fresh_profile_replays(fresh: Path) -> None:
    check_folder(fresh)


def test_hermite_rebuild_is_exact_for_a_quartic() -> None:
    # A Radau-3 plan has quartic lengths per interval; a quintic Hermite through any rows reproduces them.
    c = np.array([0.3, -1.2, 0.7, 2.0, 1000.0])
    t = np.linspace(0.0, 1.0, 7)
    p = np.poly1d(c)
    bp = BPoly.from_derivatives(t, np.stack([p(t), p.deriv(1)(t), p.deriv(2)(t)], axis=1))
    s = np.linspace(0.0, 1.0, 101)
    # 1e-12 relative: round-off of the Bernstein evaluation only.
    assert np.max(np.abs(bp(s, 2) - p.deriv(2)(s))) < 1e-12 * 1000.0


def test_constants_from_their_sources() -> None:
    # docs/model.md section 2, to the digits given there: n = 1.9909866e-7 rad/s, L_H = 2.158409e9 m.
    assert N_RADPS == pytest.approx(1.9909866e-7, rel=1e-7)
    assert L_H_M == pytest.approx(2.158409e9, rel=1e-6)


def test_one_committed_profile_replays() -> None:
    check_folder(ROOT / "results" / FAST)


def test_the_writer_exports_what_the_replay_finds(tmp_path: Path) -> None:
    # The same committed plan exported again by the current writer (no solve: its solution and a
    # fresh verification), so a unit or column error of the export fails the fast tier.
    from planner.problem.files import load_problem
    from planner.solving.solution import Solution
    from planner.solving.verify import solution_kkt, verify
    from planner.surfaces.export import write_results

    problem = load_problem(FAST)
    sol = Solution.load(ROOT / "results" / FAST / "solution.npz")
    ver = verify(problem, sol)
    write_results(tmp_path, problem, sol, ver, solution_kkt(problem, sol), wall_time_s=1.0, figures=False)
    check_folder(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("folder", [p for p in COMMITTED if p.name != FAST],
                         ids=[p.name for p in COMMITTED if p.name != FAST])
def test_committed_profile_replays(folder: Path) -> None:
    check_folder(folder)


@pytest.mark.slow
def test_a_tampered_profile_is_caught(fresh: Path, tmp_path: Path) -> None:
    # Tensions off by 1 % of the floor on one column must fail the 1e-3 tension check.
    lines = (fresh / "profile.csv").read_text().splitlines()
    header = lines[0].split(",")
    k = header.index("T1_N")
    floor = json.loads((fresh / "summary.json").read_text())["tension_min_N"]
    rows = []
    for line in lines[1:]:
        values = line.split(",")
        values[k] = repr(float(values[k]) + 0.01 * floor)
        rows.append(",".join(values))
    (tmp_path / "profile.csv").write_text("\n".join([lines[0], *rows]) + "\n")
    (tmp_path / "summary.json").write_text((fresh / "summary.json").read_text())
    with pytest.raises(AssertionError):
        check_folder(tmp_path)
