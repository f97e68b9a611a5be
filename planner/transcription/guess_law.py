"""The heuristic reel law of the simulated guess (``problem.guess.law``), from the problem alone.

Used by the simulated guess (:mod:`planner.transcription.guess`) and by the tension margin
(:mod:`planner.transcription.margins`), which the transcription computes while it is built.
:func:`limited_reel` and :func:`shortest_reel_duration_s` are the reel-limited plan of a free
final time's first solve (:mod:`planner.solving.free_time`).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly

from planner.problem import reels
from planner.problem.spec import Problem


def final_lengths_m(problem: Problem) -> np.ndarray:
    """Target lengths of the heuristic law: the terminal lengths, else the initial ones."""
    l0 = np.asarray(problem.formation.initial_lengths_m, float)
    target = problem.final.lengths_m if problem.final.lengths_m is not None else l0
    return np.broadcast_to(np.asarray(target, float), l0.shape).copy()


def heuristic_reel(problem: Problem, duration_hill: float, law: str | None = None) -> reels.ReelProfile:
    """The guess reel law over ``duration_hill`` from the initial to the final lengths."""
    l0 = np.asarray(problem.formation.initial_lengths_m, float)
    l1 = final_lengths_m(problem)
    law = law or problem.guess.law
    if np.allclose(l0, l1) or law == "cosine":
        return reels.CosineReel(l0, np.where(np.isclose(l0, l1), l0 * (1 + 1e-12), l1), duration_hill)
    if law == "constant":
        rate = np.maximum(np.abs(l1 - l0), 1e-9) / duration_hill
        return reels.ConstantRateReel(l0, l1, rate)
    return reels.ExponentialReel.over_duration(l0, l1, duration_hill)


def shortest_reel_duration_s(problem: Problem) -> float | None:
    """The shortest time in which every reel takes its tether from rest at the initial length to
    rest at the final one within the rate limit ``v`` and the acceleration limit ``a``, s.

    Rest to rest over a length change ``|dl|``: accelerate at ``a`` to ``v``, reel at ``v``, brake
    at ``a``, ``T = |dl| / v + v / a``; when ``v^2 / a > |dl|`` the rate limit is never reached and
    ``T = 2 sqrt(|dl| / a)``. The largest over the tethers. ``None`` without an acceleration limit,
    without final lengths or rates of rest, or when a tether starts moving.
    """
    b, f = problem.bounds, problem.final
    moving = np.any(np.asarray(problem.formation.initial_rates_mps)) or (
        f.rates_mps is not None and np.any(np.asarray(f.rates_mps)))
    if b.accel_max_mps2 is None or f.lengths_m is None or moving:
        return None
    dl = np.abs(final_lengths_m(problem) - np.asarray(problem.formation.initial_lengths_m, float))
    a, v = float(b.accel_max_mps2), np.inf if b.rate_max_mps is None else float(b.rate_max_mps)
    t = np.where(v * v / a > dl, 2.0 * np.sqrt(dl / a), dl / v + v / a)
    return float(t.max())


def limited_reel(problem: Problem, duration_hill: float) -> reels.PiecewisePolynomialReel:
    """Every tether from rest to rest at its final length in ``duration_hill``, accelerating and
    braking at the acceleration limit ``a`` with the cruise rate between that ends it on time.

    Over ``|dl|`` in ``T`` the cruise rate is the smaller root of ``|dl| = v (T - v / a)``,
    ``v = (a T - sqrt(a^2 T^2 - 4 a |dl|)) / 2``, reached after ``v / a``; ``T`` at least
    :func:`shortest_reel_duration_s` keeps ``v`` within the rate limit. The reel acceleration is
    ``+-a`` or 0: the bang-coast-bang shape of a minimum-time reel (the problem file
    deploy-min-time.toml).
    """
    units = problem.units
    a = float(problem.bounds.accel_max_mps2 or 0.0) / units.time_to_hill(1.0) ** 2  # m per Hill time^2
    l0 = np.asarray(problem.formation.initial_lengths_m, float)
    dl = final_lengths_m(problem) - l0
    T = float(duration_hill)
    v = 0.5 * (a * T - np.sqrt(np.maximum(a * a * T * T - 4.0 * a * np.abs(dl), 0.0)))
    polys = []
    for dl_k, v_k in zip(dl, v, strict=True):
        t_a = min(v_k / a, 0.5 * T) if dl_k != 0.0 else 0.0
        x = np.array([0.0, t_a, T - t_a, T])
        c = np.sign(dl_k) * a * np.array([1.0, 0.0, -1.0])
        piece = np.diff(x) > 0.0  # the coast drops out at the shortest duration, all but it when dl = 0
        polys.append(PPoly(c[piece][None, :], np.concatenate([[0.0], x[1:][piece]])))
    return reels.PiecewisePolynomialReel(polys, l0, np.zeros_like(l0))
