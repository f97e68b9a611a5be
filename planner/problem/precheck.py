"""Necessary conditions checked before the NLP is solved: requests that are certainly infeasible.

Only what follows from the bounds alone is claimed, in SI units:

- **reel kinematics**: tether ``k`` starts at ``l_0`` with rate ``v_0`` and must end at ``l_f``
  (with rate ``v_f`` where set) after at most the horizon ``T`` (the longest allowed duration
  when the final time is free). With ``|ldot| <= v_max`` and ``|lddot| <= a_max`` the largest
  length change in the direction of ``l_f - l_0`` is the integral of the fastest admissible
  rate profile ``v(t) = min(v_max, v_0 + a_max t, v_f + a_max (T - t))`` (exact: it is the
  pointwise upper envelope of every admissible rate history, concave and piecewise linear);
  the rates themselves must be joinable, ``|v_f - v_0| <= a_max T``.

Nothing about the tensions or the spin is claimed here: their limits depend on the dynamics
and are left to the solver and the verification.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.physics.constants import SECONDS_PER_DAY
from planner.problem.spec import Problem


@dataclass(frozen=True)
class Violation:
    """A necessary condition that fails: constraint family, tether (1-based) and a one-line message."""

    family: str
    tether: int
    message: str


def _duration_text(t_s: float) -> str:
    if t_s >= 2 * SECONDS_PER_DAY:
        return f"{t_s / SECONDS_PER_DAY:.4g} d"
    if t_s >= SECONDS_PER_DAY / 2:
        return f"{t_s / SECONDS_PER_DAY:.3g} d"
    return f"{t_s / 3600:.4g} h" if t_s >= 7200 else f"{t_s:.4g} s"


def largest_change_m(duration_s: float, v0_mps: float, vf_mps: float | None, vmax_mps: float,
                     amax_mps2: float | None) -> float:
    """Integral of ``min(v_max, v_0 + a t, v_f + a (T - t))`` over ``[0, T]`` (see the module docstring).

    Rates are signed along the direction of travel; ``vf_mps = None`` leaves the final rate
    free and ``amax_mps2 = None`` the acceleration unbounded.
    """
    T = duration_s
    if amax_mps2 is None:
        return vmax_mps * T
    a = amax_mps2
    lines = [(vmax_mps, 0.0), (v0_mps, a)] + ([(vf_mps + a * T, -a)] if vf_mps is not None else [])
    kinks = {0.0, T}
    for i, (c1, s1) in enumerate(lines):
        for c2, s2 in lines[i + 1:]:
            if s1 != s2:
                t = (c2 - c1) / (s1 - s2)
                if 0.0 < t < T:
                    kinks.add(t)
    times = np.array(sorted(kinks))
    v = np.min([c + s * times for c, s in lines], axis=0)
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(times)))


def _reel_violation(problem: Problem, k: int, T: float) -> Violation | None:
    b, f = problem.bounds, problem.final
    if f.lengths_m is None or (b.rate_max_mps is None and b.accel_max_mps2 is None):
        return None
    l0 = problem.formation.initial_lengths_m[k]
    lf = np.broadcast_to(np.asarray(f.lengths_m, float), (problem.n_tethers,))[k]
    v0 = problem.formation.initial_rates_mps[k]
    vf = None if f.rates_mps is None else float(np.broadcast_to(np.asarray(f.rates_mps, float),
                                                                 (problem.n_tethers,))[k])
    amax = b.accel_max_mps2
    if amax is not None and vf is not None and abs(vf - v0) > amax * T * (1 + 1e-9):
        return Violation("reel acceleration limit", k + 1,
                         f"reel acceleration limit on tether {k + 1} cannot be met: the rate must change "
                         f"from {v0:.3g} to {vf:.3g} m/s in {_duration_text(T)} but |lddot| <= {amax:.3g} "
                         f"m/s^2 allows {amax * T:.3g} m/s; lengthen the horizon or raise accel_max_mps2")
    if b.rate_max_mps is None:
        return None
    sign = 1.0 if lf >= l0 else -1.0
    vmax = b.rate_max_mps
    reach = largest_change_m(T, sign * v0, None if vf is None else sign * vf, vmax, amax)
    need = abs(lf - l0)
    if need <= reach * (1 + 1e-9):
        return None
    limits = f"|ldot| <= {vmax:.3g} m/s" + (f" and |lddot| <= {amax:.3g} m/s^2" if amax is not None else "")
    return Violation("reel rate limit", k + 1,
                     f"reel rate limit on tether {k + 1} cannot be met: the length must change by "
                     f"{need:.4g} m in {_duration_text(T)} but {limits} allows {reach:.4g} m; lengthen the "
                     f"horizon or raise rate_max_mps")


def necessary_conditions(problem: Problem) -> list[Violation]:
    """Every necessary condition of the module docstring that ``problem`` violates (empty if none)."""
    h = problem.horizon
    T = (h.duration_max_s if h.free_final_time else h.duration_s)
    if T is None:
        return []
    found = (_reel_violation(problem, k, float(T)) for k in range(problem.n_tethers))
    return [v for v in found if v is not None]


def summarize(violations: list[Violation]) -> str:
    """One line for all violations; tethers failing the same way are named together."""
    groups: dict[str, list[int]] = {}
    for v in violations:
        key = v.message.replace(f"tether {v.tether} cannot", "tether {} cannot", 1)
        groups.setdefault(key, []).append(v.tether)
    parts = []
    for key, tethers in groups.items():
        if len(tethers) == 1:
            parts.append(key.replace("tether {} cannot", f"tether {tethers[0]} cannot"))
        else:
            names = ", ".join(str(t) for t in tethers[:-1]) + f" and {tethers[-1]}"
            parts.append(key.replace("tether {} cannot", f"tethers {names} cannot"))
    return "; ".join(parts)
