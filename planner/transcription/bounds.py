"""Simple bounds of the transcription's decision vector (scaled), with their family names.

Tension floor/ceiling on the tension variables, length and rate bounds on the states at
the collocation points, reel-acceleration and station-keeping boxes on the controls, the CM
box on the CM deviation, the fixed initial state and the terminal lengths, rates and reel
accelerations. Interval-start states after the first are left free:
continuity ties them to a bounded collocation state, and a duplicate bound would make the
multipliers non-unique.
"""

from __future__ import annotations

import numpy as np

from planner.problem.spec import Problem
from planner.transcription.indices import VariableIndex
from planner.transcription.model import Layout


def _per_tether(values: tuple[float, ...] | None, K: int, conv: float) -> np.ndarray | None:
    if values is None:
        return None
    arr = np.asarray(values, float) * conv
    return np.broadcast_to(arr, (K,)).copy()


def _state_box(p: Problem, lay: Layout, final: bool) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Internal-unit bounds of one collocation state (terminal conditions when ``final``)."""
    u = p.units
    sl = lay.slices()
    K = lay.n_teth
    lo = np.full(lay.nx, -np.inf)
    hi = np.full(lay.nx, np.inf)
    names = ["free"] * lay.nx
    lo[sl["l"]] = p.bounds.length_min_m
    hi[sl["l"]] = p.bounds.length_max_m
    names[sl["l"]] = [f"length bound on tether {k + 1}" for k in range(K)]
    if p.bounds.rate_max_mps is not None:
        vmax = u.speed_mps_to_rel(p.bounds.rate_max_mps)
        lo[sl["ldot"]], hi[sl["ldot"]] = -vmax, vmax
        names[sl["ldot"]] = [f"reel rate bound on tether {k + 1}" for k in range(K)]
    box = p.final.cm_box_km if final and p.final.cm_box_km is not None else p.bounds.cm_box_km
    if lay.cm_states and box is not None:
        lo[sl["dR"]], hi[sl["dR"]] = -u.km_to_hill(box), u.km_to_hill(box)
        names[sl["dR"]] = ["CM box"] * 3
    if final:
        fl = _per_tether(p.final.lengths_m, K, 1.0)
        fr = _per_tether(p.final.rates_mps, K, u.speed_mps_to_rel(1.0))
        for key, val, label in (("l", fl, "final length"), ("ldot", fr, "final length rate")):
            if val is not None:
                lo[sl[key]] = hi[sl[key]] = val
                names[sl[key]] = [f"{label} of tether {k + 1}" for k in range(K)]
    return lo, hi, names


def _control_box(p: Problem, lay: Layout, final: bool) -> tuple[np.ndarray, np.ndarray, list[str]]:
    u = p.units
    K = lay.n_teth
    lo = np.full(lay.nu, -np.inf)
    hi = np.full(lay.nu, np.inf)
    names = ["free"] * lay.nu
    if p.bounds.accel_max_mps2 is not None:
        amax = u.accel_mps2_to_rel(p.bounds.accel_max_mps2)
        lo[0:K], hi[0:K] = -amax, amax
        names[0:K] = [f"reel acceleration bound on tether {k + 1}" for k in range(K)]
    if final and p.final.accels_mps2 is not None:
        lo[0:K] = hi[0:K] = _per_tether(p.final.accels_mps2, K, u.accel_mps2_to_rel(1.0))
        names[0:K] = [f"final reel acceleration of tether {k + 1}" for k in range(K)]
    if lay.station_keeping and p.bounds.usk_max_mps2 is not None:
        umax = p.bounds.usk_max_mps2 / u.acceleration_mps2
        lo[K:K + 3], hi[K:K + 3] = -umax, umax
        names[K:K + 3] = ["station-keeping bound"] * 3
    return lo, hi, names


def _tension_box(p: Problem, lay: Layout, margin_N: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Tension floor and ceiling, each tightened by ``margin_N`` (the ceiling no further than the floor)."""
    u = p.units
    K = lay.n_teth
    lo_N = p.bounds.tension_min_N + margin_N
    hi_N = None if p.bounds.tension_max_N is None else max(p.bounds.tension_max_N - margin_N, lo_N)
    lo = np.full(K, u.force_n_to_rel(lo_N))
    hi = np.full(K, np.inf if hi_N is None else u.force_n_to_rel(hi_N))
    names = [f"tension floor on tether {k + 1}" for k in range(K)]
    return lo, hi, names


