"""Simple bounds of the transcription's decision vector (scaled), with their family names.

Tension floor/ceiling on the tension variables, length and rate bounds on the states at
the collocation points, reel-acceleration and station-keeping boxes on the controls, the CM
box on the CM deviation, the fixed initial state and the terminal lengths, rates and reel
accelerations (DESIGN section 5). Interval-start states after the first are left free:
continuity ties them to a bounded collocation state, and a duplicate bound would make the
multipliers non-unique.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from planner.planning.transcription import Transcription


def _per_tether(values: tuple[float, ...] | None, K: int, conv: float) -> np.ndarray | None:
    if values is None:
        return None
    arr = np.asarray(values, float) * conv
    return np.broadcast_to(arr, (K,)).copy()


def _state_box(tr: Transcription, final: bool) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Internal-unit bounds of one collocation state (terminal conditions when ``final``)."""
    p, lay = tr.problem, tr.layout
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


def _control_box(tr: Transcription, final: bool) -> tuple[np.ndarray, np.ndarray, list[str]]:
    p, lay = tr.problem, tr.layout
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


def _tension_box(tr: Transcription) -> tuple[np.ndarray, np.ndarray, list[str]]:
    p, lay = tr.problem, tr.layout
    u = p.units
    K = lay.n_teth
    lo = np.full(K, u.force_n_to_rel(p.bounds.tension_min_N))
    hi = np.full(K, np.inf if p.bounds.tension_max_N is None else u.force_n_to_rel(p.bounds.tension_max_N))
    names = [f"tension floor on tether {k + 1}" for k in range(K)]
    return lo, hi, names


def node_bounds(tr: Transcription) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Scaled ``(lbx, ubx, family)`` of the whole decision vector."""
    lay = tr.layout
    lbx = np.full(tr.nw, -np.inf)
    ubx = np.full(tr.nw, np.inf)
    fam = ["free"] * tr.nw

    def put(idx: np.ndarray, lo: np.ndarray, hi: np.ndarray, names: list[str], scale: np.ndarray) -> None:
        lbx[idx] = lo / scale
        ubx[idx] = hi / scale
        for n, k in zip(names, idx, strict=True):
            fam[k] = n

    tlo, thi, tnames = _tension_box(tr)
    keep = tr.reduction.keep

    def state_box(final: bool) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
        lo, hi, names = _state_box(tr, final)
        return lo[keep], hi[keep], [names[k] for k in keep], lay.x_scale[keep]

    for i in range(tr.N):
        for j in range(tr.degree):
            last = i == tr.N - 1 and j == tr.degree - 1
            put(tr.ix[i, j + 1], *state_box(last))
            put(tr.iu[i, j], *_control_box(tr, last), lay.u_scale)
            put(tr.iz[i, j], tlo, thi, tnames, lay.z_scale)
    checks = [f"tension floor on tether {k + 1} between nodes" for k in range(lay.n_teth)]
    for rows in tr.izc:
        for idx in rows:
            put(idx, tlo, thi, checks, lay.z_scale)
    lbx[tr.ix[0, 0]] = ubx[tr.ix[0, 0]] = tr.x_initial[keep]
    for k in tr.ix[0, 0]:
        fam[k] = "initial state"
    if tr.free_time:
        h = tr.problem.horizon
        t_ref_s = tr.problem.scales.time_ref_s
        lo = (h.duration_min_s if h.duration_min_s is not None else 0.0) / t_ref_s / tr.tau_nominal
        hi = (h.duration_max_s if h.duration_max_s is not None else np.inf) / t_ref_s / tr.tau_nominal
        lbx[tr.itf], ubx[tr.itf] = max(lo, 1e-3), hi  # the first copy only (the others are tied to it)
        fam[tr.itf] = "final time bounds"
    return lbx, ubx, fam


def check_limits(tr: Transcription) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Scaled ``(lo, hi)`` per tether of the reel limits enforced as rows at the check points.

    ``rate`` and ``accel`` where the problem sets a reel-rate or reel-acceleration limit, in the
    scales of the length-rate and reel-acceleration variables (the check-point tensions are
    variables with simple bounds, set in :func:`node_bounds`).
    """
    p, lay = tr.problem, tr.layout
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
