"""The result of a collocation solve: grid values, polynomials, multipliers, save/load.

A :class:`Solution` is self-contained: it holds the raw scaled primal ``x``, the multipliers
and bounds of the NLP, the node values in internal units (metres, Hill time, Hill CM units,
tensions in ``kg m n^2``) and the mesh, so it can be reloaded from an ``.npz`` exactly and
used to warm-start another solve. SI views are properties with unit suffixes. The arrays and
metadata of the ``.npz`` are listed in ``docs/outputs.md``.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import PPoly

from planner.errors import InfeasibleError, SolverFailedError
from planner.transcription import radau as co

_ARRAYS = ("breaks_hill", "t_hill", "X", "U", "Z", "R_ref", "x", "lam_g", "lam_x", "lbx", "ubx", "lbg",
           "ubg", "x_scale", "u_scale", "z_scale", "history")


@dataclass(frozen=True, eq=False)
class Solution:
    """A solved (or failed) transcription.

    ``X (N, d+1, nx)`` states at the interval starts and collocation points (layout of
    :mod:`planner.transcription.model`), ``U (N, d, nu)`` controls and
    ``Z (N, d, K)`` tensions at the collocation points, ``t_hill (N, d+1)`` node times,
    ``R_ref (N, d+1, 6)`` the reference CM state at the nodes. ``history`` is
    ``(iterations, 4)``: iteration, objective, inf_pr, inf_du as IPOPT reported them.
    """

    problem: str
    status: str
    solver_status: str
    message: str
    iterations: int
    objective: float
    build_time_s: float
    solve_time_s: float
    degree: int
    n_sat: int
    n_teth: int
    cm_states: bool
    station_keeping: bool
    n_radps: float
    hill_length_m: float
    breaks_hill: np.ndarray
    t_hill: np.ndarray
    X: np.ndarray
    U: np.ndarray
    Z: np.ndarray
    R_ref: np.ndarray
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x_scale: np.ndarray
    u_scale: np.ndarray
    z_scale: np.ndarray
    history: np.ndarray
    kkt: dict[str, float] | None = None
    mesh_history: list[dict[str, object]] | None = None
    """Adaptive refinement passes (:func:`planner.solving.refine.solve_adaptive`), else ``None``."""
    check_points: np.ndarray | None = None
    """Check points per gap between nodes in each interval (``None``: not recorded)."""
    extra_checks: list[np.ndarray] | None = None
    """Further check-point positions of each interval in its unit time (``None``: not recorded)."""
    explicit_starts: bool | None = None
    """Whether every interval start was a variable of its own (the stage form fatrop is given);
    ``None``: not recorded (then not)."""
    reduced_states: bool | None = None
    """Whether the NLP carried the node states in reduced coordinates (``x``, ``lam_g`` and
    ``lam_x`` are in its layout; ``X`` is always the full state); ``None``: not recorded (then
    the full state, as before the reduction existed)."""
    hull_checks: bool | None = None
    """Whether the control polynomials' hull was bounded (``mesh.hull_checks``, or switched on by
    :func:`planner.solving.verified_solve.solve_verified`); ``None``: not recorded (the problem's)."""
    derivatives: str | None = None
    """Where the solver's Jacobian and Hessian came from: ``"compiled"`` (the per-interval
    templates of :mod:`planner.transcription.blocks` compiled to C), ``"templates"`` (the same, not
    compiled) or ``"casadi"`` (CasADi's derivatives of the whole graph); ``None``: not recorded."""
    timings: dict[str, float] | None = None
    """Seconds per stage of the solves that produced this solution (``precheck_s``,
    ``reference_orbit_s``, ``build_s``, ``guess_s``, ``solve_s``, ``kkt_s``; a warm start retried
    from the simulated guess counts both solves); ``None``: not recorded."""

    # ------------------------------------------------------------------ status
    @property
    def ok(self) -> bool:
        """True for a converged optimum."""
        return self.status == "optimal"

    def raise_for_status(self) -> None:
        """Raise :class:`InfeasibleError` or :class:`SolverFailedError` unless optimal."""
        if self.status == "infeasible":
            raise InfeasibleError(self.message)
        if self.status != "optimal":
            raise SolverFailedError(self.message)

    # ------------------------------------------------------------------ grid views
    @property
    def intervals(self) -> int:
        """Number of mesh intervals."""
        return self.breaks_hill.size - 1

    @property
    def t_s(self) -> np.ndarray:
        """Node times ``(N, d+1)`` in seconds."""
        return self.t_hill / self.n_radps

    def _sl(self, name: str) -> slice:
        S, K = self.n_sat, self.n_teth
        return {"r": slice(0, 3 * S), "v": slice(3 * S, 6 * S), "l": slice(6 * S, 6 * S + K),
                "ldot": slice(6 * S + K, 6 * S + 2 * K), "dR": slice(6 * S + 2 * K, 6 * S + 2 * K + 3),
                "dV": slice(6 * S + 2 * K + 3, 6 * S + 2 * K + 6)}[name]

    @property
    def r_m(self) -> np.ndarray:
        """Satellite positions relative to the CM ``(N, d+1, 3, S)``, metres."""
        return np.swapaxes(self.X[..., self._sl("r")].reshape(*self.X.shape[:2], self.n_sat, 3), -1, -2)

    @property
    def v_mps(self) -> np.ndarray:
        """Satellite velocities relative to the CM ``(N, d+1, 3, S)``, m/s."""
        v = self.X[..., self._sl("v")].reshape(*self.X.shape[:2], self.n_sat, 3)
        return np.swapaxes(v, -1, -2) * self.n_radps

    @property
    def length_m(self) -> np.ndarray:
        """Tether lengths ``(N, d+1, K)``, metres."""
        return self.X[..., self._sl("l")]

    @property
    def rate_mps(self) -> np.ndarray:
        """Tether length rates ``(N, d+1, K)``, m/s."""
        return self.X[..., self._sl("ldot")] * self.n_radps

    @property
    def accel_mps2(self) -> np.ndarray:
        """Reel accelerations at the collocation points ``(N, d, K)``, m/s^2."""
        return self.U[..., : self.n_teth] * self.n_radps**2

    @property
    def tension_N(self) -> np.ndarray:
        """Tensions at the collocation points ``(N, d, K)``, newtons."""
        return self.Z * self.n_radps**2

    @property
    def cm_hill(self) -> np.ndarray:
        """CM state ``(N, d+1, 6)`` in Hill units (reference plus deviation)."""
        out = self.R_ref.copy()
        if self.cm_states:
            out[..., 0:3] += self.X[..., self._sl("dR")]
            out[..., 3:6] += self.X[..., self._sl("dV")]
        return out

    @property
    def cm_position_km(self) -> np.ndarray:
        """CM position in the Hill frame ``(N, d+1, 3)``, km."""
        return self.cm_hill[..., 0:3] * self.hill_length_m / 1e3

    @property
    def cm_velocity_kmps(self) -> np.ndarray:
        """CM velocity in the Hill frame ``(N, d+1, 3)``, km/s."""
        return self.cm_hill[..., 3:6] * self.hill_length_m * self.n_radps / 1e3

    @property
    def usk_mps2(self) -> np.ndarray:
        """Station-keeping acceleration ``(N, d, 3)``, m/s^2."""
        return self.usk_hill * self.hill_length_m * self.n_radps**2

    @property
    def usk_hill(self) -> np.ndarray:
        """Station-keeping acceleration ``(N, d, 3)`` in Hill units (zeros without station keeping)."""
        if not self.station_keeping:
            return np.zeros((*self.U.shape[:2], 3))
        return self.U[..., self.n_teth:self.n_teth + 3]

    # ------------------------------------------------------------------ polynomials
    def _locate(self, t_hill: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t_hill, float))
        i = np.clip(np.searchsorted(self.breaks_hill, t, side="right") - 1, 0, self.intervals - 1)
        h = np.diff(self.breaks_hill)[i]
        return i, (t - self.breaks_hill[i]) / h

    def state_at(self, t_hill: float | np.ndarray) -> np.ndarray:
        """The collocation state polynomials at Hill times: ``(len(t), nx)`` internal units."""
        i, s = self._locate(t_hill)
        return np.einsum("km,kmn->kn", co.state_interpolation_matrix(self.degree, s), self.X[i])

    def control_at(self, t_hill: float | np.ndarray) -> np.ndarray:
        """The control polynomials (degree ``d-1`` per interval) at Hill times: ``(len(t), nu)``."""
        return self._colloc_at(self.U, t_hill)

    def tension_at(self, t_hill: float | np.ndarray) -> np.ndarray:
        """Tensions interpolated like the controls (``kg m n^2``): ``(len(t), K)``."""
        return self._colloc_at(self.Z, t_hill)

    def _colloc_at(self, values: np.ndarray, t_hill: float | np.ndarray) -> np.ndarray:
        i, s = self._locate(t_hill)
        return np.einsum("km,kmn->kn", co.control_interpolation_matrix(self.degree, s), values[i])

    def lddot_ppoly(self) -> list[PPoly]:
        """Reel acceleration of each tether as a :class:`PPoly` in Hill time (m per Hill time^2).

        On each interval it is exactly the control interpolating polynomial through the
        collocation values (degree ``d - 1``), so a replay integrates the collocated plan.
        """
        h = np.diff(self.breaks_hill)
        C = co.control_polynomial_coefficients(self.degree)
        out = []
        for k in range(self.n_teth):
            c = C @ self.U[:, :, k].T  # (d, N): coefficients in the unit variable s
            powers = np.arange(self.degree - 1, -1, -1)[:, None]
            out.append(PPoly(c / h[None, :] ** powers, self.breaks_hill))
        return out

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` atomically (a unique temporary name beside it, then a rename).

        Returns its path."""
        path = Path(path)
        meta = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in _ARRAYS}
        if self.check_points is not None:
            meta["check_points"] = np.asarray(self.check_points).tolist()
        if self.extra_checks is not None:
            meta["extra_checks"] = [np.asarray(e).tolist() for e in self.extra_checks]
        arrays: dict[str, Any] = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.npz", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as stream:
                np.savez(stream, meta=np.array(json.dumps(meta)), **arrays)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> Solution:
        """Read a solution written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays: dict[str, Any] = {name: np.array(data[name]) for name in _ARRAYS}
        if meta.get("check_points") is not None:
            meta["check_points"] = np.asarray(meta["check_points"], int)
        if meta.get("extra_checks") is not None:
            meta["extra_checks"] = [np.asarray(e, float) for e in meta["extra_checks"]]
        return cls(**meta, **arrays)
