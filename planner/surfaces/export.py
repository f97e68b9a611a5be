"""Exports of a solve into a results folder (by default ``tetherplan-out/<problem>/``).

- ``profile.csv``: rows at every collocation node (the initial point and every collocation
  point, ``node = 1``) plus :data:`ROWS_PER_INTERVAL` evenly spaced rows inside each mesh
  interval (``node = 0``). Every column comes from the simulator's replay of the collocated
  plan (:func:`planner.solving.verify.replay`): ``l, ldot, lddot`` are the exact
  polynomials of the replayed reel (each the derivative of the one before; degree
  ``d + 1`` in ``l`` per interval, so a quintic Hermite interpolation through the rows
  reproduces them exactly), the tensions, satellites and CM are the replay's. Where
  ``lddot`` jumps at a mesh break the break has two rows, the left limit (the collocation
  node, ``node = 1``) first, then the right limit (``node = 0``). Written by
  :mod:`planner.surfaces.trajectory_csv`, the one writer of that format.
- ``summary.json`` (:mod:`planner.surfaces.export_json`), ``solution.npz``
  (:meth:`Solution.save`) and ``figures/*.png`` (:mod:`planner.surfaces.plots`).

The results are written as a set (:func:`planner.surfaces.output_set.write_set`): into a
temporary folder inside ``out_dir``, then moved into place, ``summary.json`` last (an earlier run's
summary and plan are removed first, so an interrupted export leaves no summary rather than a
mismatched one); a failure while writing leaves none of the new files. The figures are drawn
after that, into ``out_dir/figures`` (with matplotlib's non-interactive Agg backend), in this
process or by the figure process the command started before its solve
(:mod:`planner.surfaces.figure_process`), and ``summary.json`` is then written again with them in
its ``files`` and ``timings``: a figure that cannot be drawn leaves the results in place, says so
and how to redraw them (:class:`FiguresError`). A solve that is not optimal writes ``summary.json`` (status
``infeasible`` or ``failed``), ``solution.npz`` and the figures but no ``profile.csv``, which
cannot then pass for a plan.

``docs/outputs.md`` documents every file, column and key with its unit and meaning.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.physics.derived import derived_quantities
from planner.problem.spec import Problem
from planner.simulation.simulator import tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.solving.kkt import KKTReport
from planner.solving.solution import Solution
from planner.solving.verified_solve import is_verified
from planner.solving.verify import Verification, control_ppoly
from planner.surfaces.atomic import write_text_atomic
from planner.surfaces.export_json import summary, to_json
from planner.surfaces.figure_files import FIGURES
from planner.surfaces.figure_process import failure_cause
from planner.surfaces.output_set import OutputError, write_set
from planner.surfaces.trajectory_csv import write_trajectory_csv

if TYPE_CHECKING:
    from planner.surfaces.figure_process import FigureProcess

ROWS_PER_INTERVAL = 10
"""Evenly spaced in-between rows inside each mesh interval (at least 10, so that a quintic Hermite
interpolation through the rows rebuilds the plan)."""

JUMP_TOL = 1e-12
"""Relative size (of the largest |lddot|) above which a jump of lddot gets two rows."""


def _row_times(solution: Solution, per_interval: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Written times, evaluation times (one ulp early for a left limit) and node flags (Hill units)."""
    acc = np.stack([p.c for p in solution.lddot_ppoly()], axis=-1)  # (d, N, K)
    br = solution.breaks_hill
    h = np.diff(br)
    powers = np.arange(acc.shape[0] - 1, -1, -1)
    left = np.sum(acc * h[None, :, None] ** powers[:, None, None], axis=0)  # value at the interval end
    right = acc[-1]  # value at the interval start
    scale = max(float(np.max(np.abs(acc[-1]), initial=0.0)), float(np.max(np.abs(left), initial=0.0)), 1e-300)
    t_w, t_e, node = [0.0], [0.0], [1.0]
    inner = np.arange(1, per_interval + 1) / (per_interval + 1)
    for i in range(solution.intervals):
        a, b = br[i], br[i + 1]
        if i > 0 and np.max(np.abs(left[i - 1] - right[i])) > JUMP_TOL * scale:
            t_w.append(a)
            t_e.append(a)
            node.append(0.0)
        colloc = solution.t_hill[i, 1:]
        evenly = a + (b - a) * inner
        evenly = evenly[np.min(np.abs(evenly[:, None] - colloc[None, :]), axis=1) > 1e-9 * (b - a)]
        pts = np.concatenate([evenly, colloc[:-1]])
        flags = np.concatenate([np.zeros(evenly.size), np.ones(colloc.size - 1)])
        order = np.argsort(pts, kind="stable")
        t_w += [*pts[order], b]
        t_e += [*pts[order], np.nextafter(b, -np.inf)]
        node += [*flags[order], 1.0]
    return np.array(t_w), np.array(t_e), np.array(node)


def profile_rows(problem: Problem, solution: Solution, verification: Verification,
                 per_interval: int = ROWS_PER_INTERVAL) -> tuple[Trajectory, np.ndarray]:
    """The rows of ``profile.csv`` as a :class:`Trajectory` (from the replay) and the ``node`` flags."""
    t_w, t_e, node = _row_times(solution, per_interval)
    return rows_at(solution, verification.trajectory, t_w, t_e), node


