"""Initial guesses for the collocation NLP.

- :func:`simulated_guess`: forward-simulate a heuristic reel law (``problem.guess.law``,
  by default a cosine length history between the initial and final lengths) from the
  consistent initial state with the independent simulator, and sample states, reel
  accelerations and tensions on the collocation grid. The result is dynamically consistent
  (up to the integrator tolerance), tensions included.
- :func:`naive_guess`: the initial state at every node (for comparison only).

A warm start from a previous solution is :func:`planner.solving.warm_start.warm_start_guess`
(it needs the solution object of the solving layer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import SolveError
from planner.problem import reels
from planner.problem.initial import InitialState
from planner.simulation.simulator import simulate, tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.transcription.guess_law import heuristic_reel
from planner.transcription.margins import SIM_RTOL
from planner.transcription.nlp import Transcription


@dataclass(frozen=True)
class Guess:
    """A starting point: scaled primal ``x`` and, for a warm start, the multipliers."""

    x: np.ndarray
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    source: str = "simulated"


def simulated_guess(tr: Transcription, initial: InitialState, law: str | None = None,
                    reel: reels.ReelProfile | None = None, rtol: float = SIM_RTOL,
                    duration_hill: float | None = None) -> Guess:
    """Sample a forward simulation of the heuristic reel law (or ``reel``) on the collocation grid.

    The horizon is the problem's duration; with a free final time ``duration_hill`` sets another
    (the guess's final time, the scale of the final-time variable staying the problem's duration).
    """
    lay = tr.layout
    if duration_hill is not None and not tr.free_time:
        raise ValueError("only a free final time takes a guess over another horizon")
    tau_f = tr.tau_nominal if duration_hill is None else duration_hill / tr.scales.t_ref_hill
    duration = tau_f * tr.scales.t_ref_hill
    shared = (tr.guess_motion is not None and reel is None and law is None and rtol == SIM_RTOL
              and duration_hill is None)
    reel = reel or heuristic_reel(tr.problem, duration, law)
    t_nodes = tr.node_fractions() * duration
    times = np.unique(t_nodes.ravel())
    # The margin's simulation of the same law from the same state (margins.guess_motion), if made.
    traj = tr.guess_motion if shared and tr.guess_motion is not None else simulate(
        tr.model.formation, initial, reel, duration, rtol=rtol)
    sample = traj.sample(times)
    length, ldot, lddot = reel.profile(np.minimum(times, np.nextafter(duration, 0)))
    tension = _tensions(traj, times)
    ref = tr.reference_states(times)
    idx = np.searchsorted(times, t_nodes)
    n = times.size
    parts = [sample.r.transpose(0, 2, 1).reshape(n, -1), sample.v.transpose(0, 2, 1).reshape(n, -1),
             length, ldot]
    if lay.cm_states:
        parts += [sample.R - ref[:, 0:3], sample.V - ref[:, 3:6]]
    states = np.concatenate(parts, axis=1)
    X = states[idx]
    X[0, 0] = tr.x_initial * lay.x_scale
    U = np.zeros((tr.N, tr.degree, lay.nu))
    U[..., : lay.n_teth] = lddot[idx[:, 1:]]
    Z = tension[idx[:, 1:]]
    x = tr.pack(X, U, Z, tau_f if tr.free_time else None)
    return Guess(x=x, source=f"simulated {type(reel).__name__}")


def _tensions(traj: Trajectory, times: np.ndarray) -> np.ndarray:
    """Tensions on the sample times in ``kg m n^2`` from the trajectory's dense output."""
    return traj.formation.units.force_n_to_rel(tension_on_grid(traj, times))


def naive_guess(tr: Transcription) -> Guess:
    """The initial state at every node, zero controls, tensions at the floor (comparison only)."""
    lay = tr.layout
    X = np.tile(tr.x_initial * lay.x_scale, (tr.N, tr.degree + 1, 1))
    U = np.zeros((tr.N, tr.degree, lay.nu))
    floor = tr.lbx[tr.iz[0, 0]] * lay.z_scale
    Z = np.tile(floor, (tr.N, tr.degree, 1))
    return Guess(x=tr.pack(X, U, Z), source="naive")


def starting_guess(tr: Transcription, initial: InitialState) -> Guess:
    """The simulated guess, or the naive one where the guess law cannot be simulated (an integration
    failure, a degenerate geometry)."""
    try:
        return simulated_guess(tr, initial)
    except (SolveError, ValueError):
        return naive_guess(tr)
