"""What unilateral tethers did in one simulation: slack intervals, first slack times, impulses.

Filled by :mod:`planner.simulation.unilateral` and returned as ``Trajectory.unilateral``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TetherImpulse:
    """One tether's impulse: time (Hill units), 0-based tether, impulse (N s), and whether the
    tether was slack before (a re-tautening impact) rather than taut (a reel rate jump, or a
    resting hold, whose small impulse can be negative: docs/model.md, "Unilateral tethers")."""

    t: float
    tether: int
    impulse_Ns: float
    retaut: bool


@dataclass(frozen=True, eq=False)
class UnilateralRecord:
    """What the unilateral tethers did in one run (times in Hill units).

    ``slack_intervals[k]`` are tether ``k``'s ``(start, end)`` slack intervals (an interval
    still open at the end closes at the final time); ``first_slack_times[k]`` the first start,
    ``None`` if it never went slack; ``impulses`` every non-zero tether impulse. The taut set is
    ``taut[i]`` from ``piece_starts[i]`` on, within a reel segment ending at ``reel_ends[i]``.
    """

    restitution: float
    slack_intervals: tuple[tuple[tuple[float, float], ...], ...]
    first_slack_times: tuple[float | None, ...]
    impulses: tuple[TetherImpulse, ...]
    piece_starts: np.ndarray
    reel_ends: np.ndarray
    taut: np.ndarray
    max_condition: float

    def piece_index(self, t_hill: np.ndarray) -> np.ndarray:
        """Index of the piece holding each time (the later one at an event: the right limit)."""
        i = np.searchsorted(self.piece_starts, np.asarray(t_hill, float), side="right") - 1
        return np.clip(i, 0, self.piece_starts.size - 1)
