"""Trajectory CSV in the column format of ``profile.csv``, written atomically.

Columns, in this order: ``t_s``, ``node``; per tether k = 1..K ``l{k}_m``, ``ldot{k}_mps``,
``lddot{k}_mps2``, ``T{k}_N``; per satellite i = 1..S (relative to the CM, Hill axes)
``x{i}_m``, ``y{i}_m``, ``z{i}_m``, ``vx{i}_mps``, ``vy{i}_mps``, ``vz{i}_mps``; the CM
``cm_x_km`` .. ``cm_vz_kmps``; ``usk_x_mps2``, ``usk_y_mps2``, ``usk_z_mps2``; ``tilt_deg``,
``spin_radps``. Numbers are written with 17 significant digits (they read back bit for bit).
The unit and meaning of every column, and the row layout of ``profile.csv``: ``docs/outputs.md``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from planner.physics.constants import Units
from planner.simulation.trajectory import Trajectory
from planner.surfaces.atomic import write_atomic


def csv_columns(n_tethers: int, n_satellites: int) -> list[str]:
    """The header names for ``K`` tethers and ``S`` satellites."""
    cols = ["t_s", "node"]
    for k in range(1, n_tethers + 1):
        cols += [f"l{k}_m", f"ldot{k}_mps", f"lddot{k}_mps2", f"T{k}_N"]
    for i in range(1, n_satellites + 1):
        cols += [f"x{i}_m", f"y{i}_m", f"z{i}_m", f"vx{i}_mps", f"vy{i}_mps", f"vz{i}_mps"]
    cols += ["cm_x_km", "cm_y_km", "cm_z_km", "cm_vx_kmps", "cm_vy_kmps", "cm_vz_kmps"]
    cols += ["usk_x_mps2", "usk_y_mps2", "usk_z_mps2", "tilt_deg", "spin_radps"]
    return cols


def trajectory_table(tr: Trajectory, units: Units, node: np.ndarray | None = None) -> np.ndarray:
    """The ``(N, columns)`` table of a trajectory in SI and named units (``node`` defaults to 0)."""
    N = tr.t.size
    K, S = tr.l.shape[1], tr.r.shape[2]
    flags = np.zeros(N) if node is None else np.asarray(node, float)
    parts = [units.time_to_s(tr.t)[:, None], flags[:, None]]
    rates, accels = units.speed_rel_to_mps(tr.ldot), units.accel_rel_to_mps2(tr.lddot)
    tether = np.stack([tr.l, rates, accels, tr.T_N], axis=2)
    parts.append(tether.reshape(N, 4 * K))
    sat = np.concatenate([tr.r, units.speed_rel_to_mps(tr.v)], axis=1)  # (N, 6, S)
    parts.append(sat.transpose(0, 2, 1).reshape(N, 6 * S))
    parts.append(np.hstack([units.hill_to_km(tr.R), tr.V * units.velocity_mps / 1000.0]))
    parts.append(tr.usk * units.acceleration_mps2)
    parts.append(np.column_stack([tr.derived.tilt_deg, tr.derived.spin_radps]))
    return np.hstack(parts)


def write_trajectory_csv(path: str | os.PathLike[str], tr: Trajectory, units: Units,
                         node: np.ndarray | None = None) -> Path:
    """Write the CSV atomically (:mod:`planner.surfaces.atomic`: temporary file, then rename)."""
    target = Path(path)
    table = trajectory_table(tr, units, node)
    header = ",".join(csv_columns(tr.l.shape[1], tr.r.shape[2]))
    write_atomic(target, lambda fh: np.savetxt(fh, table, delimiter=",", fmt="%.17g", header=header,
                                               comments=""))
    return target