def node_bounds(p: Problem, lay: Layout, index: VariableIndex, keep: np.ndarray, x_initial: np.ndarray,
                tau_nominal: float,
                tension_margin_N: float = 0.0) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Scaled ``(lbx, ubx, family)`` of the whole decision vector.

    ``keep`` are the full-state coordinates the node states carry (the reduction), ``x_initial``
    the full scaled initial state, ``tau_nominal`` the nominal horizon in the time scale,
    ``tension_margin_N`` the margin that tightens the tension floor and ceiling at the nodes and
    check points (:mod:`planner.transcription.margins`).
    """
    lbx = np.full(index.nw, -np.inf)
    ubx = np.full(index.nw, np.inf)
    fam = np.full(index.nw, "free", dtype=object)

    def put(idx: np.ndarray, lo: np.ndarray, hi: np.ndarray, names: list[str], scale: np.ndarray) -> None:
        """Bounds and names of the variables ``idx`` (any shape, the last axis the box's)."""
        lbx[idx] = lo / scale
        ubx[idx] = hi / scale
        fam[idx] = np.asarray(names, dtype=object)

    tlo, thi, tnames = _tension_box(p, lay, tension_margin_N)

    def state_box(final: bool) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
        lo, hi, names = _state_box(p, lay, final)
        return lo[keep], hi[keep], [names[k] for k in keep], lay.x_scale[keep]

    N, d = index.intervals, index.degree
    put(index.ix[:, 1:], *state_box(False))
    put(index.ix[N - 1, d], *state_box(True))  # the terminal conditions at the last node
    put(index.iu, *_control_box(p, lay, False), lay.u_scale)
    put(index.iu[N - 1, d - 1], *_control_box(p, lay, True), lay.u_scale)
    put(index.iz, tlo, thi, tnames, lay.z_scale)
    checks = [f"tension floor on tether {k + 1} between nodes" for k in range(lay.n_teth)]
    for rows in index.izc:
        put(rows, tlo, thi, checks, lay.z_scale)
    lbx[index.ix[0, 0]] = ubx[index.ix[0, 0]] = x_initial[keep]
    for k in index.ix[0, 0]:
        fam[k] = "initial state"
    if index.itf is not None:
        h = p.horizon
        t_ref_s = p.scales.time_ref_s
        lo = (h.duration_min_s if h.duration_min_s is not None else 0.0) / t_ref_s / tau_nominal
        hi = (h.duration_max_s if h.duration_max_s is not None else np.inf) / t_ref_s / tau_nominal
        lbx[index.itf], ubx[index.itf] = max(lo, 1e-3), hi  # the first copy only (the others are tied to it)
        fam[index.itf] = "final time bounds"
    return lbx, ubx, fam.tolist()


def check_limits(p: Problem, lay: Layout) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Scaled ``(lo, hi)`` per tether of the reel limits enforced as rows at the check points.

    ``rate`` and ``accel`` where the problem sets a reel-rate or reel-acceleration limit, in the
    scales of the length-rate and reel-acceleration variables (the check-point tensions are
    variables with simple bounds, set in :func:`node_bounds`).
    """
    u = p.units
    K = lay.n_teth
    sl = lay.slices()
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if p.bounds.rate_max_mps is not None:
        vmax = u.speed_mps_to_rel(p.bounds.rate_max_mps) / lay.x_scale[sl["ldot"]]
        out["rate"] = (-vmax, vmax)
    if p.bounds.accel_max_mps2 is not None:
        amax = u.accel_mps2_to_rel(p.bounds.accel_max_mps2) / lay.u_scale[0:K]
        out["accel"] = (-amax, amax)
    return out
