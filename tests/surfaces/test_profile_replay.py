"""Independent re-simulation of exported plans from profile.csv and summary.json alone.

Written from docs/model.md (sections 2 to 5) and docs/outputs.md only, with plain NumPy and
SciPy (the planner is used only to produce a fresh results folder through the command line):
the reel profiles are rebuilt by quintic Hermite interpolation of (l, ldot, lddot) through the
rows, the relative and CM equations of docs/model.md section 4 are integrated from the first
row's state with the tensions of A T = b, and the tensions at the rows, the fine-grid minimum
tension and the satellite positions are compared with the file. This is how an exported plan
is checked.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = sorted(p.parent for p in (ROOT / "results").glob("*/profile.csv"))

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

    def __init__(self, summary: dict) -> None:
        self.m = np.array(summary["masses_kg"], float)
        self.edges = [(a - 1, b - 1) for a, b in summary["tethers"]]
        self.n = summary["units"]["n_radps"]
        self.LH = summary["units"]["L_H_m"]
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
        y = sol.y[:, -1]
    return {"T": T_rows, "r": r_rows, "T_fine_min": np.array(T_fine_min)}


def check_folder(folder: Path) -> None:
    cols, summary = read_profile(folder)
    assert summary["status"] == "optimal"
    model = Model(summary)
    out = replay(cols, model)
    floor = summary["tension_min_N"]
    T_file = np.stack([cols[f"T{k}_N"] for k in range(1, model.K + 1)], axis=1)
    assert np.max(np.abs(out["T"] - T_file)) <= TENSION_TOL * floor
    assert float(out["T_fine_min"]) >= (1.0 - FLOOR_MARGIN) * floor
    r_file = np.stack([np.stack([cols[f"{a}{i}_m"] for a in "xyz"], axis=1)
                       for i in range(1, model.S + 1)], axis=2)
    size = float(np.max(np.abs(r_file)))
    assert np.max(np.abs(out["r"] - r_file)) <= POSITION_TOL * size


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


@pytest.mark.slow
@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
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
