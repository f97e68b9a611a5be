"""Initial guesses for the collocation NLP (DESIGN section 5).

- :func:`simulated_guess`: forward-simulate a heuristic reel law (``problem.guess.law``,
  by default a cosine length history between the initial and final lengths) from the
  consistent initial state with the independent simulator, and sample states, reel
  accelerations and tensions on the collocation grid. The result is dynamically consistent
  (up to the integrator tolerance), tensions included.
- :func:`naive_guess`: the initial state at every node (for comparison only).
- :func:`warm_start_guess`: a previous :class:`Solution` on the same mesh (primal and
  multipliers as they are) or interpolated onto a new mesh through its collocation
  polynomials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.planning import reels
from planner.planning.initial import InitialState
from planner.planning.simulator import Trajectory, simulate, tension_on_grid
from planner.planning.solution import Solution
from planner.planning.transcription import Transcription


@dataclass(frozen=True)
class Guess:
    """A starting point: scaled primal ``x`` and, for a warm start, the multipliers."""

    x: np.ndarray
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    source: str = "simulated"


def final_lengths_m(tr: Transcription) -> np.ndarray:
    """Target lengths of the heuristic law: the terminal lengths, else the initial ones."""
    p = tr.problem
    target = p.final.lengths_m if p.final.lengths_m is not None else p.formation.initial_lengths_m
    return np.broadcast_to(np.asarray(target, float), (tr.layout.n_teth,)).copy()


def heuristic_reel(tr: Transcription, duration_hill: float, law: str | None = None) -> reels.ReelProfile:
    """The guess reel law over ``duration_hill`` from the initial to the final lengths."""
    p = tr.problem
    l0 = np.asarray(p.formation.initial_lengths_m, float)
    l1 = final_lengths_m(tr)
    law = law or p.guess.law
    if np.allclose(l0, l1) or law == "cosine":
        return reels.CosineReel(l0, np.where(np.isclose(l0, l1), l0 * (1 + 1e-12), l1), duration_hill)
    if law == "constant":
        rate = np.maximum(np.abs(l1 - l0), 1e-9) / duration_hill
        return reels.ConstantRateReel(l0, l1, rate)
    return reels.ExponentialReel.over_duration(l0, l1, duration_hill)


def simulated_guess(tr: Transcription, initial: InitialState, law: str | None = None,
                    reel: reels.ReelProfile | None = None, rtol: float = 1e-9) -> Guess:
    """Sample a forward simulation of the heuristic reel law on the collocation grid."""
    lay = tr.layout
    tau_f = tr.tau_nominal
    duration = tau_f * tr.scales.t_ref_hill
    reel = reel or heuristic_reel(tr, duration, law)
    t_nodes = tr.node_fractions() * duration
    times = np.unique(t_nodes.ravel())
    traj = simulate(tr.model.formation, initial, reel, duration, rtol=rtol)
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


def warm_start_guess(tr: Transcription, sol: Solution) -> Guess:
    """Start from ``sol``: as it is on the same mesh, else through its polynomials."""
    same = (sol.x.size == tr.nw and sol.lam_g.size == tr.ng and sol.degree == tr.degree
            and np.allclose(sol.breaks_hill / sol.breaks_hill[-1], tr.breaks))
    if same:
        return Guess(x=sol.x.copy(), lam_g=sol.lam_g.copy(), lam_x=sol.lam_x.copy(), source="warm start")
    t_end = float(sol.breaks_hill[-1])
    tau_f = t_end / tr.scales.t_ref_hill
    t_nodes = tr.node_fractions() * t_end
    X = sol.state_at(t_nodes.ravel()).reshape(tr.N, tr.degree + 1, -1)
    X[0, 0] = tr.x_initial * tr.layout.x_scale
    U = sol.control_at(t_nodes[:, 1:].ravel()).reshape(tr.N, tr.degree, -1)
    Z = sol.tension_at(t_nodes[:, 1:].ravel()).reshape(tr.N, tr.degree, -1)
    return Guess(x=tr.pack(X, U, Z, tau_f if tr.free_time else None), source="interpolated warm start")
