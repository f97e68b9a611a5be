"""After the plan: the final state, reels stopped, checked over the whole reference orbit.

A problem with ``final.taut_after_stop`` asks that the formation left spinning with its reels
stopped keeps every tether above the floor wherever its CM goes on the reference orbit and
however the Hill frame turns. The transcription imposes the rigid-spin minimum
(:mod:`planner.physics.rigid_spin`) at a few orbit points, one of them the tidal peak
(:mod:`planner.problem.taut`). This module checks the replay's final state two ways:

- **dense rigid check**: the same closed-form minimum of the rigid spin over the in-plane angle,
  at :data:`DENSE_AZIMUTHS` azimuths of the normal and :data:`DENSE_ORBIT_SAMPLES` CM
  positions per period of the reference orbit (the final CM position too);
- **stopped simulation**: the forward simulator continues from the replay's final relative
  state with the lengths held (zero rate and acceleration; a non-zero final rate is stopped by
  the simulator's impulse, which counts as slack if a tether would have to push) for
  :func:`stop_duration_hill`: at least one orbit period and half a year (the normal's azimuth
  in the Hill frame, period ``pi``, then takes every value). The CM starts on the reference orbit at
  the plan's end (the plan keeps it within its CM box, which moves the tidal field by less than
  box / |R|, 1e-5 for 10 km near L2) and flies it ballistically. Its least tension (the
  simulator's search inside every step) and first slack time are reported.

Both pass at ``(1 - TENSION_MARGIN)`` times the floor, the margin of the replay itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.interpolate import PPoly

from planner.physics import formation as fm
from planner.physics.rigid_spin import rigid_spin_min_tensions
from planner.problem.initial import InitialState
from planner.problem.reels import PiecewisePolynomialReel
from planner.problem.reference import ReferenceOrbit
from planner.problem.spec import Problem
from planner.simulation.simulator import simulate
from planner.simulation.trajectory import Trajectory

DENSE_ORBIT_SAMPLES = 240
"""CM positions per reference-orbit period of the dense rigid check."""

DENSE_AZIMUTHS = 36
"""Azimuths of the normal over ``[0, pi)`` in the dense rigid check."""

STOP_RTOL = 1e-9
"""Integrator tolerance of the stopped simulation."""


def stop_duration_hill(reference: ReferenceOrbit) -> float:
    """Simulated span after the stop: ``max(period, pi)`` Hill units (``pi`` at L2)."""
    return max(reference.period, math.pi) if math.isfinite(reference.period) else math.pi


@dataclass(frozen=True)
class AfterStop:
    """The two checks of the stopped formation (tensions in N, times in s after the plan's end)."""

    passed: bool
    floor_N: float
    rigid_min_N: float
    rigid_min_time_s: float
    orbit_samples: int
    simulated_min_N: float
    simulated_min_time_s: float
    simulated_duration_s: float
    first_slack_time_s: float | None

    def as_dict(self) -> dict[str, object]:
        """Plain figures for ``summary.json``."""
        return {"passed": self.passed, "rigid_min_N": self.rigid_min_N,
                "rigid_min_time_s": self.rigid_min_time_s, "orbit_samples": self.orbit_samples,
                "simulated_min_N": self.simulated_min_N, "simulated_min_time_s": self.simulated_min_time_s,
                "simulated_duration_s": self.simulated_duration_s,
                "first_slack_time_s": self.first_slack_time_s}


def _dense_rigid(formation: fm.Formation, r: np.ndarray, v: np.ndarray,
                 cms: np.ndarray) -> np.ndarray:
    """Least rigid-spin tension (kg m n^2) per CM position ``cms`` ``(M, 3)``, over tethers and azimuths.

    The azimuths are the configuration ``(r, v)`` turned about +z (:func:`azimuth_turns`) and
    passed to one function of a single azimuth (:func:`rigid_spin_min_tensions` at ``psi = 0``),
    mapped over every azimuth and CM position: its graph holds three tension systems instead of
    three per azimuth. Turning ``r`` and ``v`` about +z turns the normal and the angular momentum
    alike and leaves the inertial spin rate as it is (the frame rate is along +z), so each column
    is the one :func:`rigid_spin_min_tensions` computes at that azimuth, to round-off.
    """
    S, M = r.shape[1], cms.shape[0]
    rs, vs, Rs = ca.SX.sym("r", 3, S), ca.SX.sym("v", 3, S), ca.SX.sym("R", 3)
    T = rigid_spin_min_tensions(formation, rs, vs, [Rs], psi_samples=1)
    turns = azimuth_turns(DENSE_AZIMUTHS)  # (A, 3, 3)
    A = turns.shape[0]
    r_all = np.concatenate([q @ r for q in turns], axis=1)  # (3, A S), azimuth by azimuth
    v_all = np.concatenate([q @ v for q in turns], axis=1)
    fn = ca.Function("rigid_min", [rs, vs, Rs], [ca.mmin(T)]).map(A * M)
    least = fn(ca.repmat(ca.DM(r_all), 1, M), ca.repmat(ca.DM(v_all), 1, M),
               ca.DM(np.repeat(cms.T, A, axis=1)))
    return np.asarray(least).reshape(M, A).min(axis=1)


def azimuth_turns(count: int) -> np.ndarray:
    """``(count, 3, 3)`` rotations about +z by ``psi = pi j / count``, those of
    :func:`~planner.physics.rigid_spin.rigid_spin_min_tensions`."""
    psi = np.pi * np.arange(count) / count
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros((count, 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out


def _hold_reel(lengths: np.ndarray, duration: float) -> PiecewisePolynomialReel:
    K = lengths.size
    hold = PPoly(np.zeros((1, 1, K)), np.array([0.0, duration]))
    return PiecewisePolynomialReel(hold, lengths, np.zeros(K))


def stopped_simulation(problem: Problem, reference: ReferenceOrbit, traj: Trajectory) -> Trajectory:
    """The formation of the replay's last row, reels stopped, CM on the reference orbit (see module)."""
    t_end = float(traj.t[-1])
    duration = stop_duration_hill(reference)
    ref = np.asarray(reference.state(t_end), float)
    state0 = InitialState(R=ref[0:3].copy(), V=ref[3:6].copy(), r=traj.r[-1].copy(), v=traj.v[-1].copy())
    return simulate(_planning(traj.formation), state0, _hold_reel(np.asarray(traj.l[-1], float), duration),
                    duration, rtol=STOP_RTOL)


def _planning(formation: fm.Formation) -> fm.Formation:
    """The formation in the planning model: both checks judge the stopped formation as the terminal
    condition does (Hill's tide); its future under other forces is what a replay in that model shows."""
    return fm.Formation(formation.masses_kg, formation.graph, formation.units)


def after_stop(problem: Problem, reference: ReferenceOrbit, traj: Trajectory, margin: float) -> AfterStop:
    """Both checks of the module docstring on the replay ``traj`` of a plan."""
    units = problem.units
    t_end = float(traj.t[-1])
    periodic = math.isfinite(reference.period)
    t_orbit = (t_end + reference.period * np.arange(DENSE_ORBIT_SAMPLES) / DENSE_ORBIT_SAMPLES
               if periodic else np.array([t_end]))
    cms = np.vstack([traj.R[-1], np.asarray(reference.state(t_orbit), float).reshape(-1, 6)[:, 0:3]])
    rigid = units.force_rel_to_n(_dense_rigid(_planning(traj.formation), traj.r[-1], traj.v[-1], cms))
    i = int(np.argmin(rigid))
    t_rigid = 0.0 if i == 0 else float(t_orbit[i - 1] - t_end)
    stop = stopped_simulation(problem, reference, traj)
    floor = problem.bounds.tension_min_N
    slack = stop.first_slack_time
    ok = (float(rigid[i]) >= (1.0 - margin) * floor and stop.min_tension_N >= (1.0 - margin) * floor
          and slack is None)
    return AfterStop(passed=bool(ok), floor_N=floor, rigid_min_N=float(rigid[i]),
                     rigid_min_time_s=float(units.time_to_s(t_rigid)), orbit_samples=int(t_orbit.size),
                     simulated_min_N=float(stop.min_tension_N),
                     simulated_min_time_s=float(units.time_to_s(stop.min_tension_time)),
                     simulated_duration_s=float(units.time_to_s(float(stop.t[-1]))),
                     first_slack_time_s=None if slack is None else float(units.time_to_s(slack)))
