"""Figures of a solve, drawn from ``solution.npz`` and ``summary.json`` alone.

- ``reels.png``: length (m), length rate (m/s) and reel acceleration (m/s^2) of each tether;
- ``tensions.png``: tensions (N) with the floor (and ceiling) as lines, collocation points marked;
- ``attitude.png``: libration and tilt (deg), inertial spin rate (rad/s, and multiples of n on a
  secondary axis);
- ``cm_path.png``: the CM path about L2 in the xy, xz and yz planes (km), the reference dashed.

Every title names the problem and has a second line (:func:`planner.surfaces.captions.caption`)
with the reference orbit and its phase at the start and the tension margin (minimum tension
over the floor: the replay's, else the plotted collocation polynomials').

The curves are the collocation polynomials of the solution on a grid of
:data:`SAMPLES_PER_INTERVAL` points per mesh interval; the derived quantities come from
:mod:`planner.physics.derived`. Matplotlib runs on the Agg backend; each PNG is written
atomically. :func:`warm_up` pays matplotlib's first-figure costs in advance (a figure process
calls it while the solve runs, :mod:`planner.surfaces.figure_process`).
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.physics.constants import SECONDS_PER_DAY, Units  # noqa: E402
from planner.physics.derived import DerivedQuantities, derived_quantities  # noqa: E402
from planner.physics.formation import Formation, TetherGraph  # noqa: E402
from planner.physics.hill import L2_X  # noqa: E402
from planner.solving.solution import Solution  # noqa: E402
from planner.solving.verify import fine_grid  # noqa: E402
from planner.surfaces.atomic import atomic_path  # noqa: E402
from planner.surfaces.captions import add_spin_axis, caption  # noqa: E402
from planner.surfaces.figure_files import FIGURES  # noqa: E402

SAMPLES_PER_INTERVAL = 10
"""Plot samples per mesh interval: eleven points on each cubic piece, both ends included (the curves
look the same as with twenty; the figures of deploy cost 1.12 s of CPU instead of 1.35 s)."""

TITLE_HEIGHT_IN = 0.75
"""Room above the axes for the two-line title, inches."""


class Curves:
    """The solution's polynomials sampled for plotting (SI and named units)."""

    def __init__(self, solution: Solution, data: dict[str, Any]) -> None:
        u = data["units"]
        self.units = Units(n_radps=float(u["n_radps"]), mu_m3ps2=float(u["mu_E_m3ps2"]))
        S, K = solution.n_sat, solution.n_teth
        tethers = tuple((int(a) - 1, int(b) - 1) for a, b in data["tethers"])
        self.formation = Formation(tuple(data["masses_kg"]), TetherGraph(S, tethers), self.units)
        t, _ = fine_grid(solution.breaks_hill, SAMPLES_PER_INTERVAL)
        n = solution.n_radps
        X = solution.state_at(t)
        span_s = float(solution.breaks_hill[-1]) / n
        unit_s, self.time_label = (SECONDS_PER_DAY, "time (days)") if span_s > 2 * SECONDS_PER_DAY \
            else (3600.0, "time (hours)")
        self.times = t / n / unit_s
        self.length = X[:, 6 * S:6 * S + K]
        self.rate = X[:, 6 * S + K:6 * S + 2 * K] * n
        self.accel = solution.control_at(t)[:, :K] * n**2
        self.tension = solution.tension_at(t) * n**2
        self.node_times = solution.t_hill[:, 1:].ravel() / n / unit_s
        self.node_tension = solution.tension_N.reshape(-1, K)
        r = X[:, 0:3 * S].reshape(-1, S, 3).transpose(0, 2, 1)
        v = X[:, 3 * S:6 * S].reshape(-1, S, 3).transpose(0, 2, 1)
        cm_nodes = solution.cm_hill.reshape(-1, 6)
        t_nodes = solution.t_hill.ravel()
        R = np.column_stack([np.interp(t, t_nodes, cm_nodes[:, j]) for j in range(3)])
        V = np.column_stack([np.interp(t, t_nodes, cm_nodes[:, j]) for j in range(3, 6)])
        self.derived: DerivedQuantities = derived_quantities(self.formation, t, R, V, r, v, self.length)
        self.cm_km = (cm_nodes[:, 0:3] - np.array([L2_X, 0.0, 0.0])) * self.units.length_m / 1e3
        self.ref_km = (solution.R_ref.reshape(-1, 6)[:, 0:3] - np.array([L2_X, 0.0, 0.0])) \
            * self.units.length_m / 1e3


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.subplots_adjust(top=1.0 - TITLE_HEIGHT_IN / fig.get_figheight())
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _title(fig: plt.Figure, c: Curves, data: dict[str, Any], what: str) -> None:
    tensions = c.tension[np.isfinite(c.tension)]
    fallback = float(np.min(tensions)) if tensions.size else None
    fig.suptitle(f"{data['problem']}: {what} ({data['status']})\n{caption(data, fallback)}", fontsize=9.5)


