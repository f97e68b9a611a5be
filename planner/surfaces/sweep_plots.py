"""Figures of a sweep: CM paths overlaid, the stability map with its slack boundary, metric curves.

Every figure is drawn from the stored run records (``OUT/runs/*.json``), never by re-running,
and written atomically (temporary name, then rename). ``pair_differences`` is the measurement
behind the claim that the spin and reel rates barely change the CM path: the largest
``|d_a(t) - d_b(t)|`` between two runs that differ in one parameter only, over the stored
times they share (``d`` the CM deviation from the reference orbit, see
:mod:`planner.studies.sweep_run`).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.problem.reference import reference_orbit  # noqa: E402
from planner.studies.sweep_run import apply_parameters  # noqa: E402
from planner.studies.sweep_spec import SweepSpec  # noqa: E402

Record = dict[str, Any]


def _ok(records: Sequence[Record]) -> list[Record]:
    return [r for r in records if r.get("status") == "ok"]


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def _history(record: Record) -> np.ndarray:
    return np.asarray(record["metrics"]["_cm_dev_m"], float)


def pair_differences(records: Sequence[Record], parameter: str) -> tuple[float, tuple[str, str] | None]:
    """Largest CM difference (m) between runs differing only in ``parameter``, and that pair."""
    best, pair = 0.0, None
    for a, b in itertools.combinations(_ok(records), 2):
        pa, pb = a["parameters"], b["parameters"]
        others = {k for k in pa if k != parameter}
        if pa.get(parameter) == pb.get(parameter) or any(pa[k] != pb[k] for k in others):
            continue
        ha, hb = _history(a), _history(b)
        n = min(len(ha), len(hb))
        diff = float(np.max(np.linalg.norm(ha[:n] - hb[:n], axis=1)))
        if diff > best or pair is None:
            best, pair = diff, (a["run_id"], b["run_id"])
    return best, pair


def cm_overlay(spec: SweepSpec, records: Sequence[Record], path: Path) -> Path:
    """CM paths (Hill frame, km) of every run overlaid, and their deviations from the reference (m)."""
    ok = _ok(records)
    dt = spec.simulate.cm_sample_days
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
    units = spec.problem.units
    for r in ok:
        hist = _history(r)
        t_days = dt * np.arange(len(hist))
        problem = apply_parameters(spec.problem, next(x for x in spec.runs() if x.run_id == r["run_id"]))
        ref = reference_orbit(problem.orbit, units).state(units.days_to_hill(1.0) * t_days)[:, 0:3]
        cm_km = ref * units.length_m / 1e3 + hist / 1e3
        label = ", ".join(f"{k}={v:g}" for k, v in r["parameters"].items())
        ax0.plot(cm_km[:, 0] - units.hill_to_km(ref[0, 0]), cm_km[:, 2], lw=1, label=label)
        ax1.plot(t_days, np.linalg.norm(hist, axis=1), lw=1, label=label)
    ax0.set(xlabel="x - x(0) (km, Hill frame)", ylabel="z (km)", title="CM paths, all runs overlaid")
    ax1.set(xlabel="time (days)", ylabel="|R - R_ref| (m)", title="CM deviation from the reference orbit")
    lines = []
    for name in spec.parameter_names:
        if name == "rtol":
            continue
        diff, pair = pair_differences(ok, name)
        if pair is not None:
            lines.append(f"max CM difference between {name} values: {diff / 1e3:.3e} km "
                         f"({pair[0]} vs {pair[1]})")
    fig.text(0.01, 0.01, "\n".join(lines) or "no pair of runs differs in one parameter only", fontsize=9)
    if len(ok) <= 12:
        ax1.legend(fontsize=7)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return _save(fig, path)


def _grid(records: Sequence[Record], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spin (x) by reel rate (y) array of metric ``key`` (NaN where a run failed)."""
    pts = [(r["metrics"]["spin_rate_n"], r["metrics"]["reel_rate_mps"], r["metrics"][key])
           for r in _ok(records)]
    xs = np.array(sorted({p[0] for p in pts}))
    ys = np.array(sorted({p[1] for p in pts}))
    z = np.full((ys.size, xs.size), np.nan)
    for x, y, v in pts:
        z[np.searchsorted(ys, y), np.searchsorted(xs, x)] = np.nan if v is None else v
    return xs, ys, z


