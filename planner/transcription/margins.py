"""The tension margin: how far the collocation's tensions can sit from a true trajectory's.

The tension limits are enforced on the collocation's own tensions, at the nodes and check
points. A replay through the simulator sees the tensions of the true motion under the same
reel controls, and these differ from the collocation's by the collocation's state error
propagated through the tension system ``A T = b`` (docs/model.md): on bench-planar-deploy at
40 intervals by up to 0.97 % of the floor, where a verified plan may fall only 0.1 % below
it, so a plan whose collocation tensions ride the floor dips below it in the replay and has
to be repaired on a finer mesh. More check points do not help (2 or 3 per gap leave the same
0.35 % dip): the gap is between the collocation and the true motion, not between the nodes.

The margin estimates that gap before the solve, on a true trajectory of the same problem on
the same mesh: the simulated guess (the problem's guess law through the simulator, the
starting point of :func:`~planner.transcription.guess.simulated_guess`). Its exact states at
the nodes of each interval, interpolated by the degree-``d`` state polynomials (and its reel
accelerations by the control polynomials) as the collocation represents a state, give
tensions ``A^-1 b`` that differ from the trajectory's own by

    delta = max over intervals, tethers and SAMPLES points per interval of |T_poly - T_true|,

the local error of representing a true motion on this mesh. The collocation's node states
carry local errors of the same order (the stage order of Radau IIA is ``d``, the order of the
interpolation error ``d + 1``) and these accumulate along the horizon, so the largest local
error, not the one of each interval, is the margin: measured on bench-planar-deploy at 40
intervals, the guess gives delta = 0.51 % of the floor (0.54 % for the optimum's own replay),
the largest at the start, where the formation is smallest and spins fastest; the
collocation-versus-replay gap of the optimum is 0.29-0.97 % all along the horizon and 0.35 %
at the dip in the last interval, where the local error alone is 1e-5.

It is an estimate, not a bound: the optimum and the guess move alike (same spin, same
geometry, same mesh), but a plan far from its guess can have a larger error. The independent
replay decides, and the repair loop still follows where it rejects the plan. The margin is
applied as ``floor + delta`` and ``ceiling - delta`` on the tensions at every node and check
point (:func:`planner.transcription.bounds.node_bounds`), and is capped at
:data:`MAX_RELATIVE` of the floor: a mesh whose tensions are off by more than that is too coarse
for a margin to make up, and the repair loop refines it. ``mesh.tension_margin = false`` in the
problem file turns it off. ``tetherplan solve`` reaches the margin's optimum by continuation from
the plain limits' (:func:`planner.solving.verified_solve.margin_solve`), which keeps the local
optimum the plain limits lead to.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from planner.errors import SolveError
from planner.problem.initial import InitialState
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate, tension_on_grid
from planner.simulation.trajectory import Trajectory
from planner.transcription import radau as co
from planner.transcription.guess_law import heuristic_reel
from planner.transcription.model import Layout, PointModel
from planner.transcription.scaling import Scales


class Mesh(Protocol):
    """What the margin reads of a transcription (:class:`planner.transcription.nlp.Transcription`,
    which computes its margin while it is built)."""

    problem: Problem
    model: PointModel
    layout: Layout
    scales: Scales
    degree: int
    N: int
    breaks: np.ndarray
    tau_nominal: float

    def node_fractions(self) -> np.ndarray: ...

    def reference_states(self, t_hill: np.ndarray) -> np.ndarray: ...

    def polynomial_tensions(self, xs: np.ndarray, us: np.ndarray, t_hill: np.ndarray) -> np.ndarray: ...


SAMPLES = 16
"""Points per interval (midpoints of equal parts) at which the tensions are compared."""

MAX_RELATIVE = 0.05
"""Largest margin, as a fraction of the floor (see the module docstring)."""

SIM_RTOL = 1e-9
"""Integrator tolerance of the guess trajectory (that of the simulated guess)."""


def guess_motion(tr: Mesh, initial: InitialState) -> Trajectory:
    """The trajectory of the guess law (``problem.guess.law``) over the nominal horizon from the
    initial state, simulated at :data:`SIM_RTOL`: the motion the simulated guess samples
    (:func:`~planner.transcription.guess.simulated_guess`). Raises
    :class:`~planner.errors.SolveError` where the guess law cannot be simulated."""
    duration = tr.tau_nominal * tr.scales.t_ref_hill
    reel = heuristic_reel(tr.problem, duration)
    return simulate(tr.model.formation, initial, reel, duration, rtol=SIM_RTOL)


def interpolation_errors(tr: Mesh, initial: InitialState, samples: int = SAMPLES,
                         motion: Trajectory | None = None) -> np.ndarray:
    """``(N, K)`` largest ``|T_poly - T_true|`` (N) of the simulated guess per interval and tether.

    ``T_true`` are the tensions of the simulated guess (``motion``, default :func:`guess_motion`),
    ``T_poly`` those of its node states and reel accelerations interpolated by the interval's
    state and control polynomials (the module docstring). Raises
    :class:`~planner.errors.SolveError` where the guess law cannot be simulated.
    """
    lay, d, N = tr.layout, tr.degree, tr.N
    duration = tr.tau_nominal * tr.scales.t_ref_hill
    reel = heuristic_reel(tr.problem, duration)
    traj = guess_motion(tr, initial) if motion is None else motion
    t_nodes = tr.node_fractions() * duration
    times = t_nodes.ravel()
    sample = traj.sample(times)
    length, ldot, lddot = reel.profile(np.minimum(times, np.nextafter(duration, 0)))
    n = times.size
    parts = [sample.r.transpose(0, 2, 1).reshape(n, -1), sample.v.transpose(0, 2, 1).reshape(n, -1),
             length, ldot]
    if lay.cm_states:
        ref = tr.reference_states(times)
        parts += [sample.R - ref[:, 0:3], sample.V - ref[:, 3:6]]
    X = (np.concatenate(parts, axis=1) / lay.x_scale).reshape(N, d + 1, -1)
    U = np.zeros((N, d, lay.nu))
    U[..., :lay.n_teth] = lddot.reshape(N, d + 1, -1)[:, 1:]
    U /= lay.u_scale
    s = (np.arange(samples) + 0.5) / samples
    xs = np.einsum("km,imn->ikn", co.state_interpolation_matrix(d, s), X).reshape(N * samples, -1)
    us = np.einsum("km,imn->ikn", co.control_interpolation_matrix(d, s), U).reshape(N * samples, -1)
    h = np.diff(tr.breaks) * duration
    t = (tr.breaks[:-1, None] * duration + h[:, None] * s[None, :]).ravel()
    units = tr.problem.units
    T_poly = units.force_rel_to_n(tr.polynomial_tensions(xs, us, t) * lay.z_scale)
    T_true = tension_on_grid(traj, t)
    return np.abs(T_poly - T_true).reshape(N, samples, -1).max(axis=1)


def tension_margin_N(tr: Mesh, initial: InitialState, motion: Trajectory | None = None) -> float:
    """The margin of the tension limits, N (the module docstring): 0 where the guess cannot be
    simulated, at most :data:`MAX_RELATIVE` of the floor. ``motion`` is :func:`guess_motion`'s
    trajectory when the caller has it."""
    try:
        errors = interpolation_errors(tr, initial, motion=motion)
    except (SolveError, ValueError, ArithmeticError):
        return 0.0
    delta = float(errors.max()) if np.all(np.isfinite(errors)) else 0.0
    return min(delta, MAX_RELATIVE * tr.problem.bounds.tension_min_N)
