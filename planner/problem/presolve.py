"""Every check a solve makes of a problem before it builds the NLP, in one place for ``check`` and ``solve``.

Parsing (:mod:`planner.problem.files`) validates each value and the consistency of the file.
A solve then also needs a formation the initial-state factory can build (three satellites
joined by three tethers in a non-degenerate triangle, :func:`planner.problem.initial.initial_state`
on the reference orbit) and finds certainly infeasible requests before solving
(:mod:`planner.problem.precheck`). :func:`presolve_checks` runs the same steps, so that a file
``check`` accepts is one the solver is handed.
"""

from __future__ import annotations

from planner.errors import InputError, ProblemFileError
from planner.problem.precheck import Violation, necessary_conditions
from planner.problem.spec import Problem


def presolve_checks(problem: Problem, orbit: bool = True) -> list[Violation]:
    """Raise for a problem the solver cannot be given; return the necessary conditions it violates.

    Parameters
    ----------
    problem
        A parsed problem.
    orbit
        Compute the reference orbit and build the initial state on it. Without it the initial
        state is built on L2 instead: the satellites' positions and velocities relative to the
        CM, all that can fail to build, do not depend on the CM's state
        (:func:`planner.problem.initial.triangle_state` only copies it), so the same files pass;
        what is left out is the orbit's own computation (NumPy only, no CasADi or SciPy).

    Raises
    ------
    ProblemFileError
        For a formation other than a triangle of three satellites and three tethers, or an
        initial state that cannot be built (naming ``formation``).
    """
    if not problem.formation.graph().is_triangle():
        raise ProblemFileError(problem.source, "formation.tethers",
                               "the planner solves triangle formations: three satellites joined by three "
                               f"tethers (this file has {len(problem.formation.masses_kg)} satellites and "
                               f"{problem.n_tethers} tethers)")
    from planner.problem.initial import ReferenceTrajectory, StationaryPoint, initial_state

    try:
        reference: ReferenceTrajectory = StationaryPoint()
        if orbit:
            from planner.problem.reference import reference_orbit

            reference = reference_orbit(problem.orbit, problem.units)
        initial_state(problem, reference)
    except ProblemFileError:
        raise
    except InputError as exc:
        raise ProblemFileError(problem.source, "formation", str(exc)) from None
    return necessary_conditions(problem)