def reels_figure(c: Curves, data: dict[str, Any], path: Path) -> Path:
    """Length, length rate and reel acceleration of every tether."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    for k in range(c.length.shape[1]):
        label = f"tether {k + 1}"
        axes[0].plot(c.times, c.length[:, k], label=label)
        axes[1].plot(c.times, c.rate[:, k], label=label)
        axes[2].plot(c.times, c.accel[:, k], label=label)
    rate_max = data["parameters"]["bounds"].get("rate_max_mps")
    if rate_max is not None:
        for sign in (1, -1):
            axes[1].axhline(sign * rate_max, color="k", ls=":", lw=1,
                            label="rate limit" if sign > 0 else None)
    axes[0].set_ylabel("length l (m)")
    axes[1].set_ylabel("rate dl/dt (m/s)")
    axes[2].set_ylabel("acceleration d2l/dt2 (m/s$^2$)")
    axes[2].set_xlabel(c.time_label)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].legend(loc="best", fontsize=8)
    _title(fig, c, data, "reel profiles")
    return _save(fig, path)


def tensions_figure(c: Curves, data: dict[str, Any], path: Path) -> Path:
    """Tensions with the floor (and ceiling); log scale when they span more than a decade above it."""
    fig, ax = plt.subplots(figsize=(8, 5))
    for k in range(c.tension.shape[1]):
        (line,) = ax.plot(c.times, c.tension[:, k], label=f"T{k + 1}")
        ax.plot(c.node_times, c.node_tension[:, k], ".", color=line.get_color(), ms=3)
    floor = data["tension_min_N"]
    ax.axhline(floor, color="r", ls="--", lw=1.5, label=f"floor {floor:.3g} N")
    if data.get("tension_max_N") is not None:
        ceiling = data["tension_max_N"]
        ax.axhline(ceiling, color="m", ls="--", lw=1.5, label=f"ceiling {ceiling:.3g} N")
    if np.nanmax(c.tension) > 10.0 * floor > 0.0:
        ax.set_yscale("log")
        ax.set_ylim(bottom=0.5 * min(floor, float(np.nanmin(c.tension[c.tension > 0], initial=floor))))
    ax.set_xlabel(c.time_label)
    ax.set_ylabel("tension (N)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=8)
    _title(fig, c, data, "tether tensions (dots: collocation points)")
    return _save(fig, path)


def attitude_figure(c: Curves, data: dict[str, Any], path: Path) -> Path:
    """Libration about the inertial reference normal, tilt from +z, and the inertial spin rate."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    axes[0].plot(c.times, c.derived.libration_deg, label="libration (from the initial normal, inertial)")
    axes[0].plot(c.times, c.derived.tilt_deg, label="tilt from ecliptic normal +z")
    axes[0].set_ylabel("angle (deg)")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].plot(c.times, c.derived.spin_radps)
    axes[1].set_ylabel("inertial spin rate (rad/s)")
    add_spin_axis(axes[1], c.units.n_radps)
    axes[1].set_xlabel(c.time_label)
    for ax in axes:
        ax.grid(alpha=0.3)
    _title(fig, c, data, "libration and spin")
    return _save(fig, path)


def cm_figure(c: Curves, data: dict[str, Any], path: Path) -> Path:
    """The CM path about L2 in the three coordinate planes of the Hill frame."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5))
    big = float(np.max(np.abs(c.cm_km), initial=0.0)) > 2e4
    scale, unit = (1e3, "10$^3$ km") if big else (1.0, "km")
    cm, ref = c.cm_km / scale, c.ref_km / scale
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2), (1, 2)), strict=True):
        ax.plot(ref[:, i], ref[:, j], "k--", lw=1, label="reference")
        ax.plot(cm[:, i], cm[:, j], lw=1.5, label="CM")
        ax.plot(cm[0, i], cm[0, j], "go", ms=5, label="start")
        ax.plot(0.0, 0.0, "k+", ms=10, label="L2")
        names = "xyz"
        ax.set_xlabel(f"{names[i]} - x_L2 ({unit})" if i == 0 else f"{names[i]} ({unit})")
        ax.set_ylabel(f"{names[j]} ({unit})")
        ax.grid(alpha=0.3)
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend(loc="best", fontsize=8)
    _title(fig, c, data, "CM path about L2 (Hill frame)")
    fig.subplots_adjust(left=0.06, right=0.98, wspace=0.3)
    return _save(fig, path)


def warm_up() -> None:
    """Draw and encode a small throw-away figure with the elements of the real ones.

    The first figure of a process pays once for what later figures reuse: loading the font,
    building the mathtext parser, the legend, log-scale and secondary-axis machinery and the PNG
    encoder (about 0.05 s of CPU of the ~0.55 s the four figures of a small solve cost). Nothing is
    written and nothing drawn later changes: the figures come out byte for byte the same.
    """
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(2.0, 2.0))
    axes[0].plot([0.0, 1.0], [1.0, 10.0], label="a")
    axes[0].plot([0.5], [2.0], ".", ms=3)
    axes[0].axhline(1.0, color="k", ls=":", lw=1, label="b")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("m/s$^2$")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].grid(alpha=0.3, which="both")
    axes[1].plot([0.0, 1.0], [0.0, 1.0])
    add_spin_axis(axes[1], 1.0)
    axes[1].set_aspect("equal", adjustable="datalim")
    fig.suptitle("a\nb", fontsize=9.5)
    fig.savefig(io.BytesIO(), format="png", dpi=20)
    plt.close(fig)


def draw_all(folder: str | Path, solution: Solution, data: dict[str, Any]) -> list[Path]:
    """Draw every figure into ``folder`` from a solution and its summary; returns the paths."""
    return draw(folder, Curves(solution, data), data)


def draw(folder: str | Path, curves: Curves, data: dict[str, Any],
         names: Sequence[str] = FIGURES) -> list[Path]:
    """Draw the figures ``names`` (every one by default) of the sampled ``curves`` into ``folder``;
    returns the paths, in the order of :data:`FIGURES`."""
    unknown = sorted(set(names) - set(FIGURES))
    if unknown:
        raise ValueError(f"no such figure: {', '.join(unknown)} (the figures are {', '.join(FIGURES)})")
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    return [_DRAWERS[name](curves, data, out / name) for name in FIGURES if name in names]


_DRAWERS: dict[str, Callable[[Curves, dict[str, Any], Path], Path]] = dict(zip(
    FIGURES, (reels_figure, tensions_figure, attitude_figure, cm_figure), strict=True))
"""The function that draws each of :data:`FIGURES`."""