def _slack_grid(records: Sequence[Record]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spin by reel rate: 1 where the run went slack, 0 where it stayed taut, NaN where it failed."""
    pts = [(r["metrics"]["spin_rate_n"], r["metrics"]["reel_rate_mps"],
            float(r["metrics"].get("first_slack_days") is not None)) for r in _ok(records)]
    xs = np.array(sorted({p[0] for p in pts}))
    ys = np.array(sorted({p[1] for p in pts}))
    z = np.full((ys.size, xs.size), np.nan)
    for x, y, v in pts:
        z[np.searchsorted(ys, y), np.searchsorted(xs, x)] = v
    return xs, ys, z


def slack_boundary(records: Sequence[Record]) -> list[tuple[float, float]]:
    """Per reel rate, the spin rate (n) above which every run stayed taut: the midpoint between
    the highest spin that went slack and the next one (the metrics of a slack run stop at its
    slack time, so its minimum tension says nothing about how far it is from the boundary)."""
    xs, ys, z = _slack_grid(records)
    out = []
    for j, y in enumerate(ys):
        slack = np.flatnonzero(z[j] == 1.0)
        if slack.size and slack[-1] + 1 < xs.size and z[j, slack[-1] + 1] == 0.0:
            i = int(slack[-1])
            out.append((float(y), float(0.5 * (xs[i] + xs[i + 1]))))
    return out


def _hatch_slack(ax: Any, records: Sequence[Record]) -> None:
    """Grey hatching over the cells of the runs that went slack (their metrics stop at the slack time)."""
    xs, ys, z = _slack_grid(records)
    if xs.size < 2 or ys.size < 2:
        return
    def edges(c: np.ndarray) -> np.ndarray:
        inner = 0.5 * (c[1:] + c[:-1])
        return np.concatenate([[1.5 * c[0] - 0.5 * c[1]], inner, [1.5 * c[-1] - 0.5 * c[-2]]])

    ex, ey = edges(xs), edges(ys)
    first = True
    for j, i in zip(*np.nonzero(z == 1.0), strict=True):
        label = "slack run (metrics up to its slack time)" if first else None
        ax.add_patch(matplotlib.patches.Rectangle(
            (ex[i], ey[j] * 1e4), ex[i + 1] - ex[i], (ey[j + 1] - ey[j]) * 1e4,
            facecolor=(0.6, 0.6, 0.6, 0.55), edgecolor="0.3", hatch="///", lw=0.0, label=label))
        first = False


def _optimized_points(ax: Any, optimized: Sequence[Record]) -> None:
    """Optimized runs on the map: verified and taut over the window, verified but slack later, or neither."""
    ok = [r["metrics"] for r in _ok(optimized)]
    taut = [m for m in ok if m.get("verified") and m.get("first_slack_days") is None]
    later = [m for m in ok if m.get("verified") and m.get("first_slack_days") is not None]
    bad = [m for m in ok if not m.get("verified")]
    bad += [{k: r["parameters"].get(k) for k in ("spin_rate_n", "reel_rate_mps")}
            for r in optimized if r.get("status") != "ok"]
    styles = ((taut, {"marker": "o", "mec": "b"}, "optimized: verified plan, taut over the window"),
              (later, {"marker": "^", "mec": "darkorange"}, "optimized: verified plan, slack after it"),
              (bad, {"marker": "s", "mec": "m"}, "optimized: no verified optimum"))
    for pts, style, label in styles:
        if pts:
            ax.plot([p["spin_rate_n"] for p in pts], [p["reel_rate_mps"] * 1e4 for p in pts], ls="none",
                    ms=10, mfc="none", mew=1.5, label=label, **style)


def stability_map(records: Sequence[Record], path: Path, optimized: Sequence[Record] = ()) -> Path:
    """Minimum tension and maximum libration over initial spin and reel rate, slack runs hatched grey.

    With ``optimized`` records, their slack boundary is drawn on the same axes.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    xs, ys, tension = _grid(records, "min_tension_N")
    _, _, lib = _grid(records, "max_libration_deg")
    for ax, z, title, cmap in ((axes[0], tension * 1e9, "minimum tension (nN)", "RdYlGn"),
                               (axes[1], lib, "maximum libration (deg)", "viridis")):
        norm = None
        if z is not lib and np.nanmin(z) < 0.0 < np.nanmax(z):
            norm = matplotlib.colors.TwoSlopeNorm(vcenter=0.0)  # slack (red) and taut (green) apart at 0
        mesh = ax.pcolormesh(xs, ys * 1e4, z, shading="nearest", cmap=cmap, norm=norm)
        fig.colorbar(mesh, ax=ax, label=title)
        _hatch_slack(ax, records)
        boundary = slack_boundary(records)
        if boundary:
            ax.plot([b[1] for b in boundary], [b[0] * 1e4 for b in boundary], "k-", lw=2,
                    label="slack boundary (midpoint)")
        if optimized:
            _optimized_points(ax, optimized)
        ax.set(xlabel="initial spin rate (n)", ylabel="mean reel rate (1e-4 m/s)", title=title)
        # Below the axes: inside, it hid the markers of the lowest reel rate.
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def metric_curves(spec: SweepSpec, records: Sequence[Record], path: Path) -> Path:
    """Metrics against the swept parameter with the most values (one curve per value of the others)."""
    x_name = max(spec.axes, key=lambda a: len(a.values)).name
    keys = ("min_tension_N", "max_libration_deg", "cm_dev_reference_max_km", "spin_min_n")
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 4))
    groups: dict[tuple[Any, ...], list[Record]] = {}
    for r in _ok(records):
        rest = tuple((k, v) for k, v in r["parameters"].items() if k != x_name)
        groups.setdefault(rest, []).append(r)
    for rest, runs in groups.items():
        runs = sorted(runs, key=lambda r: r["parameters"][x_name])
        x = [r["parameters"][x_name] for r in runs]
        label = ", ".join(f"{k}={v:g}" for k, v in rest) or None
        for ax, key in zip(axes, keys, strict=True):
            ax.plot(x, [r["metrics"][key] for r in runs], "o-", label=label)
    for ax, key in zip(axes, keys, strict=True):
        ax.set(xlabel=x_name, ylabel=key)
    if len(groups) > 1:
        axes[0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def plot_sweep(spec: SweepSpec, records: Sequence[Record], folder: Path | str) -> list[Path]:
    """The figures that fit the sweep's parameters, written to ``folder``."""
    folder = Path(folder)
    names = set(spec.parameter_names)
    out = [metric_curves(spec, records, folder / f"{spec.name}-metrics.png")]
    if spec.mode == "simulate" and _ok(records):
        out.append(cm_overlay(spec, records, folder / f"{spec.name}-cm.png"))
    spin_and_rate = {"spin_rate_n", "reel_rate_mps"} <= names or {"spin_rate_n", "duration_days"} <= names
    if spin_and_rate and len(_ok(records)) >= 4:
        out.append(stability_map(records, folder / f"{spec.name}-stability.png"))
    return out
