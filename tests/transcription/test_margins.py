"""The tension margin of the tension limits (planner.transcription.margins)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.problem.spec import Problem
from planner.transcription.margins import MAX_RELATIVE, interpolation_errors
from planner.transcription.nlp import Transcription


def _transcription(problem: Problem, **kw: object) -> tuple[Transcription, object]:
    reference = reference_orbit(problem.orbit, problem.units)
    initial = initial_state(problem, reference)
    return Transcription(problem, initial, reference, **kw), initial  # type: ignore[arg-type]


def test_the_error_falls_as_the_interpolation_order() -> None:
    """The tension of degree-d interpolants of a smooth trajectory errs by O(h^(d+1)) (polynomial
    interpolation error, e.g. Atkinson, An Introduction to Numerical Analysis, 2nd ed., thm 3.2,
    composed with the smooth map A^-1 b): halving every interval of a degree-3 mesh divides it by
    about 2^4 = 16. The tolerance (10..22) allows for the O(h^5) part on a 40-interval mesh."""
    problem = load_problem("bench-planar-deploy")
    coarse, initial = _transcription(problem, intervals=40, tension_margin=False)
    fine, _ = _transcription(problem, intervals=80, tension_margin=False)
    e40 = interpolation_errors(coarse, initial)  # type: ignore[arg-type]
    e80 = interpolation_errors(fine, initial)  # type: ignore[arg-type]
    assert e40.shape == (40, 3) and e80.shape == (80, 3)
    assert 10.0 < e40.max() / e80.max() < 22.0
    # The same on the intervals of the coarse mesh: its first interval against the fine mesh's
    # first two (the formation is smallest and spins fastest there).
    assert 10.0 < e40[0].max() / e80[:2].max() < 22.0
    # And a higher degree on the same mesh is more accurate.
    quintic, _ = _transcription(problem, intervals=40, degree=5, tension_margin=False)
    assert interpolation_errors(quintic, initial).max() < 0.1 * e40.max()  # type: ignore[arg-type]


def _tension_bounds_N(tr: Transcription) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of every node and check-point tension, N."""
    idx = np.concatenate([tr.iz.ravel(), *(c.ravel() for c in tr.izc)])
    scale = np.tile(tr.layout.z_scale, idx.size // tr.layout.nz)  # each block ends in the tether index
    units = tr.problem.units
    return units.force_rel_to_n(tr.lbx[idx] * scale), units.force_rel_to_n(tr.ubx[idx] * scale)


def test_the_bounds_carry_the_margin_at_every_node_and_check_point() -> None:
    problem = load_problem("bench-planar-deploy")
    floor = problem.bounds.tension_min_N
    tr, initial = _transcription(problem)
    assert tr.tension_margin_N == pytest.approx(interpolation_errors(tr, initial).max(), rel=1e-12)  # type: ignore[arg-type]
    assert 0.0 < tr.tension_margin_N < MAX_RELATIVE * floor
    lo, hi = _tension_bounds_N(tr)
    assert lo.size == 40 * 3 * 3 + 40 * 4 * 3  # 3 nodes and 1 + 3 check points per interval, 3 tethers
    np.testing.assert_allclose(lo, floor + tr.tension_margin_N, rtol=1e-12)
    assert np.all(np.isinf(hi))
    # Off in the problem file: the plain floor.
    off = dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, tension_margin=False))
    tr_off, _ = _transcription(off)
    assert tr_off.tension_margin_N == 0.0
    np.testing.assert_allclose(_tension_bounds_N(tr_off)[0], floor, rtol=1e-12)


def test_a_ceiling_is_lowered_and_the_margin_is_capped() -> None:
    """retrieve at 30 intervals: its guess's tensions err by about 13 % of the floor, more than a
    margin may take, so the margin is the cap; the ceiling comes down by as much."""
    problem = load_problem("retrieve")
    floor, ceiling = problem.bounds.tension_min_N, problem.bounds.tension_max_N
    assert ceiling is not None
    tr, initial = _transcription(problem)
    assert interpolation_errors(tr, initial).max() > MAX_RELATIVE * floor  # type: ignore[arg-type]
    assert tr.tension_margin_N == pytest.approx(MAX_RELATIVE * floor, rel=1e-12)
    lo, hi = _tension_bounds_N(tr)
    np.testing.assert_allclose(lo, floor * (1 + MAX_RELATIVE), rtol=1e-12)
    np.testing.assert_allclose(hi, ceiling - MAX_RELATIVE * floor, rtol=1e-12)


def test_the_simulated_guess_samples_the_margins_motion() -> None:
    """The margin simulates the guess law once; the simulated guess samples that trajectory and is
    the guess of a simulation of its own, bit for bit. Without the margin nothing is kept."""
    from planner.transcription.guess import simulated_guess

    problem = load_problem("bench-planar-deploy")
    tr, initial = _transcription(problem, intervals=12)
    assert tr.guess_motion is not None
    shared = simulated_guess(tr, initial).x  # type: ignore[arg-type]
    tr.guess_motion = None
    np.testing.assert_array_equal(shared, simulated_guess(tr, initial).x)  # type: ignore[arg-type]
    off = dataclasses.replace(problem, mesh=dataclasses.replace(problem.mesh, tension_margin=False))
    assert _transcription(off, intervals=12)[0].guess_motion is None
