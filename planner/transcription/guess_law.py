"""The heuristic reel law of the simulated guess (``problem.guess.law``), from the problem alone.

Used by the simulated guess (:mod:`planner.transcription.guess`) and by the tension margin
(:mod:`planner.transcription.margins`), which the transcription computes while it is built.
"""

from __future__ import annotations

import numpy as np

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