def rows_at(solution: Solution, traj: Trajectory, t_hill: np.ndarray, t_eval: np.ndarray) -> Trajectory:
    """The replay ``traj`` of ``solution`` as rows at the Hill times ``t_hill``, evaluated at
    ``t_eval`` (the same times, or one ulp early for a left limit): the values of ``profile.csv``
    at any times (the Python API's :meth:`~planner.surfaces.api_result.Result.sample` uses it)."""
    sample = traj.sample(t_eval)
    length, ldot, lddot = traj.reel.profile(t_eval)
    usk = np.zeros((t_eval.size, 3))
    if solution.station_keeping:
        usk = control_ppoly(solution, slice(solution.n_teth, solution.n_teth + 3))(t_eval)
    n_ref0 = traj.derived.reference_normal[0]
    derived = derived_quantities(traj.formation, t_hill, sample.R, sample.V, sample.r, sample.v, length,
                                 n_ref0)
    return dataclasses.replace(traj, t=t_hill, R=sample.R, V=sample.V, r=sample.r, v=sample.v, l=length,
                               ldot=ldot, lddot=lddot, T_N=tension_on_grid(traj, t_eval), usk=usk,
                               derived=derived)


def write_results(out_dir: str | Path, problem: Problem, solution: Solution,
                  verification: Verification | None, kkt: KKTReport | None, *, wall_time_s: float,
                  warm_start: str | None = None,
                  figures: bool = True, timings: dict[str, Any] | None = None,
                  started: float | None = None, robust: dict[str, Any] | None = None,
                  painter: FigureProcess | None = None) -> list[Path]:
    """Write every export of one solve into ``out_dir``; returns the written paths.

    Parameters
    ----------
    out_dir
        Output folder (created if missing).
    problem, solution
        The maneuver and its solve.
    verification, kkt
        Simulator agreement and KKT figures (``None`` when not computed, e.g. for a failed solve).
    wall_time_s
        Wall time of the whole command (build, solve, verification), s.
    warm_start
        Folder of the solution used as a warm start, if any.
    figures
        Draw ``figures/*.png``.
    timings
        Seconds per stage so far (``summary.json``'s ``timings``, ``docs/outputs.md``); written
        with ``export_s``, ``figures_s`` and ``total_s`` added, or ``null`` when ``None``.
    started
        ``time.perf_counter()`` at the start of what ``total_s`` measures.
    robust
        ``summary.json``'s ``robust`` object (:func:`planner.surfaces.robust.robust_record`), else ``null``.
    painter
        The figure process started earlier (:func:`planner.surfaces.figure_process.started`) to draw
        the figures; ``None`` draws them in this process.
    """
    began = time.perf_counter()
    out = Path(out_dir)
    summaries: list[dict[str, Any]] = []

    def write(stage: Path) -> None:
        written: list[Path] = []
        if verification is not None and is_verified(solution, verification, kkt):
            rows, node = profile_rows(problem, solution, verification)
            written.append(write_trajectory_csv(stage / "profile.csv", rows, problem.units, node))
        written.append(solution.save(stage / "solution.npz"))
        data = summary(problem, solution, verification, kkt, wall_time_s=wall_time_s, warm_start=warm_start,
                       files=[p.name for p in written] + ["summary.json"])
        data["robust"] = robust
        if timings is not None:
            now = time.perf_counter()
            data["timings"] = {**timings, "export_s": now - began, "figures_s": 0.0,
                               "total_s": now - (began if started is None else started)}
        write_text_atomic(stage / "summary.json", to_json(data))
        summaries.append(data)

    paths = write_set(out, write)
    if not figures:
        return paths
    return paths + _draw_figures(out, solution, summaries[0], began if started is None else started, painter)


def _draw_figures(out: Path, solution: Solution, data: dict[str, Any], started: float,
                  painter: FigureProcess | None) -> list[Path]:
    """Draw ``out/figures/*.png`` after the results are in place, then list them in ``summary.json``.

    ``timings.figures_s`` is the wall time from here to the last figure (with ``painter``, the
    wait for its answer). A figure that cannot be drawn leaves the results as written
    (``summary.json`` without the figures: the earlier run's are removed first, and the ones drawn
    by this run once every drawer has finished) and raises :class:`FiguresError`.
    """
    drawn = time.perf_counter()

    def remove_figures() -> None:
        for name in FIGURES:
            (out / "figures" / name).unlink(missing_ok=True)

    remove_figures()  # an earlier run's: the summary lists only figures of this one
    try:
        if painter is None:
            from planner.surfaces import plots  # matplotlib: imported when the figures are drawn, not before

            fig_paths = plots.draw_all(out / "figures", solution, data)
        else:
            fig_paths = painter.draw(out, data)
    except Exception as exc:  # any failure of the drawing: the results written above stay
        remove_figures()
        cause = failure_cause(exc)
        raise FiguresError(f"the results are written to {out}, but the figures could not be drawn ({cause}); "
                           f"redraw them with: tetherplan plot {out}") from None
    data["files"] += [str(p.relative_to(out)) for p in fig_paths]
    if data.get("timings") is not None:
        now = time.perf_counter()
        data["timings"] = {**data["timings"], "figures_s": now - drawn, "total_s": now - started}
    write_text_atomic(out / "summary.json", to_json(data))
    return fig_paths


class FiguresError(OutputError):
    """The results are written but their figures could not be drawn (exit code 1)."""
